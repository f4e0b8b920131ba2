#include "plateau/server/session.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/engine/solve.hpp"
#include "plateau/engine/warm_start.hpp"
#include "plateau/protocol/frame.hpp"
#include "plateau/protocol/messages.hpp"
#include "plateau/protocol/report_json.hpp"
#include "plateau/server/api_error.hpp"
#include "plateau/server/cli.hpp"
#include "plateau/server/session_phase.hpp"

#include <omp.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>
#include <variant>

namespace plateau::server {
namespace {

using protocol::SessionState;
using Clock = Session::Clock;

// WebSocket close codes (RFC 6455 section 7.4.1).
constexpr std::uint16_t kCloseInternalError = 1011;
constexpr std::uint16_t kClosePolicyViolation = 1008;
// A frame is sent only when nothing else is waiting in the transport's queue, so at most one
// frame is being written and one queued behind it: a slow client costs two frames of memory.
constexpr std::size_t kMaxPendingBytes = 0;
// Text messages go to the transport while it holds less than this; beyond, they wait in the
// outbox (bounded by SessionLimits::max_outbox_bytes), so a client that stops reading cannot
// grow the transport's queue without limit. Small: the transport keeps each message with a
// few hundred bytes of its own, so a queue of many small replies costs several times its size.
constexpr std::size_t kMaxTransportBytes = std::size_t{1} << 20;
// Error replies waiting in the outbox while the transport is full: more means the client
// sends bad messages and does not read the answers (a flood), and it is closed with 1008.
constexpr std::size_t kMaxWaitingErrors = 256;
constexpr auto kDrainPoll = std::chrono::milliseconds(5);

std::int64_t unix_micros() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// A copy of the surface taken by the engine thread, encoded and sent by the sender thread.
struct FrameSnapshot {
  engine::Mesh mesh;
  engine::IterationStatus status;
  SessionState state = SessionState::Running;
  int step = -1;  // a boundary process's step, else -1
  std::vector<float> mode;  // the final frame's lowest stability mode (_MODE), or empty
  protocol::FrameFormat format = protocol::FrameFormat::Draco;
  bool normals = false;
  std::int64_t posted_us = 0;
};

// Everything waiting to go to the client: ordered text messages and the one frame slot. Items
// carry a sequence number so a done or an export never overtakes the frame posted before it.
class Outbox {
 public:
  struct Item {
    std::optional<FrameSnapshot> frame;
    std::string text;
  };

  // Replaces the frame in the slot (counting the replaced one as skipped).
  void post_frame(FrameSnapshot frame, Metrics& metrics) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (frame_) metrics.frames_skipped.fetch_add(1, std::memory_order_relaxed);
      frame_ = std::move(frame);
      frame_seq_ = next_seq_++;
    }
    cv_.notify_one();
  }

  // Queues a text message; false (nothing queued) when other texts are waiting and this one
  // would take the waiting bytes over `cap`, or when it is an error reply, the transport is
  // full (`transport_full`) and kMaxWaitingErrors are waiting already: the client is not
  // reading.
  bool post_text(std::string text, std::size_t cap, bool error = false,
                 bool transport_full = false) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!texts_.empty() && text_bytes_ + text.size() > cap) return false;
      if (error && transport_full && errors_waiting_ >= kMaxWaitingErrors) return false;
      text_bytes_ += text.size();
      if (error) ++errors_waiting_;
      texts_.push_back({next_seq_++, std::move(text), error});
    }
    cv_.notify_one();
    return true;
  }

  // Blocks until an item may be sent or the outbox is closed (then nothing). A frame waits
  // while the transport still holds earlier bytes; a text waits only while it holds more than
  // kMaxTransportBytes.
  std::optional<Item> next(const SessionSink& sink) {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      if (closed_) return std::nullopt;
      const bool frame_first = frame_ && (texts_.empty() || frame_seq_ < texts_.front().seq);
      if (frame_first) {
        if (sink.pending_bytes() <= kMaxPendingBytes) {
          Item item{std::move(frame_), {}};
          frame_.reset();
          return item;
        }
        cv_.wait_for(lock, kDrainPoll);
        continue;
      }
      if (!texts_.empty()) {
        if (sink.pending_bytes() > kMaxTransportBytes) {
          cv_.wait_for(lock, kDrainPoll);
          continue;
        }
        Item item{std::nullopt, std::move(texts_.front().text)};
        text_bytes_ -= item.text.size();
        if (texts_.front().error) --errors_waiting_;
        texts_.pop_front();
        return item;
      }
      cv_.wait(lock);
    }
  }

  void close() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closed_ = true;
    }
    cv_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  struct Text {
    std::uint64_t seq;
    std::string text;
    bool error;
  };
  std::deque<Text> texts_;
  std::size_t text_bytes_ = 0;
  std::size_t errors_waiting_ = 0;
  std::optional<FrameSnapshot> frame_;
  std::uint64_t frame_seq_ = 0;
  std::uint64_t next_seq_ = 0;
  bool closed_ = false;
};

std::string encode(const protocol::ServerMessage& message) {
  return dump_json(protocol::to_json(message));
}

}  // namespace

class Session::Impl {
 public:
  Impl(std::string id, std::shared_ptr<SessionSink> sink, SessionLimits limits, Metrics& metrics)
      : id_(std::move(id)), sink_(std::move(sink)), limits_(limits), metrics_(metrics) {
    touch();
    engine_thread_ = std::thread([this] { engine_main(); });
    sender_thread_ = std::thread([this] { sender_main(); });
  }

  ~Impl() {
    request_stop();
    join();
  }

  const std::string& id() const { return id_; }

  bool post(std::string text) {
    touch();
    {
      std::lock_guard<std::mutex> lock(inbox_mutex_);
      if (inbox_.size() >= limits_.max_pending_messages) return false;
      inbox_.push_back(std::move(text));
      inbox_waiting_.store(true, std::memory_order_release);
    }
    inbox_cv_.notify_one();
    return true;
  }

  // An error about a message the network thread refused (not logged one by one: a flood of
  // them is exactly the case the outbox bound closes).
  void reply_error(const protocol::ErrorMessage& error) {
    spdlog::debug("session {}: error {}: {}", id_, error.code, error.message);
    post_text(encode(error), true);
  }

  void request_stop() {
    {
      std::lock_guard<std::mutex> lock(inbox_mutex_);
      stop_.store(true);
    }
    cancel_run_.store(true);
    inbox_cv_.notify_all();
    outbox_.close();
  }

  void join() {
    std::lock_guard<std::mutex> lock(join_mutex_);
    if (engine_thread_.joinable()) engine_thread_.join();
    if (sender_thread_.joinable()) sender_thread_.join();
  }

  bool stop_requested() const { return stop_.load(); }

  Clock::time_point last_activity() const {
    return Clock::time_point(Clock::duration(last_activity_.load(std::memory_order_relaxed)));
  }

  bool solving() const { return solving_.load(std::memory_order_relaxed); }
  std::uint64_t iterations() const { return iterations_.load(std::memory_order_relaxed); }
  std::uint64_t frames() const { return frames_.load(std::memory_order_relaxed); }

 private:
  void touch() {
    last_activity_.store(Clock::now().time_since_epoch().count(), std::memory_order_relaxed);
  }

  // ------------------------------------------------------------------------------------------
  // Engine thread: the only thread that touches problem_, model_ and the solver. Requests (the
  // client's messages) wait in the inbox; the engine thread takes them between runs and at the
  // running solver's observer points, and applies each through the transition table
  // (session_phase.hpp) in handle(). Between runs every request acts at once; at an observer
  // point only the light ones do (pause, resume, step, stop, export, ping): a start or set_* is
  // prepared there (validated, its surface built) and applied once the run has ended.

  void engine_main() {
    omp_set_num_threads(limits_.omp_threads);
    try {
      while (!stop_.load()) {
        if (phase_ == Phase::Solving) {
          run();
          continue;
        }
        wait_for_messages();
        drain(false);
      }
    } catch (const std::exception& e) {
      // Out of memory or a bug: this session ends, the server and other sessions do not.
      spdlog::error("session {}: engine thread failed: {}", id_, e.what());
      send_error({protocol::kErrorInternal, e.what(), ""});
      sink_->close(kCloseInternalError, "internal error");
    }
    phase_ = Phase::Closed;
    solving_.store(false);
  }

  void wait_for_messages() {
    std::unique_lock<std::mutex> lock(inbox_mutex_);
    inbox_cv_.wait(lock, [&] { return stop_.load() || !inbox_.empty(); });
  }

  std::optional<std::string> next_request() {
    std::lock_guard<std::mutex> lock(inbox_mutex_);
    if (inbox_.empty()) return std::nullopt;
    std::string text = std::move(inbox_.front());
    inbox_.pop_front();
    inbox_waiting_.store(!inbox_.empty(), std::memory_order_release);
    return text;
  }

  // Handles requests in order until the inbox is empty or one of them ends this stretch: a run
  // is to start (between runs) or the live run is to end (at an observer point, `live`). The
  // rest wait for the next run's first observer point or for the end of this run.
  void drain(bool live) {
    while (!stop_.load()) {
      std::optional<std::string> text = next_request();
      if (!text) return;
      handle(*text, live);
      if (live ? cancel_run_.load() : phase_ == Phase::Solving) return;
    }
  }

  // A start or set_* made ready: the problem and surface the next run starts from.
  struct Change {
    engine::Problem problem;
    engine::Model model;
    std::optional<protocol::BoundarySources> sources;  // a start's
    std::optional<protocol::SessionOptions> options;   // a start's
    std::vector<protocol::EventMessage> events;        // sent when it is applied
    Phase next = Phase::Solving;
  };

  // The phase changes, all here: logged at debug level.
  void enter(Phase next) {
    if (next != phase_) spdlog::debug("session {}: {} -> {}", id_, to_string(phase_), to_string(next));
    phase_ = next;
  }

  void run() {
    cancel_run_.store(stop_.load());
    run_base_ = status_.iteration;
    if (status_.iteration == 0 && status_.area == 0.0) {
      // Nothing measured yet (a fresh start): the first frame shows the initial surface's own
      // figures, not zeros.
      status_.area = engine::surface_area(model_.mesh);
      status_.volume = engine::enclosed_volume(model_);
      status_.vertices = model_.mesh.num_vertices();
      status_.faces = model_.mesh.num_faces();
    }
    step_ = -1;
    post_frame(model_, SessionState::Running, false);
    engine::SolveRun run;
    solving_.store(true);
    // The solver iterates only on an engine slot (taken here, passed on between iterations
    // by on_iteration, given back while paused and when the run ends).
    EngineLease lease(limits_.scheduler, EngineScheduler::Priority::Interactive, &cancel_run_);
    lease_ = &lease;
    struct LeaseReset {
      EngineLease*& ref;
      ~LeaseReset() { ref = nullptr; }
    } lease_reset{lease_};
    try {
      // A small edge_length must not grow the mesh past this server's vertex limit.
      engine::SolverOptions solver_options;
      solver_options.max_vertices = limits_.max_vertices;
      // One entry point for a plain solve, a boundary process and a sweep (engine/solve.hpp):
      // every step's iterations reach the client like one run's, with the step in status
      // messages and the engine's typed events as session events.
      engine::SolveObserver observer;
      observer.iteration = [this](int step, const engine::Model& m, const engine::IterationStatus& s) {
        on_iteration(step, m, s);
      };
      observer.event = [this](const engine::SolverEvent& e) { on_event(e); };
      run = engine::solve(problem_, model_, observer, &cancel_run_, solver_options);
    } catch (const std::exception& e) {
      solving_.store(false);
      live_ = nullptr;
      step_ = -1;
      spdlog::warn("session {}: solver failed: {}", id_, e.what());
      // Engine fields name its own vectors ("/cables/0"): the client wrote one boundaries array.
      const auto* invalid = dynamic_cast<const engine::InvalidInput*>(&e);
      send_error(invalid ? protocol::make_error(protocol::in_document(*invalid, sources_))
                         : protocol::make_error(e));
      if (pending_) {
        apply_pending();
      } else {
        enter(Phase::Failed);
      }
      return;
    }
    solving_.store(false);
    live_ = nullptr;
    if (stop_.load()) return;
    if (pending_) {
      // The run ended for a start or set_*: no done for it; the change starts the next one.
      step_ = -1;
      apply_pending();
      return;
    }
    // A copy: done's report is measured on result.model, the next run starts from model_.
    model_ = run.result.model;
    update_status(run.result.status);
    run.result.status = status_;
    finish(run);
    enter(Phase::Done);
    if (!run.stepped()) return;
    // The process has run: the session now holds the surface at the boundaries it reached, and
    // resume, step, set_control and set_boundaries continue from there as for any problem.
    problem_.boundaries = model_.curves;
    if (problem_.sweep && !run.per_step_parameter.empty()) {
      // The session now holds the sweep's kept state: its control is that step's.
      const engine::Sweep::Kind k = problem_.sweep->control;
      problem_.control = {k == engine::Sweep::Kind::T          ? engine::Control::Kind::T
                          : k == engine::Sweep::Kind::Pressure ? engine::Control::Kind::Pressure
                                                               : engine::Control::Kind::Volume,
                          run.stopped_at_branch_end && run.branch_end_step > 0
                              ? run.last_stable_parameter
                              : run.per_step_parameter.back()};
    }
    problem_.process.reset();
    problem_.sweep.reset();
    step_ = -1;
    spdlog::info("session {}: process ended after {} of {} steps", id_, run.steps_done,
                 run.planned_steps);
  }

  // The engine's typed events as the session's event messages (docs/API.md).
  void on_event(const engine::SolverEvent& e) {
    const int iteration = run_base_ + e.iteration;
    switch (e.kind) {
      case engine::SolverEvent::Kind::Step:
        send_event(protocol::kEventProcessStep, e.description,
                   {{"step", e.step}, {"steps", e.steps}, {"iteration", iteration}});
        return;
      case engine::SolverEvent::Kind::WarmStart:
        send_event(protocol::kEventWarmStart, e.description,
                   {{"step", e.step}, {"iteration", iteration}});
        return;
      case engine::SolverEvent::Kind::Topology:
        // The solver cut a neck, closed a hole, or the film changed sides.
        send_event(protocol::kEventTopologyChange, e.description,
                   {{"components", e.components},
                    {"orientable", e.orientable},
                    {"vertices_before", e.vertices_before},
                    {"vertices_after", e.vertices_after},
                    {"iteration", iteration}});
        return;
      case engine::SolverEvent::Kind::VertexCount:
        // Density control added or removed vertices as the area changed.
        send_event(protocol::kEventVertexCountChange, e.description,
                   {{"vertices_before", e.vertices_before},
                    {"vertices_after", e.vertices_after},
                    {"iteration", iteration}});
        return;
      case engine::SolverEvent::Kind::BranchEnd:
        return;  // in done's report ("events", "branch_message")
    }
  }

  // Sends the last frame, the converged event and done for a run that ended.
  void finish(engine::SolveRun& run) {
    const engine::SolveResult& result = run.result;
    const bool converged = result.reason == engine::StopReason::Converged;
    frame_mode_ = protocol::mode_attribute(result);
    if (frame_mode_.size() != static_cast<std::size_t>(model_.mesh.num_vertices())) frame_mode_.clear();
    post_frame(model_, converged ? SessionState::Converged : SessionState::Stopped, true);
    if (converged) {
      protocol::EventMessage event{protocol::kEventConverged, result.message,
                                   {{"iteration", status_.iteration}}};
      post_text(encode(event));
    }
    protocol::ReportExtras extras;
    extras.version = version();
    extras.sources = sources_;
    protocol::DoneMessage done{engine::to_string(result.reason), result.message,
                               protocol::make_report(run, extras)};
    // Logged first: once the client holds done, the log already says so.
    spdlog::info("session {}: done ({}) after {} iterations", id_, done.reason,
                 status_.iteration);
    post_text(encode(done));
  }

  void on_iteration(int step, const engine::Model& model, const engine::IterationStatus& s) {
    metrics_.add_iteration();
    iterations_.fetch_add(1, std::memory_order_relaxed);
    live_ = &model;
    step_ = step;
    update_status(s);
    // A step request's count ran out: the run itself moves to Paused.
    if (steps_left_ > 0 && --steps_left_ == 0) enter(Phase::Paused);
    if (inbox_waiting_.load(std::memory_order_acquire)) drain(true);
    if (phase_ == Phase::Solving) post_frame(model, SessionState::Running, false);
    if (phase_ == Phase::Paused && !cancel_run_.load()) park(model);
    // The frame of this iteration is posted: a good moment to let the next session in.
    if (lease_ && !cancel_run_.load()) lease_->checkpoint();
  }

  // Paused: the run waits at this observer point (its solver state is on this thread's stack)
  // for a request that moves it on: resume or step continue, stop or a start / set_* end it.
  void park(const engine::Model& model) {
    solving_.store(false);
    post_frame(model, SessionState::Paused, true);
    spdlog::info("session {}: paused at iteration {}", id_, status_.iteration);
    if (lease_) lease_->suspend();  // a paused session holds no engine slot
    while (phase_ == Phase::Paused && !cancel_run_.load() && !stop_.load()) {
      wait_for_messages();
      drain(true);
    }
    solving_.store(true);
    if (lease_) lease_->resume();
  }

  void update_status(const engine::IterationStatus& s) {
    status_ = s;
    status_.iteration = run_base_ + s.iteration;
    status_.seconds = std::chrono::duration<double>(Clock::now() - started_at_).count();
  }

  const engine::Model& current_model() const { return live_ ? *live_ : model_; }

  // Queues a copy of the surface; routine frames at most at the frame rate, forced ones
  // (pause, end of a run) always, since they carry a state change the client must see.
  void post_frame(const engine::Model& model, SessionState state, bool force) {
    const Clock::time_point now = Clock::now();
    if (!force && now < next_frame_) return;
    next_frame_ = now + frame_interval_;
    FrameSnapshot frame;
    frame.mesh = model.mesh;
    frame.mode = std::move(frame_mode_);
    frame_mode_.clear();
    frame.status = status_;
    frame.status.vertices = model.mesh.num_vertices();
    frame.status.faces = model.mesh.num_faces();
    frame.state = state;
    // A process shows its step (0 before it starts); after it ended, problem_ has none.
    frame.step = problem_.process || problem_.sweep ? std::max(step_, 0) : -1;
    frame.format = options_.frame_format;
    frame.normals = options_.normals;
    frame.posted_us = unix_micros();
    outbox_.post_frame(std::move(frame), metrics_);
  }

  // Queues a text for the client. A client that lets more than max_outbox_bytes pile up is not
  // reading: its connection is closed (the solver never waits for it).
  void post_text(std::string text, bool error = false) {
    const bool transport_full = error && sink_->pending_bytes() > kMaxTransportBytes;
    if (outbox_.post_text(std::move(text), limits_.max_outbox_bytes, error, transport_full)) {
      return;
    }
    if (overflowed_.exchange(true)) return;
    spdlog::warn("session {}: the client is not reading its messages ({}); closing", id_,
                 error ? "error replies pile up behind a full transport"
                       : std::to_string(limits_.max_outbox_bytes) + " bytes waiting");
    sink_->close(kClosePolicyViolation, "the client does not read its messages");
    request_stop();
  }

  void send_error(const protocol::ErrorMessage& error) {
    spdlog::info("session {}: error {} at '{}': {}", id_, error.code, error.pointer,
                 error.message);
    post_text(encode(error), true);
  }

  void send_event(const char* kind, const std::string& message, nlohmann::json data) {
    post_text(encode(protocol::EventMessage{kind, message, std::move(data)}));
  }

  static Request request_of(const protocol::ClientMessage& message) {
    struct Of {
      Request operator()(const protocol::StartMessage&) const { return Request::Start; }
      Request operator()(const protocol::SetControlMessage&) const { return Request::SetControl; }
      Request operator()(const protocol::SetBoundariesMessage&) const { return Request::SetBoundaries; }
      Request operator()(const protocol::SetVerticesMessage&) const { return Request::SetVertices; }
      Request operator()(const protocol::PauseMessage&) const { return Request::Pause; }
      Request operator()(const protocol::ResumeMessage&) const { return Request::Resume; }
      Request operator()(const protocol::StepMessage&) const { return Request::Step; }
      Request operator()(const protocol::StopMessage&) const { return Request::Stop; }
      Request operator()(const protocol::ExportMessage&) const { return Request::Export; }
      Request operator()(const protocol::PingMessage&) const { return Request::Ping; }
    };
    return std::visit(Of{}, message);
  }

  // One request: the transition table says what it does in the current phase, and this is
  // the one place that does it. `live`: at an observer point of the running solver.
  void handle(const std::string& text, bool live) {
    protocol::ClientMessage message;
    try {
      message = protocol::parse_client_message(text);
    } catch (const std::exception& e) {
      send_error(protocol::make_error(e));
      return;
    }
    const Request request = request_of(message);
    const Transition t = transition(phase_, request);
    try {
      switch (t.action) {
        case Action::Refuse:
          throw ApiError(409, protocol::kErrorBadState, t.refusal, "/type");
        case Action::Reply:
          reply(message);
          return;
        case Action::Replace: {
          Change change = std::visit([&](auto& m) { return prepare(m); }, message);
          change.next = t.next;
          if (live) {
            // Applied once the run has ended (it ends after this observer point).
            pending_ = std::move(change);
            cancel_run_.store(true);
          } else {
            pending_ = std::move(change);
            apply_pending();
          }
          return;
        }
        case Action::Park:
          steps_left_ = 0;
          enter(Phase::Paused);
          return;
        case Action::Keep:
          if (request == Request::Pause) steps_left_ = 0;
          enter(t.next);
          return;
        case Action::Continue:
        case Action::Run: {
          const auto* step = std::get_if<protocol::StepMessage>(&message);
          steps_left_ = step ? step->count : 0;
          if (step) {
            spdlog::info("session {}: step {}", id_, step->count);
          } else {
            spdlog::info("session {}: resume", id_);
          }
          enter(Phase::Solving);  // Run: from the surface held, Continue: the run goes on
          return;
        }
        case Action::EndRun:
          spdlog::info("session {}: stop", id_);
          cancel_run_.store(true);  // the run ends after this observer point and sends done
          return;
        case Action::EndHeld: {
          // A run waiting behind a pause never started: end it with the surface as it stands.
          spdlog::info("session {}: stop", id_);
          engine::SolveRun held;
          held.result.model = model_;
          held.result.status = status_;
          held.result.reason = engine::StopReason::Cancelled;
          held.result.message = "stopped before the run resumed";
          finish(held);
          enter(Phase::Done);
          return;
        }
      }
    } catch (const ApiError& e) {
      send_error(e.error());
    } catch (const std::exception& e) {
      protocol::ErrorMessage error = protocol::make_error(e);
      // Problem fields named by the engine sit under "problem" in a start message.
      if (std::holds_alternative<protocol::StartMessage>(message)) {
        error = prefixed(error, "/problem");
      }
      send_error(error);
    }
  }

  void reply(protocol::ClientMessage& message) {
    if (auto* ping = std::get_if<protocol::PingMessage>(&message)) {
      post_text(encode(protocol::PongMessage{ping->token}));
      return;
    }
    if (auto* e = std::get_if<protocol::ExportMessage>(&message)) {
      spdlog::info("session {}: export {}", id_, protocol::to_string(e->format));
      post_text(encode(protocol::make_export_result(current_model().mesh, e->format)));
    }
  }

  // Applies the prepared start or set_*: the surface and problem the next run starts from.
  void apply_pending() {
    Change change = std::move(*pending_);
    pending_.reset();
    if (change.options) {
      // A start: a new problem with its own counters and frame rate.
      options_ = *change.options;
      const double rate = std::min(limits_.max_frame_rate, options_.max_frame_rate);
      frame_interval_ = std::chrono::duration_cast<Clock::duration>(
          std::chrono::duration<double>(1.0 / std::max(rate, 1e-3)));
      next_frame_ = Clock::time_point();
      status_ = engine::IterationStatus{};
      run_base_ = 0;
      started_at_ = Clock::now();
      steps_left_ = 0;
    }
    if (change.sources) sources_ = std::move(*change.sources);
    problem_ = std::move(change.problem);
    model_ = std::move(change.model);
    for (protocol::EventMessage& e : change.events) post_text(encode(e));
    enter(change.next);
    // Held by a pause with a new surface (set_vertices while paused): show it anyway.
    if (phase_ == Phase::Held) post_frame(model_, SessionState::Paused, true);
  }

  // set_boundaries replaces fixed curves and moves supports; set_control changes a film's
  // control, a cluster's body controls and cable lengths. What a problem does not have is
  // refused, and a running process moves its boundaries itself.
  void check_changeable(const char* what) const {
    if (problem_.process || problem_.sweep) {
      throw ApiError(409, protocol::kErrorBadState,
                     std::string(what) +
                         " is refused while a boundary process runs (it moves the boundaries "
                         "itself); wait for done or send stop first",
                     "/type");
    }
  }
  // The problem's supports in the order set_boundaries lists them: a cluster's table, then the
  // on_surface boundaries' supports.
  static void move_supports(engine::Problem& problem, const std::vector<engine::Surface>& supports) {
    if (supports.empty()) return;
    std::size_t k = 0;
    if (!problem.bodies.empty() && problem.support) problem.support = supports[k++];
    for (engine::SurfaceBoundary& b : problem.surface_boundaries) b.surface = supports[k++];
  }
  [[noreturn]] static void refuse(const std::string& text, const char* pointer) {
    throw ApiError(400, protocol::kErrorInvalidInput, text + "; send start with a new problem",
                   pointer);
  }

  // The Replace requests made ready (validated, the surface built) without touching the
  // session's problem or surface: those change only in apply_pending.
  template <class M>
  Change prepare(M&) {
    throw std::logic_error("not a start or set_* message");
  }

  Change prepare(protocol::StartMessage& m) {
    check_vertex_limit(m.problem, limits_.max_vertices, "/problem");
    Change c;
    try {
      c.model = engine::build_initial_model(m.problem);
    } catch (const engine::InvalidInput& e) {
      throw protocol::in_document(e, m.sources);
    }
    c.problem = std::move(m.problem);
    c.sources = std::move(m.sources);
    c.options = m.options;
    const double rate = std::min(limits_.max_frame_rate, m.options.max_frame_rate);
    spdlog::info("session {}: start, {} vertices, {} faces, {:.0f} frames/s", id_,
                 c.model.mesh.num_vertices(), c.model.mesh.num_faces(), rate);
    c.events.push_back({protocol::kEventStarted, "solving",
                        {{"vertices", c.model.mesh.num_vertices()},
                         {"faces", c.model.mesh.num_faces()}}});
    return c;
  }

  Change prepare(protocol::SetControlMessage& m) {
    check_changeable("set_control");
    const bool cluster = !problem_.bodies.empty();
    if (m.control && cluster)
      refuse("set_control's \"control\" changes a film's control, and this problem is a bubble "
             "cluster, whose bodies hold their own volumes or pressures (send \"bodies\")",
             "/control");
    if (!m.bodies.empty() && !cluster)
      refuse("set_control's \"bodies\" changes a cluster's body controls, and this problem has "
             "no bodies",
             "/bodies");
    if (!m.cable_lengths.empty() && problem_.cables.empty())
      refuse("set_control's \"cables\" changes cable lengths, and this problem has no cables",
             "/cables");
    Change c;
    c.model = current_model();
    c.problem = problem_;
    if (m.control) c.problem.control = *m.control;
    if (!m.bodies.empty()) {
      c.model = engine::with_body_controls(c.model, m.bodies);
      for (std::size_t b = 0; b < m.bodies.size(); ++b) c.problem.bodies[b].control = m.bodies[b];
    }
    if (!m.cable_lengths.empty()) {
      c.model = engine::with_cable_lengths(c.model, m.cable_lengths);
      for (std::size_t k = 0; k < m.cable_lengths.size(); ++k)
        c.problem.cables[k].length = m.cable_lengths[k];
    }
    spdlog::info("session {}: set_control {}", id_,
                 dump_json(protocol::to_json(protocol::ClientMessage{m})));
    if (!m.bodies.empty() || !m.cable_lengths.empty()) {
      c.events.push_back({protocol::kEventWarmStart,
                          m.bodies.empty() ? "the surface follows the new cable lengths"
                                           : "the bubbles follow their new volumes and pressures",
                          {{"iteration", status_.iteration}}});
    }
    return c;
  }

  Change prepare(protocol::SetBoundariesMessage& m) {
    check_changeable("set_boundaries");
    const bool cluster = !problem_.bodies.empty();
    if (!problem_.cables.empty())
      refuse("set_boundaries replaces fixed boundary curves, and this problem is held by cables",
             "/boundaries");
    if (cluster && !m.boundaries.empty())
      refuse("a bubble cluster has no boundary curves; set_boundaries can only move its support "
             "({\"type\": \"on_surface\", \"surface\": ...})",
             "/boundaries");
    // Supports move all together or not at all, each staying the same kind of surface. A
    // cluster's one support is its table.
    std::vector<engine::Surface> current_supports;
    if (cluster && problem_.support) current_supports.push_back(*problem_.support);
    for (const engine::SurfaceBoundary& b : problem_.surface_boundaries)
      current_supports.push_back(b.surface);
    const std::size_t supports = current_supports.size();
    if (cluster && m.supports.empty())
      refuse("a bubble cluster has no boundary curves; set_boundaries can only move its support",
             "/boundaries");
    if (!m.supports.empty() && m.supports.size() != supports) {
      throw ApiError(400, protocol::kErrorInvalidInput,
                     "set_boundaries moves every support of the problem's " +
                         std::to_string(supports) +
                         (cluster ? " supports" : " on_surface boundaries") + " or none, got " +
                         std::to_string(m.supports.size()),
                     "/boundaries");
    }
    for (std::size_t k = 0; k < m.supports.size(); ++k) {
      if (m.supports[k].kind() != current_supports[k].kind()) {
        throw ApiError(400, protocol::kErrorInvalidInput,
                       "support " + std::to_string(k) + " must stay the same kind of surface",
                       "/boundaries");
      }
    }
    Change c;
    c.problem = problem_;
    c.problem.boundaries = m.boundaries;
    move_supports(c.problem, m.supports);
    if (m.warm_start) {
      c.model = engine::with_boundaries(current_model(), m.boundaries);
      if (!m.supports.empty()) c.model = engine::with_supports(c.model, m.supports);
      c.events.push_back({protocol::kEventWarmStart, "the surface follows the new boundary",
                          {{"iteration", status_.iteration}}});
    } else {
      c.model = engine::build_initial_model(c.problem);
    }
    spdlog::info("session {}: set_boundaries ({} curves, warm start {})", id_,
                 m.boundaries.size(), m.warm_start);
    return c;
  }

  Change prepare(protocol::SetVerticesMessage& m) {
    Change c;
    c.problem = problem_;
    c.problem.vertices = m.vertices;
    // The client's mesh is resampled to the new count.
    if (c.problem.initial.kind == engine::InitialSpec::Kind::Mesh) c.problem.initial.mesh_vertices = m.vertices;
    check_vertex_limit(c.problem, limits_.max_vertices, "");
    c.model = engine::build_initial_model(c.problem);
    spdlog::info("session {}: set_vertices {} -> {} vertices", id_, m.vertices,
                 c.model.mesh.num_vertices());
    c.events.push_back({protocol::kEventVertexCountChange, "a new initial surface",
                        {{"vertices", c.model.mesh.num_vertices()},
                         {"faces", c.model.mesh.num_faces()}}});
    return c;
  }

  // ------------------------------------------------------------------------------------------
  // Sender thread: encodes frames and writes everything to the sink in order.

  void sender_main() {
    try {
      while (std::optional<Outbox::Item> item = outbox_.next(*sink_)) {
        if (!item->frame) {
          sink_->send_text(item->text);
          continue;
        }
        const FrameSnapshot& f = *item->frame;
        protocol::StatusMessage status = protocol::make_status(f.status, f.mesh, f.state);
        status.step = f.step;
        protocol::FrameOptions options;
        options.format = f.format;
        options.normals = f.normals;
        nlohmann::json extras = protocol::frame_extras(f.status);
        // When the engine posted the frame (Unix microseconds): clients measure latency.
        extras["posted_us"] = f.posted_us;
        if (f.step >= 0) extras["step"] = f.step;  // a boundary process's step
        std::string glb;
        try {
          // Encoding takes a core as an iteration does: it runs on an engine slot (ahead of
          // the solvers waiting), so solvers and encoders together never exceed the cores.
          EngineLease lease(limits_.scheduler, EngineScheduler::Priority::Frame, &stop_, 1);
          glb = protocol::encode_mesh_glb(f.mesh, options, extras, f.mode.empty() ? nullptr : &f.mode);
        } catch (const std::exception& e) {
          spdlog::warn("session {}: frame not encodable: {}", id_, e.what());
          continue;
        }
        if (!sink_->send_text(encode(status)) || !sink_->send_binary(glb)) continue;
        metrics_.frames_sent.fetch_add(1, std::memory_order_relaxed);
        frames_.fetch_add(1, std::memory_order_relaxed);
        metrics_.frame_bytes_sent.fetch_add(glb.size(), std::memory_order_relaxed);
      }
    } catch (const std::exception& e) {
      spdlog::error("session {}: sender failed: {}", id_, e.what());
      sink_->close(kCloseInternalError, "internal error");
    }
  }

  const std::string id_;
  const std::shared_ptr<SessionSink> sink_;
  const SessionLimits limits_;
  Metrics& metrics_;

  // Shared between the network thread and the engine thread.
  std::mutex inbox_mutex_;
  std::condition_variable inbox_cv_;
  std::deque<std::string> inbox_;
  std::atomic<bool> inbox_waiting_{false};  // lets on_iteration skip the lock when empty
  std::atomic<bool> stop_{false};
  std::atomic<bool> cancel_run_{false};
  std::atomic<bool> solving_{false};
  std::atomic<bool> overflowed_{false};
  std::atomic<Clock::rep> last_activity_{0};
  std::atomic<std::uint64_t> iterations_{0};
  std::atomic<std::uint64_t> frames_{0};
  Outbox outbox_;

  // Engine thread only.
  Phase phase_ = Phase::Idle;             // session_phase.hpp; every change goes through enter()
  std::optional<Change> pending_;         // a start or set_* waiting for the live run to end
  engine::Problem problem_;
  protocol::BoundarySources sources_;  // where problem_'s boundaries sit in the start message
  engine::Model model_;
  const engine::Model* live_ = nullptr;  // the running solver's model, during on_iteration
  EngineLease* lease_ = nullptr;          // the run's engine slot, during run()
  engine::IterationStatus status_;
  protocol::SessionOptions options_;
  Clock::duration frame_interval_ = std::chrono::milliseconds(33);
  Clock::time_point next_frame_;
  Clock::time_point started_at_ = Clock::now();
  int run_base_ = 0;        // iterations of earlier runs of this start (cumulative counter)
  int steps_left_ = 0;      // > 0: pause after this many more iterations (a step request)
  int step_ = -1;           // the process step being solved, else -1
  std::vector<float> frame_mode_;  // _MODE for the next frame posted (the final one)

  std::mutex join_mutex_;
  std::thread engine_thread_;
  std::thread sender_thread_;
};

Session::Session(std::string id, std::shared_ptr<SessionSink> sink, SessionLimits limits,
                 Metrics& metrics)
    : impl_(std::make_unique<Impl>(std::move(id), std::move(sink), limits, metrics)) {}

Session::~Session() = default;

const std::string& Session::id() const { return impl_->id(); }
bool Session::post(std::string text) { return impl_->post(std::move(text)); }
void Session::reply_error(const protocol::ErrorMessage& error) { impl_->reply_error(error); }
void Session::request_stop() { impl_->request_stop(); }
void Session::join() { impl_->join(); }
bool Session::stop_requested() const { return impl_->stop_requested(); }
Session::Clock::time_point Session::last_activity() const { return impl_->last_activity(); }
bool Session::solving() const { return impl_->solving(); }
std::uint64_t Session::iterations() const { return impl_->iterations(); }
std::uint64_t Session::frames() const { return impl_->frames(); }

}  // namespace plateau::server
