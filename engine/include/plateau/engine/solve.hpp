// The one solve entry point: a plain solve, a boundary process and a sweep all run through
// engine::solve, return the same result type and tell their observer the same typed events.
#pragma once
#include "plateau/engine/process.hpp"
#include "plateau/engine/solver.hpp"

#include <atomic>
#include <functional>
#include <optional>

namespace plateau::engine {

/// What a run was: one solve, or a sequence of solves (a process moving its boundaries, a sweep
/// stepping its control).
enum class RunKind { Single, Process, Sweep };

/// The result of engine::solve. A plain solve is a run of zero steps: per_step holds its one
/// final status, steps_done is 0, step_of_event is all zeros. `result.status.iteration` is the
/// global iteration counter (every step's iterations); per_step[k].iteration stays step k's own.
/// Every other field is that of ProcessResult (process.hpp).
struct SolveRun : ProcessResult {
  RunKind kind = RunKind::Single;
  int planned_steps = 0;       ///< process.steps or sweep.steps; 0 for a plain solve
  std::optional<Sweep> sweep;  ///< the sweep as given (RunKind::Sweep)
  bool stepped() const { return kind != RunKind::Single; }
};

/// What engine::solve reports while it runs. Both parts are optional and are called on the
/// solving thread only.
struct SolveObserver {
  /// After every CVT-CMC iteration: the step (0 for a plain solve and a process's first solve),
  /// the model, and its status with the global iteration counter.
  std::function<void(int step, const Model&, const IterationStatus&)> iteration;
  /// Each event, in order, before the iteration that first shows it: the solver's Topology and
  /// VertexCount events (iteration global, step set), and for a stepped run a Step event when a
  /// step begins (step, steps, iteration: the global count before it) and, for every step after
  /// the first, a WarmStart event (the step starts from the last step's surface). BranchEnd
  /// events (AtBranchEnd::Continue) are sent when the run ends, with their step and iteration.
  std::function<void(const SolverEvent&)> event;
};

/// Solves `problem` from `initial`: a sweep when problem.sweep (solve_sweep), a boundary
/// process when problem.process (solve_process), else one Solver::run. Throws InvalidInput for
/// a bad problem, as those do; `cancel` may be set from another thread.
SolveRun solve(const Problem& problem, Model initial, const SolveObserver& observer = {},
               const std::atomic<bool>* cancel = nullptr, SolverOptions options = {});

/// The same from the problem's own initial model (build_initial_model), with coarse to fine
/// allowed (SolverOptions::initial_from_problem).
SolveRun solve(const Problem& problem, const SolveObserver& observer = {},
               const std::atomic<bool>* cancel = nullptr, SolverOptions options = {});

}  // namespace plateau::engine
