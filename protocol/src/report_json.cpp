// The solve report.
#include "plateau/protocol/report_json.hpp"

#include "plateau/engine/quality.hpp"

#include <cmath>
#include <string>
#include <vector>

namespace plateau::protocol {
namespace {

using json = nlohmann::json;

// nlohmann writes NaN as null anyway; saying so here keeps the report's meaning independent of
// that library detail (a stalled run can leave an infinite gradient norm, say).
json number(double x) {
  return std::isfinite(x) ? json(x) : json(nullptr);
}

const char* kind_name(engine::SolverEvent::Kind kind) {
  switch (kind) {
    case engine::SolverEvent::Kind::Topology: return "topology";
    case engine::SolverEvent::Kind::VertexCount: return "vertex_count";
    case engine::SolverEvent::Kind::BranchEnd: return "branch_end";
    case engine::SolverEvent::Kind::Step: return "step";
    case engine::SolverEvent::Kind::WarmStart: return "warm_start";
  }
  return "topology";
}

json event_json(const engine::SolverEvent& e) {
  return {{"iteration", e.iteration},
          {"kind", kind_name(e.kind)},
          {"description", e.description},
          {"vertices_before", e.vertices_before},
          {"vertices_after", e.vertices_after}};
}

json step_json(int step, const engine::IterationStatus& s) {
  return {{"step", step},
          {"iteration", s.iteration},
          {"round", s.round},
          {"energy", number(s.energy)},
          {"area", number(s.area)},
          {"volume", number(s.volume)},
          {"t", number(s.t)},
          {"pressure", number(s.pressure)},
          {"grad_norm", number(s.grad_norm)},
          {"flips", s.flips},
          {"vertices", s.vertices},
          {"faces", s.faces},
          {"components", s.components},
          {"topology_events", s.topology_events},
          {"orientable", s.orientable},
          {"seconds", number(s.seconds)}};
}

json vec_json(const engine::Vec3& v) {
  return json::array({number(v.x()), number(v.y()), number(v.z())});
}

json wrench_json(const engine::Wrench& w) {
  return {{"force", vec_json(w.force)}, {"moment", vec_json(w.moment)}};
}

json support_json(const engine::SupportForce& f) {
  json j = wrench_json(f.total);
  j["pull"] = wrench_json(f.pull);
  j["pressure_load"] = wrench_json(f.pressure);
  j["normal"] = number(f.normal);
  j["tangential"] = number(f.tangential);
  return j;
}

json count_json(const engine::StabilityCount& c) {
  json lowest = json::array();
  for (double l : c.lowest) lowest.push_back(number(l));
  return {{"index", c.index},
          {"nullity", c.nullity},
          {"rigid", c.rigid},
          {"lowest", std::move(lowest)},
          {"lowest_nonrigid", number(c.lowest_nonrigid)},
          {"complete", c.complete}};
}

}  // namespace

json stability_json(const engine::StabilityResult& s) {
  json j = {{"stable", s.stable},
            {"judged_under", s.judged_under},
            {"pressure", number(s.pressure)},
            {"unknowns", s.unknowns},
            {"constraints", s.constraints},
            {"message", s.message},
            {"fixed_pressure", count_json(s.fixed_pressure)}};
  if (s.fixed_volume) j["fixed_volume"] = count_json(*s.fixed_volume);
  return j;
}

static json forces_json(const engine::ForcesResult& f, const std::optional<BoundarySources>& given,
                 std::size_t curves, std::size_t surfaces, std::size_t cables, bool cluster) {
  json units = {{"length", f.metres_per_unit == 1.0 ? "m" : "mm"},
                {"tension", number(f.tension)},
                {"physical", f.physical}};
  // Document order: the sources when they cover the engine's boundaries, else the canonical one.
  BoundarySources src;
  if (given && given->curves.size() == f.curves.size() && given->cables.size() == f.cables.size() &&
      (cluster || given->surfaces.size() == f.surfaces.size())) {
    src = *given;
  } else {
    int next = 0;
    for (std::size_t i = 0; i < curves; ++i) src.curves.push_back(next++);
    if (!cluster)
      for (std::size_t i = 0; i < surfaces; ++i) src.surfaces.push_back(next++);
    for (std::size_t i = 0; i < cables; ++i) src.cables.push_back(next++);
  }
  const std::size_t total = src.curves.size() + src.surfaces.size() + src.cables.size();
  json boundaries = json::array();
  for (std::size_t i = 0; i < total; ++i) boundaries.push_back(nullptr);
  const auto place = [&](int at, json value) {
    if (at >= 0 && static_cast<std::size_t>(at) < total) boundaries[at] = std::move(value);
  };
  for (std::size_t i = 0; i < src.curves.size() && i < f.curves.size(); ++i) {
    json j = wrench_json(f.curves[i]);
    j["kind"] = "curve";
    place(src.curves[i], std::move(j));
  }
  if (!cluster)
    for (std::size_t i = 0; i < src.surfaces.size() && i < f.surfaces.size(); ++i) {
      json j = support_json(f.surfaces[i]);
      j["kind"] = "on_surface";
      place(src.surfaces[i], std::move(j));
    }
  for (std::size_t i = 0; i < src.cables.size() && i < f.cables.size(); ++i) {
    json j = wrench_json(f.cables[i]);
    j["kind"] = "cable";
    j["tension"] = i < f.cable_tensions.size() ? number(f.cable_tensions[i]) : json(nullptr);
    place(src.cables[i], std::move(j));
  }
  json out = {{"units", std::move(units)},
              {"pressure_pa", number(f.pressure_pa)},
              {"boundaries", std::move(boundaries)}};
  if (cluster && !f.surfaces.empty()) out["support"] = support_json(f.surfaces[0]);
  return out;
}

json make_report(const engine::SolveResult& result, const ReportExtras& extras) {
  const engine::Mesh& mesh = result.model.mesh;
  const engine::IterationStatus& s = result.status;
  const engine::Topology topo = engine::build_topology(mesh);
  const engine::AngleStats angles = engine::angle_stats(mesh);
  const std::vector<double> h = engine::mean_curvature(mesh, topo);
  const engine::CurvatureStats hs = engine::curvature_stats(h);

  json valence = json::object();
  for (const auto& [degree, count] : engine::valence_histogram(mesh, topo)) {
    valence[std::to_string(degree)] = count;
  }

  json report = {
      {"vertices", mesh.num_vertices()},
      {"faces", mesh.num_faces()},
      {"components", topo.components},
      {"boundary_loops", topo.boundary_loops.size()},
      {"area", number(s.area)},
      {"volume", number(s.volume)},
      {"t", number(s.t)},
      {"pressure", number(s.pressure)},
      {"pressure_measured", number(result.pressure_measured)},
      {"energy", number(s.energy)},
      {"ecvt_energy", number(s.ecvt)},
      {"grad_norm", number(s.grad_norm)},
      {"iterations", s.iteration},
      {"rounds", s.round},
      {"flips", s.flips},
      {"topology_events", s.topology_events},
      {"splits", s.splits},
      {"collapses", s.collapses},
      {"seconds", number(s.seconds)},
      {"converged", result.converged()},
      {"stop_reason", engine::to_string(result.reason)},
      {"message", result.message},
      {"min_angle_deg", number(angles.min_angle_deg)},
      {"max_angle_deg", number(angles.max_angle_deg)},
      {"frac_min_angle_below_30", number(angles.frac_min_angle_below_30)},
      {"valence_histogram", std::move(valence)},
      {"mean_curvature_mean", number(hs.mean)},
      {"mean_curvature_std", number(hs.std)},
      {"mean_curvature_count", hs.count},
      {"orientable", s.orientable},
  };
  json bodies = json::array();
  for (const engine::BodyResult& b : result.bodies) {
    bodies.push_back({{"volume", number(b.volume)},
                      {"target", number(b.target)},
                      {"pressure", number(b.pressure)}});
  }
  report["bodies"] = std::move(bodies);
  json cables = json::array();
  for (const engine::CableResult& c : result.cables) {
    cables.push_back({{"length", number(c.length)},
                      {"target", number(c.target)},
                      {"tension", number(c.tension)}});
  }
  report["cables"] = std::move(cables);
  json contacts = json::array();
  for (const engine::ContactResult& c : result.contacts) {
    contacts.push_back({{"surface", c.surface},
                        {"mean_deg", number(c.mean_deg)},
                        {"min_deg", number(c.min_deg)},
                        {"max_deg", number(c.max_deg)},
                        {"std_deg", number(c.std_deg)},
                        {"count", c.count},
                        {"center", {number(c.center.x()), number(c.center.y()), number(c.center.z())}},
                        {"radius", number(c.radius)}});
  }
  report["contacts"] = std::move(contacts);
  json events = json::array();
  for (const engine::SolverEvent& e : result.events) events.push_back(event_json(e));
  report["events"] = std::move(events);
  if (result.polish) {
    const engine::PolishResult& p = *result.polish;
    report["polish"] = {
        {"residual", number(p.residual)},
        {"residual_before", number(p.residual_before)},
        {"scaled_residual", number(p.scaled_residual)},
        {"iterations", p.iterations},
        {"passes", p.passes},
        {"area_before", number(p.area_before)},
        {"area_after", number(p.area_after)},
        {"volume_before", number(p.volume_before)},
        {"volume_after", number(p.volume_after)},
        {"min_angle_before_deg", number(p.min_angle_before_deg)},
        {"min_angle_after_deg", number(p.min_angle_after_deg)},
        {"pressure", number(p.pressure)},
        {"max_displacement", number(p.max_displacement)},
        {"converged", p.converged},
        {"message", p.message},
    };
  }
  if (result.forces) {
    report["forces"] = forces_json(*result.forces, extras.sources, result.model.curves.size(),
                                   result.model.surfaces.size(), result.model.cables.size(),
                                   result.model.is_cluster());
    report["pressure_pa"] = number(result.forces->pressure_pa);
  }
  if (result.stability) {
    report["stability"] = stability_json(*result.stability);
  } else if (!result.stability_error.empty()) {
    report["stability"] = {{"error", result.stability_error}};
  }
  if (!extras.version.empty()) report["version"] = extras.version;
  if (!extras.mesh_file.empty()) report["mesh_file"] = extras.mesh_file;
  if (extras.vertex_mean_curvature) {
    json per_vertex = json::array();
    for (double x : h) per_vertex.push_back(number(x));
    report["vertex_mean_curvature"] = std::move(per_vertex);
  }
  return report;
}

namespace {

// The report of a stepped run (a process or a sweep): the last solve's report with each event's
// step, and the per-step entries for the caller's object.
json stepped_report(const engine::ProcessResult& result, const ReportExtras& extras,
                    json& per_step) {
  json report = make_report(result.result, extras);
  json& events = report["events"];
  for (std::size_t i = 0; i < events.size(); ++i) {
    events[i]["step"] = i < result.step_of_event.size() ? result.step_of_event[i] : 0;
  }
  per_step = json::array();
  for (std::size_t k = 0; k < result.per_step.size(); ++k) {
    per_step.push_back(step_json(static_cast<int>(k), result.per_step[k]));
  }
  return report;
}

}  // namespace

json make_report(const engine::ProcessResult& result, int planned_steps,
                 const ReportExtras& extras) {
  json per_step;
  json report = stepped_report(result, extras, per_step);
  report["process"] = {{"steps", planned_steps},
                       {"steps_done", result.steps_done},
                       {"per_step", std::move(per_step)}};
  add_branch(report["process"], result);
  return report;
}

void add_branch(json& out, const engine::ProcessResult& result) {
  json& per_step = out["per_step"];
  for (std::size_t k = 0; k < per_step.size(); ++k) {
    if (k < result.per_step_parameter.size()) per_step[k]["parameter"] = number(result.per_step_parameter[k]);
    if (k < result.per_step_converged.size()) per_step[k]["converged"] = static_cast<bool>(result.per_step_converged[k]);
    if (k < result.per_step_stability.size() && result.per_step_stability[k]) {
      const engine::StabilityResult& s = *result.per_step_stability[k];
      const engine::StabilityCount& c =
          s.judged_under == "fixed_volume" && s.fixed_volume ? *s.fixed_volume : s.fixed_pressure;
      per_step[k]["stability"] = {{"stable", s.stable},
                                  {"judged_under", s.judged_under},
                                  {"index", c.index},
                                  {"lowest", number(c.lowest_nonrigid)},
                                  {"pressure", number(s.pressure)}};
    }
  }
  out["parameter"] = result.parameter;
  out["branch_end"] = result.branch_end;
  if (result.branch_end) {
    out["branch_end_step"] = result.branch_end_step;
    out["last_stable_parameter"] = number(result.last_stable_parameter);
    out["branch_message"] = result.branch_message;
    out["stopped_at_branch_end"] = result.stopped_at_branch_end;
  }
  if (result.branch_end_estimate) out["branch_end_estimate"] = number(*result.branch_end_estimate);
}

json make_sweep_report(const engine::ProcessResult& result, const engine::Sweep& sweep,
                       const ReportExtras& extras) {
  json per_step;
  json report = stepped_report(result, extras, per_step);
  report["sweep"] = {{"control", sweep.control == engine::Sweep::Kind::T          ? "t"
                                 : sweep.control == engine::Sweep::Kind::Pressure ? "pressure"
                                                                                  : "volume"},
                     {"from", number(sweep.from)},
                     {"to", number(sweep.to)},
                     {"steps", sweep.steps},
                     {"steps_done", result.steps_done},
                     {"at_branch_end", sweep.at_branch_end == engine::AtBranchEnd::Stop ? "stop" : "continue"},
                     {"per_step", std::move(per_step)}};
  add_branch(report["sweep"], result);
  return report;
}

json make_report(const engine::SolveRun& run, const ReportExtras& extras) {
  switch (run.kind) {
    case engine::RunKind::Single: return make_report(run.result, extras);
    case engine::RunKind::Process: return make_report(static_cast<const engine::ProcessResult&>(run), run.planned_steps, extras);
    case engine::RunKind::Sweep: break;
  }
  return make_sweep_report(run, *run.sweep, extras);
}

}  // namespace plateau::protocol
