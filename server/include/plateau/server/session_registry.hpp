// The live sessions by id, with a cap; sessions that ended are joined off the network thread.
#pragma once
#include "plateau/server/metrics.hpp"
#include "plateau/server/session.hpp"

#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace plateau::server {

/// Owns every Session. Thread-safe. remove() only asks a session to stop; reap() (called
/// periodically by the server's housekeeping thread) joins stopped sessions, so a disconnect
/// never blocks the network thread on a solver finishing its iteration.
class SessionRegistry {
 public:
  SessionRegistry(int max_sessions, SessionLimits limits, Metrics& metrics);
  /// Stops and joins every session (as stop_all()).
  ~SessionRegistry();
  SessionRegistry(const SessionRegistry&) = delete;
  SessionRegistry& operator=(const SessionRegistry&) = delete;

  /// A new session talking to `sink`, or nullptr when max_sessions hold threads already
  /// (sessions still stopping count: their threads are not free yet).
  std::shared_ptr<Session> create(std::shared_ptr<SessionSink> sink);
  /// The live session with this id, or nullptr.
  std::shared_ptr<Session> find(const std::string& id) const;
  /// Asks the session to stop and moves it to the stopping list. Unknown ids are ignored.
  void remove(const std::string& id);
  /// Joins sessions that finished stopping, and stops sessions whose client has been silent
  /// for `idle_timeout` while their solver is not running (returns how many were closed).
  /// The sink of an idle session is closed with 1001 (going away).
  int reap(std::chrono::steady_clock::time_point now, std::chrono::duration<double> idle_timeout);
  /// The first step of a drain: refuses new sessions, sends every live one a going_away event
  /// with `message` and closes its connection with 1001 (the client reconnects, behind a proxy
  /// to another replica). Returns how many sessions were told.
  int going_away(const std::string& message);
  /// Stops and joins every session. Idempotent; create() fails afterwards.
  void stop_all();

  /// True after going_away() or stop_all(): create() refuses every new session.
  bool closed() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return closed_;
  }
  /// Live sessions (not stopping).
  int active() const;
  /// Sessions stopping whose threads have not been joined yet.
  int stopping() const;
  int max_sessions() const { return max_sessions_; }
  /// Records every live session's iteration and frame counters (about once a second).
  void sample(std::chrono::steady_clock::time_point now);
  /// Each live session's iteration and frame rates over the last samples, by id.
  std::vector<SessionRate> rates(std::chrono::steady_clock::time_point now) const;

 private:
  struct Entry {
    std::shared_ptr<Session> session;
    std::shared_ptr<SessionSink> sink;
    RateWindow iterations;
    RateWindow frames;
  };

  const int max_sessions_;
  const SessionLimits limits_;
  Metrics& metrics_;
  mutable std::mutex mutex_;
  std::map<std::string, Entry> live_;
  std::vector<Entry> stopping_;
  std::uint64_t next_id_ = 1;
  bool closed_ = false;
};

}  // namespace plateau::server
