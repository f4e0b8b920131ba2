// A live session: one engine thread that owns the surface, fed by a bounded command queue, and
// one sender thread that streams frames from a latest-frame-wins mailbox to the client.
#pragma once
#include "plateau/protocol/messages.hpp"
#include "plateau/server/engine_scheduler.hpp"
#include "plateau/server/metrics.hpp"

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace plateau::server {

/// How a session reaches its client. The WebSocket server implements it per connection; tests
/// can implement it in memory. All methods are called from the session's threads and must be
/// thread-safe; none may block for long.
class SessionSink {
 public:
  virtual ~SessionSink() = default;
  /// Queues a text message; false when the peer is gone.
  virtual bool send_text(const std::string& text) = 0;
  /// Queues a binary message; false when the peer is gone.
  virtual bool send_binary(const std::string& bytes) = 0;
  /// Bytes queued by send_* that the transport has not started writing yet.
  virtual std::size_t pending_bytes() const = 0;
  /// Closes the connection with a WebSocket close code (RFC 6455 section 7.4).
  virtual void close(std::uint16_t code, const std::string& reason) = 0;
};

struct SessionLimits {
  int max_vertices = 200000;            ///< per problem (start, set_vertices)
  double max_frame_rate = 30.0;         ///< frames per second; a client may ask for fewer
  std::size_t max_pending_messages = 64;  ///< client messages not yet handled; more are refused
  int omp_threads = 1;                  ///< OpenMP threads of the engine thread (no scheduler)
  /// The process's engine slots: the solver iterates only while it holds one, and its OpenMP
  /// team is what the scheduler grants. Null: unscheduled, omp_threads threads.
  EngineScheduler* scheduler = nullptr;
  /// Text messages (status, events, exports) waiting for a client that does not read; beyond
  /// this the connection is closed with 1008.
  std::size_t max_outbox_bytes = std::size_t{64} << 20;
};

/// One client's solver. Messages are parsed and applied on the engine thread between
/// iterations (start, set_control, set_boundaries, set_vertices, pause, resume, step, stop,
/// export; protocol/messages.hpp); the thread never blocks on the client: frames go through a
/// one-slot mailbox that a slow client lets the solver overwrite.
class Session {
 public:
  using Clock = std::chrono::steady_clock;

  /// Starts the engine and sender threads; the session waits for a start message.
  Session(std::string id, std::shared_ptr<SessionSink> sink, SessionLimits limits,
          Metrics& metrics);
  /// Requests a stop and joins both threads.
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  const std::string& id() const;
  /// Queues a client message (called from the network thread). False when the queue is full:
  /// the caller answers with an error and the message is dropped.
  bool post(std::string text);
  /// Queues an error reply for the client (called from the network thread) behind everything
  /// else the session sends and under the same bounds: a client that lets error replies pile
  /// up unread is closed with 1008.
  void reply_error(const protocol::ErrorMessage& error);
  /// Asks both threads to finish: the solver stops after its current iteration. Non-blocking.
  void request_stop();
  /// Waits for both threads (after request_stop). Idempotent.
  void join();
  bool stop_requested() const;
  /// When the client last sent a message (or the session opened).
  Clock::time_point last_activity() const;
  /// True while a solver iterates (not waiting for start, paused or finished).
  bool solving() const;
  /// Solver iterations of this session so far (all runs).
  std::uint64_t iterations() const;
  /// Frames handed to the transport so far.
  std::uint64_t frames() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace plateau::server
