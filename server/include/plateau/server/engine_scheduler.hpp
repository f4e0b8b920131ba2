// Engine slots: at most as many solver threads iterate at once as there are cores, live
// sessions take turns in short time slices, batch jobs run only where no session waits, and
// OpenMP teams grow only into slots nobody else wants.
#pragma once
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>

namespace plateau::server {

/// A fixed number of engine slots (one core each) shared by every solver thread and frame
/// encoder of the process. Thread-safe. A thread iterates only while it holds a slot; between iterations it
/// calls EngineLease::checkpoint(), which hands the slot to the next waiter in turn when its
/// slice is over (first come, first served within a priority). Interactive waiters (live
/// sessions) always go before batch waiters (job workers), and a batch holder gives its slot
/// up at its next iteration as soon as a session waits. A holder with nobody waiting takes the
/// idle slots as extra OpenMP threads, and gives them back at its next checkpoint once
/// someone waits; so the threads in use never exceed the slots. Frame encoders (a session's
/// sender) go before both: a frame waits at most for the slices running now.
class EngineScheduler {
 public:
  using Clock = std::chrono::steady_clock;
  /// Frame: a session's sender encoding a frame (first, one encode per turn, never sliced);
  /// Interactive: a session's solver; Batch: a job's solver.
  enum class Priority { Frame, Interactive, Batch };

  struct Stats {
    int slots = 0;
    int threads_in_use = 0;       ///< slots held, extra OpenMP threads included
    int threads_peak = 0;         ///< the most ever in use at once (never above slots)
    int holders = 0;              ///< solver threads holding a slot
    int waiting_frames = 0;       ///< frame encoders waiting for a slot
    int waiting_interactive = 0;  ///< sessions waiting for a slot
    int waiting_batch = 0;        ///< job workers waiting for a slot
    std::uint64_t handoffs = 0;   ///< slots passed to a waiter at the end of a slice
  };

  /// `slots` >= 1 (the cores); `slice` is how long a holder keeps its slot while others wait;
  /// `max_team` caps one holder's OpenMP team (0: all slots).
  EngineScheduler(int slots, Clock::duration slice, int max_team = 0);
  EngineScheduler(const EngineScheduler&) = delete;
  EngineScheduler& operator=(const EngineScheduler&) = delete;

  int slots() const { return slots_; }
  Clock::duration slice() const { return slice_; }
  Stats stats() const;

 private:
  friend class EngineLease;
  struct Waiter {
    bool granted = false;
  };

  // Blocks until this thread holds a slot (true) or `cancel` turns true (false, no slot).
  bool acquire(Priority priority, const std::atomic<bool>* cancel);
  void release(int threads);
  // The checkpoint: returns the holder's new team size (>= 1), 0 when cancelled while waiting.
  int checkpoint(Priority priority, int team, int cap, Clock::time_point& slice_start,
                 const std::atomic<bool>* cancel);
  void dispatch_locked();
  bool others_waiting_locked(Priority priority) const;
  bool anyone_waiting_locked() const;
  bool ahead_locked(Priority priority) const;
  std::deque<Waiter*>& queue_of(Priority priority);
  int take_extras_locked(int team, int cap);

  const int slots_;
  const Clock::duration slice_;
  const int max_team_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Waiter*> frames_;
  std::deque<Waiter*> interactive_;
  std::deque<Waiter*> batch_;
  int in_use_ = 0;
  int peak_ = 0;
  int holders_ = 0;
  std::uint64_t handoffs_ = 0;
};

/// One solver thread's claim on the scheduler (RAII). With a null scheduler every call is a
/// no-op and the OpenMP team is left as the thread set it. Not thread-safe: one thread uses it.
class EngineLease {
 public:
  /// Takes a slot, waiting for one (or until `cancel` turns true; the thread then runs
  /// without a slot until it notices the cancel, which is one iteration).
  /// `max_team` caps this lease's OpenMP team (0: the scheduler's cap).
  EngineLease(EngineScheduler* scheduler, EngineScheduler::Priority priority,
              const std::atomic<bool>* cancel = nullptr, int max_team = 0);
  /// Gives the slot back.
  ~EngineLease();
  EngineLease(const EngineLease&) = delete;
  EngineLease& operator=(const EngineLease&) = delete;

  /// Between iterations: passes the slot on when the slice is over and another waits (and
  /// waits for it to come back), sheds extra threads when someone waits, takes idle slots
  /// as OpenMP threads when nobody does; sets omp_set_num_threads to the team size.
  void checkpoint();
  /// Gives the slot back while the thread waits for something else (a paused session).
  void suspend();
  /// Takes a slot again after suspend().
  void resume();
  /// Threads this lease holds now (0 while suspended or without a scheduler).
  int team() const { return team_; }

 private:
  void apply_team();
  EngineScheduler* scheduler_;
  EngineScheduler::Priority priority_;
  const std::atomic<bool>* cancel_;
  int max_team_;
  int team_ = 0;
  int applied_team_ = 0;
  EngineScheduler::Clock::time_point slice_start_;
};

}  // namespace plateau::server
