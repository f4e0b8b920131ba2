// Boundary processes (paper Figure 12): solve, then move the boundary in steps, warm-starting
// each step from the last, and report the topology changes on the way.
#pragma once
#include "plateau/engine/solver.hpp"

#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace plateau::engine {

struct ProcessResult {
  /// The last step's result; its events are every step's events in order (SolverEvent::iteration
  /// counts iterations over the whole process).
  SolveResult result;
  int steps_done = 0;                     ///< boundary steps completed (0: only the first solve)
  std::vector<IterationStatus> per_step;  ///< final status of the first solve and of each step
  std::vector<int> step_of_event;         ///< per event in result.events: its step (0 = first)
  /// Per solve (parallel to per_step): the parameter (a process: the fraction step / steps; a
  /// sweep: the control's value), whether the solver converged, and the stability analysis when
  /// it ran (problem.stability, or any sweep).
  std::vector<double> per_step_parameter;
  std::vector<bool> per_step_converged;
  std::vector<std::optional<StabilityResult>> per_step_stability;
  /// "fraction" for a process, else the sweep's control ("t", "pressure", "volume").
  std::string parameter = "fraction";
  /// The end of the branch: the first step that did not converge or whose lowest eigenvalue
  /// (under the constraint matching the control) is not positive.
  bool branch_end = false;
  int branch_end_step = -1;          ///< that step
  double last_stable_parameter = 0.0;  ///< the parameter of the last stable step before it
  std::string branch_message;        ///< e.g. "no stable equilibrium beyond pressure 1.9"
  /// The parameter where the lowest eigenvalue reaches zero, extrapolating lambda^2 linearly
  /// through the last two stable steps (near a fold lambda goes like sqrt(d_c - d)); set when
  /// their lowest eigenvalues are positive and falling.
  std::optional<double> branch_end_estimate;
  bool stopped_at_branch_end = false;  ///< AtBranchEnd::Stop ended the run there
};

/// Called with the step number (0 = the first solve) and each iteration's state.
using ProcessObserver = std::function<void(int step, const Model&, const IterationStatus&)>;

/// Runs `problem` from `initial` and then, when problem.process is set, each of its steps: the
/// curves at fraction k / steps between problem.boundaries and process.to, applied with
/// with_boundaries, then solved. Stops early (keeping the last good state) when a step does not
/// converge or is cancelled. Throws InvalidInput("/process/to", ...) for curves that cannot be
/// interpolated (different count, kind or point count).
///
/// With problem.stability every step is polished and analysed, and the end of the branch is
/// detected (ProcessResult::branch_end): under AtBranchEnd::Stop the run ends there and `result`
/// is the last stable step's; under Continue a SolverEvent::Kind::BranchEnd is added and the
/// steps go on.
ProcessResult solve_process(Model initial, const Problem& problem, const SolverOptions& options,
                            const ProcessObserver& observer = {},
                            const std::atomic<bool>* cancel = nullptr);

/// Runs problem.sweep: the control at from + (to - from) k / steps for k = 0 .. steps, each solve
/// warm-started from the last, polished and analysed for stability (problem.stability is implied),
/// with the end of the branch handled as in solve_process. Throws InvalidInput("/sweep/...") for a
/// bad sweep (steps < 1, non-finite values, a volume sweep through values <= 0 on a closed surface).
ProcessResult solve_sweep(Model initial, const Problem& problem, const SolverOptions& options,
                          const ProcessObserver& observer = {},
                          const std::atomic<bool>* cancel = nullptr);

}  // namespace plateau::engine
