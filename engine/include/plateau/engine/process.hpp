// Boundary processes (paper Figure 12): solve, then move the boundary in steps, warm-starting
// each step from the last, and report the topology changes on the way.
#pragma once
#include "plateau/engine/solver.hpp"

#include <atomic>
#include <functional>
#include <vector>

namespace plateau::engine {

struct ProcessResult {
  /// The last step's result; its events are every step's events in order (SolverEvent::iteration
  /// counts iterations over the whole process).
  SolveResult result;
  int steps_done = 0;                     ///< boundary steps completed (0: only the first solve)
  std::vector<IterationStatus> per_step;  ///< final status of the first solve and of each step
  std::vector<int> step_of_event;         ///< per event in result.events: its step (0 = first)
};

/// Called with the step number (0 = the first solve) and each iteration's state.
using ProcessObserver = std::function<void(int step, const Model&, const IterationStatus&)>;

/// Runs `problem` from `initial` and then, when problem.process is set, each of its steps: the
/// curves at fraction k / steps between problem.boundaries and process.to, applied with
/// with_boundaries, then solved. Stops early (keeping the last good state) when a step does not
/// converge or is cancelled. Throws InvalidInput("/process/to", ...) for curves that cannot be
/// interpolated (different count, kind or point count).
ProcessResult solve_process(Model initial, const Problem& problem, const SolverOptions& options,
                            const ProcessObserver& observer = {},
                            const std::atomic<bool>* cancel = nullptr);

}  // namespace plateau::engine
