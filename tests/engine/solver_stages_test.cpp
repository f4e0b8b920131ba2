// The solver's stages beyond L-BFGS and flips: density control between rounds and the
// polish after convergence, run through Solver::run, against analytic answers (docs/METHOD.md section 8).
#include "plateau/engine/solver.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/quality.hpp"

#include "support/solver_cases.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

using namespace plateau::engine;
using namespace plateau::test;

namespace {

constexpr double kPi = 3.14159265358979323846;

double mean_edge(const Mesh& mesh) {
  const Topology topo = build_topology(mesh);
  double sum = 0.0;
  for (const auto& [a, b] : topo.edges) sum += (mesh.point(a) - mesh.point(b)).norm();
  return sum / topo.num_edges();
}

// Largest distance of a constrained vertex to its curve (density splits put new boundary
// vertices on the curve; nothing may leave it).
double max_off_curve(const Model& model) {
  double worst = 0.0;
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    const VertexConstraint& c = model.constraints[v];
    if (c.curve < 0) continue;
    const Vec3 p = model.mesh.point(v);
    worst = std::max(worst, (model.curves[c.curve].closest_point(p) - p).norm());
  }
  return worst;
}

int count_events(const SolveResult& r, SolverEvent::Kind kind) {
  return static_cast<int>(std::count_if(r.events.begin(), r.events.end(),
                                        [kind](const SolverEvent& e) { return e.kind == kind; }));
}

// The sphere through the unit circle with the cap's volume V: the cap height h solves
// V = pi h (3 + h^2) / 6 on both sides of the hemisphere (cap_height), R = (1 + h^2) / 2h.
double sphere_distance(const Mesh& mesh, double volume) {
  return max_distance_to_cap_sphere(mesh, volume);
}

}  // namespace

TEST_CASE("solver stages: a t sweep inflates a flat disk past the hemisphere at a kept edge length") {
  // The cap on the unit circle from flat (area pi) past the hemisphere (2 pi) to three
  // times the flat area, pi (1 + h^2) = 3 pi at h = sqrt 2, by raising t with a warm start each
  // step. With edge_length set, vertices are added as the area grows, and every triangle's
  // smallest angle stays at or above 30 degrees (Surface Evolver's remeshing falls to 13).
  // The polish is off: this measures the CVT-CMC mesh itself.
  Problem problem = cap_problem(1.0, 400);
  problem.control = {Control::Kind::T, 0.0};
  problem.polish = false;
  Model model = build_initial_model(problem);
  // The edge length of 400 vertices on the flat disk (2N equilateral faces cover the area).
  const double h = std::sqrt(2.0 * kPi / (std::sqrt(3.0) * 400));
  problem.edge_length = h;
  const int n0 = model.mesh.num_vertices();
  double worst_angle = 180.0, worst_fraction = 0.0, last_volume = -1.0, area = 0.0;
  int density_events = 0, steps = 0;
  for (double t = 0.0; t <= 4.0001 && area < 3.0 * kPi; t += 0.25) {
    problem.control.value = t;
    Solver solver(model, problem);
    const SolveResult r = solver.run();
    CAPTURE(t);
    CAPTURE(r.message);
    REQUIRE(r.converged());
    model = r.model;
    ++steps;
    area = r.status.area;
    const AngleStats angles = angle_stats(model.mesh);
    const double volume = r.status.volume;
    const double edge = mean_edge(model.mesh);
    MESSAGE("t " << t << ": N " << model.mesh.num_vertices() << " area/pi " << area / kPi
                 << " volume " << volume << " mean edge/h " << edge / h << " min angle "
                 << angles.min_angle_deg << " below 30: " << angles.frac_min_angle_below_30
                 << " splits " << r.status.splits << " collapses " << r.status.collapses
                 << " max distance to the sphere " << sphere_distance(model.mesh, volume)
                 << " its " << r.status.iteration);
    worst_angle = std::min(worst_angle, angles.min_angle_deg);
    worst_fraction = std::max(worst_fraction, angles.frac_min_angle_below_30);
    density_events += count_events(r, SolverEvent::Kind::VertexCount);
    CHECK(volume > last_volume);
    last_volume = volume;
    CHECK(angles.min_angle_deg >= 30.0);
    CHECK(edge == doctest::Approx(h).epsilon(0.15));
    CHECK(max_off_curve(model) <= 1e-12);
    CHECK_NOTHROW(check_model(model));
    CHECK(build_topology(model.mesh).non_manifold_edges == 0);
    // The surface is the cap of its volume: within a few edge lengths' sagitta of the sphere.
    CHECK(sphere_distance(model.mesh, volume) <= 0.1 * h);
  }
  const int n1 = model.mesh.num_vertices();
  MESSAGE("sweep: " << steps << " steps, N " << n0 << " -> " << n1 << ", area/pi " << area / kPi
                    << ", smallest angle " << worst_angle << ", density events "
                    << density_events);
  CHECK(area >= 3.0 * kPi);
  CHECK(last_volume > 2.0 * kPi / 3.0);  // past the hemisphere
  // The count follows the area (3x) at the kept edge length.
  CHECK(static_cast<double>(n1) / n0 >= 2.5);
  CHECK(density_events > 0);
  CHECK(worst_angle >= 30.0);
  CHECK(worst_fraction == 0.0);
}

TEST_CASE("solver stages: holding the count keeps N while the cap's area doubles") {
  // Without edge_length the count is held near problem.vertices: h follows the area.
  Problem problem = cap_problem(2.0 * kPi / 3.0, 500);  // the hemisphere: area 2 pi
  problem.polish = false;
  Solver solver(build_initial_model(problem), problem);
  const int n0 = solver.model().mesh.num_vertices();
  const SolveResult r = solver.run();
  const AngleStats angles = angle_stats(r.model.mesh);
  MESSAGE("hemisphere, held count: N " << n0 << " -> " << r.model.mesh.num_vertices() << ", area "
                                       << r.status.area << " (2 pi), min angle "
                                       << angles.min_angle_deg << ", splits " << r.status.splits
                                       << " collapses " << r.status.collapses);
  CHECK(r.converged());
  CHECK(std::abs(r.model.mesh.num_vertices() - 500) <= 50);
  CHECK(std::abs(r.status.area - 2 * kPi) / (2 * kPi) <= 3e-3);
  CHECK(angles.min_angle_deg >= 30.0);
}

TEST_CASE("solver stages: with the polish, the catenoid at about 650 vertices is within 1e-3") {
  // docs/METHOD.md section 6: ECVT alone leaves vertices about 7e-3 off the catenoid r = cosh z
  // between rings at z = +-0.6; the polish (normal-only area minimisation, t = 0) reaches 6.8e-4
  // on a prototype. Analytic area pi (1.2 + sinh 1.2) = 8.512024.
  const Problem problem = catenoid_problem(0.6, 650);
  REQUIRE(problem.polish);  // on by default
  Solver solver(build_initial_model(problem), problem);
  const SolveResult r = solver.run();
  REQUIRE(r.converged());
  REQUIRE(r.polish.has_value());
  const PolishResult& p = *r.polish;
  const double dist = max_distance_to_catenoid(r.model.mesh);
  const AngleStats angles = angle_stats(r.model.mesh);
  const double ref = catenoid_area(0.6);
  MESSAGE("catenoid + polish: N " << r.model.mesh.num_vertices() << " max distance " << dist
                                  << " area err " << (p.area_before - ref) / ref << " -> "
                                  << (r.status.area - ref) / ref << " min angle "
                                  << angles.min_angle_deg << " residual " << p.residual_before
                                  << " -> " << p.residual << " max displacement "
                                  << p.max_displacement << " polish its " << p.iterations);
  CHECK(p.converged);
  CHECK(dist <= 1e-3);
  CHECK(angles.min_angle_deg >= 35.0);
  CHECK(r.status.area == p.area_after);
  CHECK(std::abs(r.status.area - ref) < std::abs(p.area_before - ref));
  CHECK(p.residual < p.residual_before);
  CHECK(p.max_displacement > 0.0);
  CHECK(r.model.mesh.x.allFinite());
  CHECK(r.message.find("polish") != std::string::npos);
}

TEST_CASE("solver stages: with the polish, caps V = 0.5 are within 2x of Surface Evolver") {
  // Surface Evolver's max distance to the sphere on the unit circle with V = 0.5:
  // 1.3e-3 at 470 vertices and 3.3e-4 at 1800, smallest angles 42 and 40 degrees.
  struct Case {
    int vertices;
    double evolver;
  };
  for (const Case c : {Case{470, 1.3e-3}, Case{1800, 3.3e-4}}) {
    const double volume = 0.5;
    const Problem problem = cap_problem(volume, c.vertices);
    Solver solver(build_initial_model(problem), problem);
    const SolveResult r = solver.run();
    CAPTURE(c.vertices);
    REQUIRE(r.converged());
    REQUIRE(r.polish.has_value());
    const double dist = max_distance_to_cap_sphere(r.model.mesh, volume);
    const AngleStats angles = angle_stats(r.model.mesh);
    const double hc = cap_height(volume), R = (1 + hc * hc) / (2 * hc);
    MESSAGE("cap + polish N " << r.model.mesh.num_vertices() << ": max distance " << dist
                              << " (Evolver " << c.evolver << "), min angle "
                              << angles.min_angle_deg << ", pressure measured "
                              << r.pressure_measured << " (2/R " << 2 / R << "), residual "
                              << r.polish->residual_before << " -> " << r.polish->residual);
    CHECK(r.polish->converged);
    CHECK(dist <= 2.0 * c.evolver);
    CHECK(angles.min_angle_deg >= 35.0);
    CHECK(std::abs(r.status.volume - volume) / volume <= 1e-12);
    CHECK(r.pressure_measured == doctest::Approx(2.0 / R).epsilon(0.01));
  }
}

TEST_CASE("solver stages: polish off leaves the CVT-CMC optimum and reports no polish") {
  Problem problem = catenoid_problem(0.6, 300);
  problem.polish = false;
  Solver solver(build_initial_model(problem), problem);
  const SolveResult r = solver.run();
  CHECK(r.converged());
  CHECK_FALSE(r.polish.has_value());
  CHECK(r.message.find("polish") == std::string::npos);
}

TEST_CASE("solver stages: absurd edge lengths stay finite, capped and valid") {
  // An edge length far above the surface's size collapses the disk as far as the guards allow;
  // one far below it grows the mesh only up to SolverOptions::max_vertices. Neither may stream
  // a NaN or leave an invalid model.
  for (const double edge : {10.0, 1e-3}) {
    Problem problem = cap_problem(1.0, 300);
    problem.control = {Control::Kind::T, 0.5};
    problem.edge_length = edge;
    problem.max_iterations = 4000;
    SolverOptions options;
    options.max_vertices = 1200;
    int non_finite = 0, observed = 0;
    Solver solver(build_initial_model(problem), problem, options);
    const SolveResult r = solver.run([&](const Model& m, const IterationStatus& s) {
      ++observed;
      non_finite += !m.mesh.x.allFinite() || !std::isfinite(s.area) || !std::isfinite(s.energy);
    });
    CAPTURE(edge);
    MESSAGE("edge length " << edge << ": N " << r.model.mesh.num_vertices() << " "
                           << std::string(to_string(r.reason)) << " splits " << r.status.splits
                           << " collapses " << r.status.collapses << " area " << r.status.area
                           << " " << r.message);
    CHECK(observed > 0);
    CHECK(non_finite == 0);
    CHECK(r.model.mesh.x.allFinite());
    CHECK(std::isfinite(r.status.area));
    CHECK_NOTHROW(check_model(r.model));
    CHECK(r.model.mesh.num_vertices() <= options.max_vertices + options.max_vertices / 10 + 1);
    CHECK(max_off_curve(r.model) <= 1e-12);
    if (edge > 1.0) {
      CHECK(r.status.collapses > 0);
      CHECK(r.model.mesh.num_vertices() < 300);
    } else {
      // Growth is progressive (at most 10 % per round), so 4000 iterations reach only part of it.
      CHECK(r.status.splits > 0);
      CHECK(r.model.mesh.num_vertices() > 600);
    }
  }
}

