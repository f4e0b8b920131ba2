// The Newton polish (PolishMethod::Newton, the default) against the L-BFGS polish it replaces:
// both solve the same stationarity along fixed normals (polish.hpp), so they must end at the
// same area; Newton must get there in few steps with the residual below the tolerance.
#include "plateau/engine/polish.hpp"

#include "plateau/engine/initial.hpp"
#include "plateau/engine/solver.hpp"

#include "support/solver_cases.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <string>

using namespace plateau::engine;
using namespace plateau::test;

namespace {

SolveResult solve(Problem problem) {
  problem.polish = false;
  Solver solver(build_initial_model(problem), problem);
  SolveResult r = solver.run();
  REQUIRE(r.converged());
  return r;
}

struct Pair {
  PolishResult newton, lbfgs;
  Model newton_model, lbfgs_model;
};

Pair polish_both(const Model& input, const Control& control) {
  Pair out{{}, {}, input, input};
  out.newton = polish(out.newton_model, control);
  PolishOptions lopt;
  lopt.method = PolishMethod::Lbfgs;
  out.lbfgs = polish(out.lbfgs_model, control, lopt);
  return out;
}

void report(const std::string& what, const Pair& p) {
  MESSAGE(what << ": Newton " << p.newton.iterations << " steps, residual "
               << p.newton.scaled_residual << ", area " << p.newton.area_after << ", min angle "
               << p.newton.min_angle_before_deg << " -> " << p.newton.min_angle_after_deg
               << "; L-BFGS " << p.lbfgs.iterations << " iterations, residual "
               << p.lbfgs.scaled_residual << ", area " << p.lbfgs.area_after << " ("
               << p.newton.message << " | " << p.lbfgs.message << ")");
}

// Both polishes are along normals only: no boundary vertex moves, the connectivity is kept.
void check_common(const Model& input, const Pair& p, bool fixed_pressure = false) {
  CHECK(p.newton.converged);
  CHECK(p.newton.scaled_residual <= PolishOptions{}.tolerance);
  CHECK(p.newton.iterations <= 10);
  CHECK(p.newton_model.mesh.faces == input.mesh.faces);
  CHECK(p.newton_model.mesh.x.allFinite());
  int moved = 0;
  for (int v = 0; v < input.mesh.num_vertices(); ++v)
    if (input.constraints[v].kind != VertexKind::Free &&
        input.mesh.point(v) != p.newton_model.mesh.point(v))
      ++moved;
  CHECK(moved == 0);
  // The same stationary state as the L-BFGS polish: the merits (A, or A - p Vol under a fixed
  // pressure, where the volume is free) agree to the square of the residual (both stop at a
  // scaled residual <= 1e-5), far inside the polish's own change of area.
  CHECK(p.lbfgs.converged);
  const double q = fixed_pressure ? p.newton.pressure : 0.0;
  const double merit_newton = p.newton.area_after - q * p.newton.volume_after;
  const double merit_lbfgs = p.lbfgs.area_after - q * p.lbfgs.volume_after;
  CHECK(std::abs(merit_newton - merit_lbfgs) <= 1e-8 * p.lbfgs.area_after);
  const double change = std::abs(p.lbfgs.area_after - p.lbfgs.area_before);
  CHECK(std::abs(p.newton.area_after - p.lbfgs.area_after) <= (fixed_pressure ? 0.1 : 1e-3) * change);
  if (!fixed_pressure)
    CHECK(std::abs(p.newton.area_after - p.lbfgs.area_after) <= 1e-8 * p.lbfgs.area_after);
  CHECK(p.newton.min_angle_after_deg >= p.lbfgs.min_angle_after_deg - 0.05);
}

}  // namespace

TEST_CASE("polish newton: the catenoid at about 650 vertices converges in a few steps, as L-BFGS") {
  const SolveResult r = solve(catenoid_problem(0.6, 650));
  const Pair p = polish_both(r.model, Control{});  // t = 0: plain area minimisation
  report("catenoid 650", p);
  check_common(r.model, p);
  CHECK(p.newton.pressure == 0.0);
  const double ref = catenoid_area(0.6);
  CHECK(std::abs(p.newton.area_after - ref) < std::abs(p.newton.area_before - ref));
  CHECK(max_distance_to_catenoid(p.newton_model.mesh) <= 1e-3);
}

TEST_CASE("polish newton: caps V = 0.5 and V = 4 (past the hemisphere) under volume control") {
  for (double volume : {0.5, 4.0}) {
    CAPTURE(volume);
    const Problem problem = cap_problem(volume, 500);
    const SolveResult r = solve(problem);
    const Pair p = polish_both(r.model, problem.control);
    report(volume < 1.0 ? "cap V = 0.5" : "cap V = 4", p);
    check_common(r.model, p);
    CHECK(std::abs(p.newton.volume_after - volume) <= 1e-12 * volume);
    const double h = cap_height(volume), R = (1 + h * h) / (2 * h);
    CHECK(p.newton.pressure == doctest::Approx(2.0 / R).epsilon(0.02));
    CHECK(max_distance_to_cap_sphere(p.newton_model.mesh, volume) <
          max_distance_to_cap_sphere(r.model.mesh, volume));
  }
}

TEST_CASE("polish newton: a pressure-controlled cap and a t-controlled run") {
  SUBCASE("pressure p = 1") {
    Problem problem = cap_problem(0.5, 500);
    problem.control = {Control::Kind::Pressure, 1.0};
    const SolveResult r = solve(problem);
    const Pair p = polish_both(r.model, problem.control);
    report("cap p = 1", p);
    check_common(r.model, p, true);
    CHECK(p.newton.pressure == 1.0);
  }
  SUBCASE("t, holding the run's volume") {
    Problem problem = cap_problem(0.5, 500);
    problem.control = {Control::Kind::T, 0.5};
    const SolveResult r0 = solve(problem);
    const Pair p = polish_both(r0.model, problem.control);
    report("cap at its t", p);
    check_common(r0.model, p);
    CHECK(std::abs(p.newton.volume_after - p.newton.volume_before) <= 1e-12 * p.newton.volume_before);
  }
}

TEST_CASE("polish newton: its progress callback sees every step and can stop it") {
  const SolveResult r = solve(cap_problem(0.5, 500));
  Model model = r.model;
  PolishOptions opt;
  int calls = 0;
  opt.progress = [&](const Eigen::VectorXd& x, int iterations, double residual) {
    ++calls;
    CHECK(x.allFinite());
    CHECK(iterations == calls);
    CHECK(std::isfinite(residual));
    return false;
  };
  const PolishResult p = polish(model, {Control::Kind::Volume, 0.5}, opt);
  CHECK(calls == 1);
  CHECK(p.stopped);
  CHECK(p.iterations == 1);
  CHECK(p.message.find("stopped by the caller") != std::string::npos);
}
