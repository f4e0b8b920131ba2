#include "plateau/server/engine_scheduler.hpp"

#include <omp.h>

#include <algorithm>

namespace plateau::server {
namespace {

// How often a waiter looks at its cancel flag (a stopping session must not wait for a turn).
constexpr auto kCancelPoll = std::chrono::milliseconds(20);

}  // namespace

EngineScheduler::EngineScheduler(int slots, Clock::duration slice, int max_team)
    : slots_(std::max(1, slots)),
      slice_(std::max(slice, Clock::duration::zero())),
      max_team_(max_team > 0 ? std::min(max_team, std::max(1, slots)) : std::max(1, slots)) {}

EngineScheduler::Stats EngineScheduler::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  Stats s;
  s.slots = slots_;
  s.threads_in_use = in_use_;
  s.threads_peak = peak_;
  s.holders = holders_;
  s.waiting_frames = static_cast<int>(frames_.size());
  s.waiting_interactive = static_cast<int>(interactive_.size());
  s.waiting_batch = static_cast<int>(batch_.size());
  s.handoffs = handoffs_;
  return s;
}

void EngineScheduler::dispatch_locked() {
  bool granted = false;
  while (in_use_ < slots_) {
    std::deque<Waiter*>& queue = !frames_.empty()        ? frames_
                                 : !interactive_.empty() ? interactive_
                                                         : batch_;
    if (queue.empty()) break;
    Waiter* w = queue.front();
    queue.pop_front();
    w->granted = true;
    ++in_use_;
    ++holders_;
    granted = true;
  }
  peak_ = std::max(peak_, in_use_);
  if (granted) cv_.notify_all();
}

bool EngineScheduler::others_waiting_locked(Priority priority) const {
  // A session's slice ends only for another session or a frame: jobs wait until no session
  // does.
  if (priority == Priority::Frame) return !frames_.empty();
  if (priority == Priority::Interactive) return !frames_.empty() || !interactive_.empty();
  return !frames_.empty() || !interactive_.empty() || !batch_.empty();
}

std::deque<EngineScheduler::Waiter*>& EngineScheduler::queue_of(Priority priority) {
  return priority == Priority::Frame         ? frames_
         : priority == Priority::Interactive ? interactive_
                                             : batch_;
}

bool EngineScheduler::anyone_waiting_locked() const {
  return !frames_.empty() || !interactive_.empty() || !batch_.empty();
}

bool EngineScheduler::ahead_locked(Priority priority) const {
  if (priority == Priority::Frame) return !frames_.empty();
  if (priority == Priority::Interactive) return !frames_.empty() || !interactive_.empty();
  return anyone_waiting_locked();
}

int EngineScheduler::take_extras_locked(int team, int cap) {
  if (anyone_waiting_locked()) return team;
  const int limit = cap > 0 ? std::min(cap, max_team_) : max_team_;
  const int extra = std::min(slots_ - in_use_, limit - team);
  if (extra <= 0) return team;
  in_use_ += extra;
  peak_ = std::max(peak_, in_use_);
  return team + extra;
}

bool EngineScheduler::acquire(Priority priority, const std::atomic<bool>* cancel) {
  std::unique_lock<std::mutex> lock(mutex_);
  std::deque<Waiter*>& queue = queue_of(priority);
  if (in_use_ < slots_ && !ahead_locked(priority)) {
    ++in_use_;
    ++holders_;
    peak_ = std::max(peak_, in_use_);
    return true;
  }
  Waiter w;
  queue.push_back(&w);
  for (;;) {
    if (w.granted) return true;
    if (cancel && cancel->load()) {
      queue.erase(std::find(queue.begin(), queue.end(), &w));
      return false;
    }
    cv_.wait_for(lock, kCancelPoll);
  }
}

void EngineScheduler::release(int threads) {
  if (threads <= 0) return;
  std::lock_guard<std::mutex> lock(mutex_);
  in_use_ -= threads;
  --holders_;
  dispatch_locked();
}

int EngineScheduler::checkpoint(Priority priority, int team, int cap,
                                Clock::time_point& slice_start, const std::atomic<bool>* cancel) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (team > 1 && anyone_waiting_locked()) {
    // Someone waits: extra OpenMP threads go back first, at once.
    in_use_ -= team - 1;
    team = 1;
    dispatch_locked();
  }
  const Clock::time_point now = Clock::now();
  const bool yield =
      (priority == Priority::Batch && (!interactive_.empty() || !frames_.empty())) ||
      (now - slice_start >= slice_ && others_waiting_locked(priority));
  if (!yield) return take_extras_locked(team, cap);

  // End of the turn: to the back of the queue, the slot to the first waiter.
  std::deque<Waiter*>& queue = queue_of(priority);
  in_use_ -= team;
  --holders_;
  ++handoffs_;
  Waiter w;
  queue.push_back(&w);
  dispatch_locked();
  for (;;) {
    if (w.granted) break;
    if (cancel && cancel->load()) {
      queue.erase(std::find(queue.begin(), queue.end(), &w));
      return 0;
    }
    cv_.wait_for(lock, kCancelPoll);
  }
  slice_start = Clock::now();
  return take_extras_locked(1, cap);
}

EngineLease::EngineLease(EngineScheduler* scheduler, EngineScheduler::Priority priority,
                         const std::atomic<bool>* cancel, int max_team)
    : scheduler_(scheduler), priority_(priority), cancel_(cancel), max_team_(max_team) {
  resume();
}

EngineLease::~EngineLease() { suspend(); }

void EngineLease::apply_team() {
  if (team_ >= 1 && team_ != applied_team_) {
    omp_set_num_threads(team_);
    applied_team_ = team_;
  }
}

void EngineLease::checkpoint() {
  if (!scheduler_) return;
  if (team_ == 0) {
    resume();
    return;
  }
  team_ = scheduler_->checkpoint(priority_, team_, max_team_, slice_start_, cancel_);
  apply_team();
}

void EngineLease::suspend() {
  if (!scheduler_ || team_ == 0) return;
  scheduler_->release(team_);
  team_ = 0;
}

void EngineLease::resume() {
  if (!scheduler_ || team_ > 0) return;
  if (!scheduler_->acquire(priority_, cancel_)) return;
  slice_start_ = EngineScheduler::Clock::now();
  team_ = 1;
  {
    std::lock_guard<std::mutex> lock(scheduler_->mutex_);
    team_ = scheduler_->take_extras_locked(1, max_team_);
  }
  apply_team();
}

}  // namespace plateau::server
