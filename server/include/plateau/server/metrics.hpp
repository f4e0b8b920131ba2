// Process-wide counters of the server, read by GET /metrics (Prometheus text format).
#pragma once
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace plateau::server {

/// Monotonic counters shared by the HTTP routes, the sessions and the job workers. Counters are
/// relaxed atomics: they are statistics, not synchronisation.
class Metrics {
 public:
  using Clock = std::chrono::steady_clock;

  std::atomic<std::uint64_t> http_requests{0};
  std::atomic<std::uint64_t> frames_sent{0};
  std::atomic<std::uint64_t> frames_skipped{0};   ///< overwritten in a mailbox before sending
  std::atomic<std::uint64_t> frame_bytes_sent{0};
  std::atomic<std::uint64_t> solver_iterations{0};  ///< sessions and jobs together
  std::atomic<std::uint64_t> ws_messages_received{0};
  std::atomic<std::uint64_t> sessions_opened{0};
  std::atomic<std::uint64_t> sessions_rejected{0};  ///< over --max-sessions or bad Origin
  std::atomic<std::uint64_t> sessions_idle_closed{0};
  std::atomic<std::uint64_t> jobs_submitted{0};
  std::atomic<std::uint64_t> jobs_rejected{0};  ///< 429: queue full

  /// Adds one iteration (called from solver threads after every iteration).
  void add_iteration() { solver_iterations.fetch_add(1, std::memory_order_relaxed); }

  /// Records the iteration counter for the rate (called about once a second).
  void sample(Clock::time_point now);
  /// Solver iterations per second over the last ~10 s of samples (0 before two samples).
  double iterations_per_second(Clock::time_point now) const;

 private:
  struct Sample {
    Clock::time_point time;
    std::uint64_t iterations = 0;
  };
  static constexpr std::size_t kSamples = 11;
  mutable std::mutex mutex_;
  std::array<Sample, kSamples> samples_{};
  std::size_t next_ = 0;
  std::size_t count_ = 0;
};

/// A rate over the last few samples of a monotonic counter (one sample a second, a window of
/// kSamples - 1 seconds). Not thread-safe: its owner locks.
class RateWindow {
 public:
  using Clock = std::chrono::steady_clock;
  void sample(Clock::time_point now, std::uint64_t value);
  /// (value - oldest sample) / elapsed; 0 before the first sample.
  double rate(Clock::time_point now, std::uint64_t value) const;

 private:
  static constexpr std::size_t kSamples = 6;
  std::array<std::pair<Clock::time_point, std::uint64_t>, kSamples> samples_{};
  std::size_t next_ = 0;
  std::size_t count_ = 0;
};

/// One live session as /metrics shows it.
struct SessionRate {
  std::string id;
  double iterations_per_second = 0.0;
  double frames_per_second = 0.0;
  std::uint64_t iterations = 0;
  std::uint64_t frames = 0;
};

/// The engine scheduler as /metrics shows it (engine_scheduler.hpp).
struct SchedulerGauges {
  bool present = false;
  int slots = 0;
  int threads_in_use = 0;
  int threads_peak = 0;
  int waiting_frames = 0;
  int waiting_interactive = 0;
  int waiting_batch = 0;
  std::uint64_t handoffs = 0;
};

/// Gauges that are not counters: measured by the caller when /metrics is scraped.
struct MetricsGauges {
  int sessions = 0;           ///< sessions holding threads (active and stopping)
  int sessions_stopping = 0;  ///< disconnected or idle, engine thread not yet joined
  int max_sessions = 0;
  std::map<std::string, int> jobs_by_state;  ///< every state name present, zeros included
  int max_queued_jobs = 0;
  int workers = 0;
  int orphan_results = 0;  ///< result files of no job, found at start
  int unsaved_jobs = 0;    ///< finished jobs the database could not record yet
  std::vector<SessionRate> session_rates;  ///< live sessions, by id
  SchedulerGauges scheduler;
};

/// The Prometheus text exposition (version 0.0.4) of the counters and gauges.
std::string render_prometheus(const Metrics& metrics, const MetricsGauges& gauges,
                              const std::string& version);

}  // namespace plateau::server
