#include "plateau/engine/solve.hpp"

#include "plateau/engine/initial.hpp"

#include <string>
#include <utility>

namespace plateau::engine {
namespace {

// Turns the per-step solvers' callbacks into the run's: one global iteration counter, a Step
// (and WarmStart) event when a step begins, each event with its step.
class Relay {
 public:
  Relay(const SolveObserver& observer, bool stepped, int steps)
      : observer_(observer), stepped_(stepped), steps_(steps) {}

  void iteration(int step, const Model& model, const IterationStatus& s) {
    if (step != step_) begin_step(step, model);
    last_local_ = s.iteration;
    if (!observer_.iteration) return;
    IterationStatus global = s;
    global.iteration += base_;
    observer_.iteration(step, model, global);
  }

  // A solver's event: it belongs to the step whose iterations were seen last (a step's events
  // are sent before its solver returns), or to the first when none was seen yet (coarse to fine).
  void solver_event(SolverEvent e) {
    if (step_ < 0) begin_step(0, nullptr);
    e.iteration += base_;
    e.step = step_;
    send(e);
  }

  void send(const SolverEvent& e) const {
    if (observer_.event) observer_.event(e);
  }

 private:
  void begin_step(int step, const Model& model) { begin_step(step, &model); }

  void begin_step(int step, const Model* model) {
    if (step_ >= 0) base_ += last_local_;
    last_local_ = 0;
    step_ = step;
    if (!stepped_) return;
    const int n = model ? model->mesh.num_vertices() : 0;
    SolverEvent e;
    e.kind = SolverEvent::Kind::Step;
    e.iteration = base_;
    e.step = step;
    e.steps = steps_;
    e.description = "step " + std::to_string(step) + " of " + std::to_string(steps_);
    e.vertices_before = e.vertices_after = n;
    send(e);
    if (step == 0) return;
    e.kind = SolverEvent::Kind::WarmStart;
    e.description = "step " + std::to_string(step) + " starts from the surface of step " +
                    std::to_string(step - 1);
    send(e);
  }

  const SolveObserver& observer_;
  const bool stepped_;
  const int steps_;
  int step_ = -1;      // the step whose iterations were seen last
  int base_ = 0;       // iterations of the steps before it
  int last_local_ = 0; // its own iterations so far
};

}  // namespace

SolveRun solve(const Problem& problem, Model initial, const SolveObserver& observer,
               const std::atomic<bool>* cancel, SolverOptions options) {
  SolveRun run;
  run.kind = problem.sweep ? RunKind::Sweep : problem.process ? RunKind::Process : RunKind::Single;
  run.planned_steps = problem.sweep ? problem.sweep->steps : problem.process ? problem.process->steps : 0;
  run.sweep = problem.sweep;
  Relay relay(observer, run.stepped(), run.planned_steps);
  if (observer.event) options.on_event = [&relay](const SolverEvent& e) { relay.solver_event(e); };
  const ProcessObserver per_step = [&relay](int step, const Model& m, const IterationStatus& s) {
    relay.iteration(step, m, s);
  };

  if (!run.stepped()) {
    Solver solver(std::move(initial), problem, options);
    const Observer one = [&relay](const Model& m, const IterationStatus& s) { relay.iteration(0, m, s); };
    run.result = solver.run(one, cancel);
    run.per_step = {run.result.status};
    run.per_step_parameter = {0.0};
    run.per_step_converged = {run.result.converged()};
    run.per_step_stability = {run.result.stability};
    run.step_of_event.assign(run.result.events.size(), 0);
    return run;
  }

  ProcessResult p = run.kind == RunKind::Sweep
                        ? solve_sweep(std::move(initial), problem, options, per_step, cancel)
                        : solve_process(std::move(initial), problem, options, per_step, cancel);
  static_cast<ProcessResult&>(run) = std::move(p);
  // The global counter: every step's iterations (under AtBranchEnd::Stop the kept state may be
  // an earlier step's, but the run did all of them).
  int total = 0;
  for (const IterationStatus& s : run.per_step) total += s.iteration;
  run.result.status.iteration = total;
  for (std::size_t i = 0; i < run.result.events.size(); ++i) {
    if (run.result.events[i].kind != SolverEvent::Kind::BranchEnd) continue;
    SolverEvent e = run.result.events[i];
    e.step = i < run.step_of_event.size() ? run.step_of_event[i] : 0;
    e.components = run.result.status.components;
    e.orientable = run.result.status.orientable;
    relay.send(e);
  }
  return run;
}

SolveRun solve(const Problem& problem, const SolveObserver& observer,
               const std::atomic<bool>* cancel, SolverOptions options) {
  options.initial_from_problem = true;  // coarse to fine applies (solver.hpp)
  return solve(problem, build_initial_model(problem), observer, cancel, std::move(options));
}

}  // namespace plateau::engine
