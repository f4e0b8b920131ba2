// The accuracy polish against analytic answers (docs/METHOD.md sections 6 and 8).
#include "plateau/engine/polish.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/engine/solver.hpp"

#include "support/solver_cases.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace plateau::engine;
using namespace plateau::test;

namespace {

constexpr double kPi = 3.14159265358979323846;

// The ECVT optimum the polish starts from (the solver's own polish stage off).
SolveResult solve(Problem problem) {
  problem.polish = false;
  Solver solver(build_initial_model(problem), problem);
  SolveResult r = solver.run();
  REQUIRE(r.converged());
  return r;
}

// Number of non-Free vertices whose position changed at all (they must keep every bit).
int moved_boundary_vertices(const Model& before, const Model& after) {
  int moved = 0;
  for (int v = 0; v < before.mesh.num_vertices(); ++v)
    if (before.constraints[v].kind != VertexKind::Free &&
        before.mesh.point(v) != after.mesh.point(v))
      ++moved;
  return moved;
}

// Largest distance of a vertex to the sphere of radius R through the unit circle in z = 0, with
// its centre below the plane (the cap bulges toward +z).
double max_distance_to_sphere_through_unit_circle(const Mesh& mesh, double R) {
  const Vec3 centre(0, 0, -std::sqrt(R * R - 1.0));
  double worst = 0.0;
  for (int v = 0; v < mesh.num_vertices(); ++v)
    worst = std::max(worst, std::abs((mesh.point(v) - centre).norm() - R));
  return worst;
}

}  // namespace

TEST_CASE("polish: catenoid at z = +-0.6, about 650 vertices, within 1e-3 of the analytic one") {
  // docs/METHOD.md section 6: the ECVT optimum sits about 7e-3 off; normal-only area minimisation on
  // a prototype reached 6.8e-4 at N = 648 with the smallest angle unchanged (43.4 -> 43.2).
  // Analytic area pi (1.2 + sinh 1.2) = 8.512024; t = 0, so the polish minimises the area.
  const Problem problem = catenoid_problem(0.6, 650);
  const SolveResult r = solve(problem);
  Model model = r.model;
  const PolishResult p = polish(model, problem.control);
  const double ref = catenoid_area(0.6);
  const double before = max_distance_to_catenoid(r.model.mesh);
  const double after = max_distance_to_catenoid(model.mesh);
  MESSAGE("catenoid N " << model.mesh.num_vertices() << ": max distance " << before << " -> "
                        << after << ", area error " << (p.area_before - ref) / ref << " -> "
                        << (p.area_after - ref) / ref << ", min angle " << p.min_angle_before_deg
                        << " -> " << p.min_angle_after_deg << " deg, residual "
                        << p.residual_before << " -> " << p.residual << " (scaled "
                        << p.scaled_residual << "), " << p.message);
  CHECK(p.converged);
  CHECK(after <= 1e-3);
  CHECK(after < 0.2 * before);
  CHECK(p.min_angle_after_deg >= 35.0);
  CHECK(p.area_after < p.area_before);
  CHECK(std::abs(p.area_after - ref) < std::abs(p.area_before - ref));
  CHECK(p.pressure == 0.0);
  CHECK(model.mesh.x.allFinite());
  CHECK(model.mesh.faces == r.model.mesh.faces);
  CHECK(moved_boundary_vertices(r.model, model) == 0);  // sliding ring vertices stay put
}

TEST_CASE("polish: cap V = 0.5 on the unit circle is within 2x of Surface Evolver") {
  // Surface Evolver's max distance to the sphere: 1.3e-3 at 470 vertices, 3.3e-4 at 1800
  // (bench/evolver/results.md). Volume control: A stationary subject to Vol = V exactly,
  // multiplier p = 2 / R.
  struct Case {
    int vertices;
    double evolver;
  };
  for (const Case c : {Case{470, 1.3e-3}, Case{1800, 3.3e-4}}) {
    const double volume = 0.5;
    const Problem problem = cap_problem(volume, c.vertices);
    const SolveResult r = solve(problem);
    Model model = r.model;
    const PolishResult p = polish(model, problem.control);
    const double h = cap_height(volume), R = (1 + h * h) / (2 * h);
    const double before = max_distance_to_cap_sphere(r.model.mesh, volume);
    const double after = max_distance_to_cap_sphere(model.mesh, volume);
    const double ref = cap_area(volume);
    MESSAGE("cap N " << model.mesh.num_vertices() << ": max distance " << before << " -> "
                     << after << " (Evolver " << c.evolver << "), area error "
                     << (p.area_before - ref) / ref << " -> " << (p.area_after - ref) / ref
                     << ", volume error " << (p.volume_after - volume) / volume << ", pressure "
                     << p.pressure << " (analytic " << 2 / R << "), min angle "
                     << p.min_angle_before_deg << " -> " << p.min_angle_after_deg
                     << " deg, residual " << p.residual_before << " -> " << p.residual << ", "
                     << p.message);
    CAPTURE(c.vertices);
    CHECK(p.converged);
    CHECK(after <= 2.0 * c.evolver);
    CHECK(after < before);
    CHECK(p.min_angle_after_deg >= 35.0);
    CHECK(std::abs(p.volume_after - volume) / volume <= 1e-12);
    CHECK(p.pressure == doctest::Approx(2.0 / R).epsilon(0.01));
    CHECK(p.residual <= 1e-4 * p.residual_before);  // the residual falls to the tolerance
    CHECK(moved_boundary_vertices(r.model, model) == 0);
  }
}

TEST_CASE("polish: a pressure-controlled cap (p = 1) has mean curvature 0.5") {
  // p = 2H = 1 on the unit circle: a sphere of radius 2 (docs/METHOD.md section 8), below the
  // hemisphere so A - p Vol has a minimum. The cotangent H (Meyer et al.) uses mixed Voronoi
  // areas where the polish's condition grad A = p grad Vol uses barycentric ones, so H spreads
  // by a few per cent per vertex; its mean is the test.
  Problem problem = cap_problem(0.5, 470);
  problem.control = {Control::Kind::Pressure, 1.0};
  const SolveResult r = solve(problem);
  Model model = r.model;
  const PolishResult p = polish(model, problem.control);
  const CurvatureStats h0 = curvature_stats(mean_curvature(r.model.mesh, build_topology(r.model.mesh)));
  const CurvatureStats h1 = curvature_stats(mean_curvature(model.mesh, build_topology(model.mesh)));
  const double before = max_distance_to_sphere_through_unit_circle(r.model.mesh, 2.0);
  const double after = max_distance_to_sphere_through_unit_circle(model.mesh, 2.0);
  // Cap of the radius-2 sphere: height 2 - sqrt 3, volume pi h (3 + h^2) / 6 = 0.430963.
  const double hc = 2.0 - std::sqrt(3.0), vref = kPi * hc * (3 + hc * hc) / 6;
  MESSAGE("pressure cap: H " << h0.mean << " +- " << h0.std << " -> " << h1.mean << " +- "
                             << h1.std << ", max distance to the R = 2 sphere " << before
                             << " -> " << after << ", volume " << p.volume_before << " -> "
                             << p.volume_after << " (analytic " << vref << "), residual "
                             << p.residual_before << " -> " << p.residual << ", " << p.message);
  CHECK(p.converged);
  CHECK(p.pressure == 1.0);
  CHECK(h1.mean == doctest::Approx(0.5).epsilon(0.01));
  CHECK(after < before);
  CHECK(std::abs(p.volume_after - vref) < std::abs(p.volume_before - vref));
  CHECK(p.residual <= 1e-4 * p.residual_before);
}

TEST_CASE("polish: a t-controlled run keeps its volume and reports the cap's pressure") {
  // Under t the polish holds the state's volume (polish.hpp): the multiplier then is the discrete
  // pressure of that volume's cap, 2 / R(V), closer than the ECVT-implied 3 t A / (2 F_ECVT).
  Problem problem = cap_problem(0.5, 470);
  problem.control = {Control::Kind::T, 0.5};
  const SolveResult r = solve(problem);
  Model model = r.model;
  const PolishResult p = polish(model, problem.control);
  const double h = cap_height(p.volume_after), R = (1 + h * h) / (2 * h);
  MESSAGE("t = 0.5: volume " << p.volume_before << " -> " << p.volume_after << ", multiplier "
                             << p.pressure << ", analytic " << 2 / R << ", ECVT-implied "
                             << r.status.pressure << ", " << p.message);
  CHECK(p.converged);
  CHECK(std::abs(p.volume_after - p.volume_before) <= 1e-12 * p.volume_before);
  CHECK(p.pressure == doctest::Approx(2.0 / R).epsilon(0.01));
  CHECK(std::abs(p.pressure - 2.0 / R) < std::abs(r.status.pressure - 2.0 / R));
}

TEST_CASE("polish: pinned boundary vertices keep every bit, and nothing is NaN") {
  Problem problem = cap_problem(1.0, 300);
  problem.boundary_mode = BoundaryMode::Pin;
  const SolveResult r = solve(problem);
  Model model = r.model;
  const PolishResult p = polish(model, problem.control);
  int pinned = 0;
  for (const VertexConstraint& c : model.constraints) pinned += c.kind == VertexKind::Pinned;
  MESSAGE("pinned cap: " << pinned << " pinned, " << p.message);
  CHECK(pinned > 0);
  CHECK(moved_boundary_vertices(r.model, model) == 0);
  CHECK(model.mesh.x.allFinite());
  CHECK(p.converged);
  CHECK(std::isfinite(p.residual));
  CHECK(std::isfinite(p.pressure));
  CHECK(p.max_displacement > 0.0);
}

TEST_CASE("polish: the angle guard holds the smallest angle") {
  // With no drop allowed, no step may lower the smallest angle below its start.
  const Problem problem = catenoid_problem(0.6, 300);
  const SolveResult r = solve(problem);
  Model model = r.model;
  PolishOptions options;
  options.max_angle_drop_deg = 0.0;
  const PolishResult p = polish(model, problem.control, options);
  MESSAGE("guarded: min angle " << p.min_angle_before_deg << " -> " << p.min_angle_after_deg
                                << " floor " << p.angle_floor_deg << ", " << p.message);
  CHECK(p.angle_floor_deg == p.min_angle_before_deg);
  // The guard tests angles with a slack of 1e-7 degrees for round-off between its cosine test
  // and angle_stats (polish.cpp, kAngleSlackDeg).
  CHECK(p.min_angle_after_deg >= p.angle_floor_deg - 1e-7);
  CHECK(model.mesh.x.allFinite());
  CHECK(p.area_after <= p.area_before);
}

TEST_CASE("polish: a closed bubble under fixed pressure is refused, under volume it polishes") {
  // A sphere under fixed pressure is an unstable equilibrium: A - p Vol has no minimum, so the
  // polish runs into its displacement bound, reports no convergence and gives the input back.
  Model model = free_model(icosphere(3, 1.0));
  const Model input = model;
  const PolishResult p = polish(model, {Control::Kind::Pressure, 2.0});
  MESSAGE("bubble under pressure: " << p.message);
  CHECK_FALSE(p.converged);
  CHECK(model.mesh.x == input.mesh.x);
  // Under volume 4 it is stable: the multiplier is 2 / R with 4 pi R^3 / 3 = 4.
  const PolishResult q = polish(model, {Control::Kind::Volume, 4.0});
  const double R = std::cbrt(3.0 / kPi);
  MESSAGE("bubble under volume: pressure " << q.pressure << " (sphere " << 2 / R << "), "
                                           << q.message);
  CHECK(q.converged);
  CHECK(std::abs(q.volume_after - 4.0) <= 4e-12);
  CHECK(q.pressure == doctest::Approx(2.0 / R).epsilon(5e-3));
}

TEST_CASE("polish: degenerate input is rejected and the model left unchanged") {
  Model model = free_model(icosphere(2, 1.0));
  SUBCASE("a zero-area face") {
    const Face t = model.mesh.faces[0];
    model.mesh.set_point(t[0], 0.5 * (model.mesh.point(t[1]) + model.mesh.point(t[2])));
  }
  SUBCASE("a NaN coordinate") { model.mesh.x[7] = std::nan(""); }
  const Eigen::VectorXd x = model.mesh.x;
  CHECK_THROWS_AS(polish(model, {Control::Kind::Volume, 4.0}), InvalidInput);
  CHECK(model.mesh.x.size() == x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const bool same = model.mesh.x[i] == x[i] || (std::isnan(x[i]) && std::isnan(model.mesh.x[i]));
    CHECK(same);
  }
}
