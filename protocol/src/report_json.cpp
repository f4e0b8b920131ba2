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

json event_json(const engine::SolverEvent& e) {
  return {{"iteration", e.iteration},
          {"kind", e.kind == engine::SolverEvent::Kind::Topology ? "topology" : "vertex_count"},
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

}  // namespace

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
  if (!extras.version.empty()) report["version"] = extras.version;
  if (!extras.mesh_file.empty()) report["mesh_file"] = extras.mesh_file;
  if (extras.vertex_mean_curvature) {
    json per_vertex = json::array();
    for (double x : h) per_vertex.push_back(number(x));
    report["vertex_mean_curvature"] = std::move(per_vertex);
  }
  return report;
}

json make_report(const engine::ProcessResult& result, int planned_steps,
                 const ReportExtras& extras) {
  json report = make_report(result.result, extras);
  json& events = report["events"];
  for (std::size_t i = 0; i < events.size(); ++i) {
    events[i]["step"] = i < result.step_of_event.size() ? result.step_of_event[i] : 0;
  }
  json per_step = json::array();
  for (std::size_t k = 0; k < result.per_step.size(); ++k) {
    per_step.push_back(step_json(static_cast<int>(k), result.per_step[k]));
  }
  report["process"] = {{"steps", planned_steps},
                       {"steps_done", result.steps_done},
                       {"per_step", std::move(per_step)}};
  return report;
}

}  // namespace plateau::protocol
