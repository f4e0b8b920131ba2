// The solve report: metrics of a finished run and quality measures of its mesh, as JSON.
#pragma once
#include "plateau/engine/process.hpp"
#include "plateau/engine/solve.hpp"
#include "plateau/engine/solver.hpp"
#include "plateau/protocol/problem_json.hpp"

#include <nlohmann/json.hpp>

#include <optional>
#include <string>

namespace plateau::protocol {

/// What a report carries beyond the solve result itself.
struct ReportExtras {
  std::string version;                 ///< program version ("0.1.0"); omitted when empty
  std::string mesh_file;               ///< where the mesh was written; omitted when empty
  bool vertex_mean_curvature = false;  ///< add the per-vertex H array (null on the boundary)
  /// Where each engine boundary came from in the document (forces.boundaries follow the
  /// document's order); without it the canonical order (curves, on_surface, cables).
  std::optional<BoundarySources> sources;
};

/// The report of a run. Keys: vertices, faces, components, boundary_loops, area, volume, t,
/// pressure, pressure_measured, energy, ecvt_energy, grad_norm, iterations, rounds, flips,
/// topology_events, splits, collapses, seconds, converged, stop_reason, message, min_angle_deg,
/// max_angle_deg, frac_min_angle_below_30, valence_histogram ({"6": count, ...}),
/// mean_curvature_mean, mean_curvature_std, mean_curvature_count, orientable; "bodies"
/// [{volume, target, pressure}], "cables" [{length, target, tension}], "contacts" [{surface,
/// mean_deg, min_deg, max_deg}] (empty arrays when the problem has none), "events"
/// [{iteration, kind ("topology" | "vertex_count"), description, vertices_before,
/// vertices_after}]; "polish" (residual,
/// residual_before, scaled_residual, iterations, passes, area/volume/min_angle before and after,
/// pressure, max_displacement, converged, message) when the polish ran; optionally version,
/// mesh_file, vertex_mean_curvature. Non-finite numbers become null. Run metrics come from result.status,
/// quality measures from the mesh.
nlohmann::json make_report(const engine::SolveResult& result, const ReportExtras& extras = {});

/// The report of a boundary process: make_report of its last step's result (whose metrics are
/// the last step's; its events are every step's, each with its "step", 0 = the first solve),
/// plus "process": {"steps", "steps_done", "per_step": [{step, iteration, round, energy, area,
/// volume, t, pressure, grad_norm, flips, vertices, faces, components, topology_events,
/// orientable, seconds}, ...]} (one entry per solve: the first, then each step done).
/// `planned_steps` is problem.process->steps.
nlohmann::json make_report(const engine::ProcessResult& result, int planned_steps,
                           const ReportExtras& extras = {});
/// With a process or sweep: the branch fields added to its object `out` ("process" or "sweep"):
/// per step "parameter", "converged" and "stability" ({stable, judged_under, index, lowest,
/// pressure}); "parameter" (its name), "branch_end", and at a branch end "branch_end_step",
/// "last_stable_parameter", "branch_message", "stopped_at_branch_end"; "branch_end_estimate"
/// when the lowest eigenvalue was falling (lambda^2 extrapolated to zero).
void add_branch(nlohmann::json& out, const engine::ProcessResult& result);
/// The report of a sweep: make_report of its result (the last stable state under "stop") plus
/// "sweep": {control, from, to, steps, steps_done, at_branch_end, per_step, and the branch fields}.
nlohmann::json make_sweep_report(const engine::ProcessResult& result, const engine::Sweep& sweep,
                                 const ReportExtras& extras = {});
/// The report of any run of engine::solve, the one the CLI, jobs and sessions write: a plain
/// solve's is make_report(run.result), a process's make_report(run, run.planned_steps), a
/// sweep's make_sweep_report(run, *run.sweep). "iterations" is the run's global counter.
nlohmann::json make_report(const engine::SolveRun& run, const ReportExtras& extras = {});
/// "stability" of a report: {stable, judged_under, pressure, unknowns, constraints, message,
/// fixed_pressure: {index, nullity, rigid, lowest: [...], lowest_nonrigid, complete},
/// fixed_volume (when the problem defines a volume)}.
nlohmann::json stability_json(const engine::StabilityResult& s);

}  // namespace plateau::protocol
