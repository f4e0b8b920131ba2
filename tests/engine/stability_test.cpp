// Stability analysis (stability.hpp): the discrete Jacobi operator against the analytic spectra
// of docs/METHOD.md section 10.
//  - Sphere of radius R under fixed volume: the Jacobi operator -Laplacian - 2/R^2 has the
//    eigenvalues (l(l+1) - 2) / R^2 with multiplicity 2l + 1; fixed volume removes l = 0 (-2/R^2),
//    l = 1 (0, x3) are the translations, l = 2 gives 4 / R^2 (x5).
//  - Cap on the unit circle: below the hemisphere (V = 1) index 0 under both constraints; above it
//    (V = 3) index 0 under fixed volume and 1 under fixed pressure. The lowest fixed-pressure
//    eigenvalues (section 10): 2.230 at V = 1 (the Dirichlet eigenvalue of -Laplacian - 2/R^2 on
//    the cap), -0.525 at V = 3.
#include "plateau/engine/stability.hpp"

#include "plateau/engine/initial.hpp"
#include "plateau/engine/solver.hpp"

#include "support/solver_cases.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

using namespace plateau::engine;
using namespace plateau::test;

namespace {

constexpr double kPi = 3.14159265358979323846;

SolveResult solve_with_stability(Problem problem) {
  problem.stability = true;
  Solver solver(build_initial_model(problem), problem);
  SolveResult r = solver.run();
  REQUIRE(r.converged());
  REQUIRE(r.stability.has_value());
  return r;
}

}  // namespace

TEST_CASE("stability: a sphere of volume 4 pi / 3 under fixed volume, index 0, translations, l = 2") {
  Problem p;
  p.initial.kind = InitialSpec::Kind::Sphere;
  p.vertices = 900;
  p.control = {Control::Kind::Volume, 4.0 * kPi / 3.0};
  const SolveResult r = solve_with_stability(p);
  const StabilityResult& s = *r.stability;
  REQUIRE(s.fixed_volume.has_value());
  const StabilityCount& fv = *s.fixed_volume;
  MESSAGE("sphere " << r.model.mesh.num_vertices() << " vertices: " << s.message);
  for (double l : fv.lowest) MESSAGE("  fixed volume eigenvalue " << l);
  CHECK(fv.index == 0);
  CHECK(fv.rigid == 3);
  CHECK(fv.nullity == 3);
  REQUIRE(fv.lowest.size() >= 9);
  // R = 1: the three translations, then 4 (x5), then 10.
  for (int i = 0; i < 3; ++i) CHECK(std::abs(fv.lowest[i]) < 0.02 * fv.lowest[3]);
  for (int i = 3; i < 8; ++i) CHECK(std::abs(fv.lowest[i] - 4.0) < 0.03 * 4.0);
  CHECK(fv.lowest[8] > 4.0 * 1.5);
  CHECK(s.stable);
  CHECK(s.judged_under == "fixed_volume");
  // Fixed pressure adds the l = 0 mode, -2 / R^2: index 1.
  CHECK(s.fixed_pressure.index == 1);
  CHECK(s.fixed_pressure.lowest.front() == doctest::Approx(-2.0).epsilon(0.03));
  CHECK(s.pressure == doctest::Approx(2.0).epsilon(0.01));
  // The exported mode is the lowest non-rigid one: l = 2 under fixed volume, zero nowhere held.
  CHECK(fv.lowest_nonrigid == doctest::Approx(4.0).epsilon(0.03));
  CHECK(fv.mode.size() == r.model.mesh.num_vertices());
  CHECK(fv.mode.cwiseAbs().maxCoeff() == doctest::Approx(1.0));
}

TEST_CASE("stability: caps on the unit circle below and above the hemisphere") {
  SUBCASE("V = 1: stable under both constraints") {
    const SolveResult r = solve_with_stability(cap_problem(1.0, 700));
    const StabilityResult& s = *r.stability;
    MESSAGE("cap V = 1: " << s.message);
    REQUIRE(s.fixed_volume.has_value());
    CHECK(s.fixed_volume->index == 0);
    CHECK(s.fixed_pressure.index == 0);
    CHECK(s.fixed_pressure.rigid == 0);
    CHECK(s.fixed_pressure.nullity == 0);
    CHECK(s.fixed_pressure.lowest.front() == doctest::Approx(2.230).epsilon(0.05));
    CHECK(s.stable);
  }
  SUBCASE("V = 3: stable under fixed volume, index 1 under fixed pressure") {
    const SolveResult r = solve_with_stability(cap_problem(3.0, 700));
    const StabilityResult& s = *r.stability;
    MESSAGE("cap V = 3: " << s.message);
    REQUIRE(s.fixed_volume.has_value());
    CHECK(s.fixed_volume->index == 0);
    CHECK(s.fixed_pressure.index == 1);
    CHECK(s.fixed_pressure.lowest.front() == doctest::Approx(-0.525).epsilon(0.05));
    // Volume control is judged under fixed volume: stable.
    CHECK(s.stable);
    CHECK(s.judged_under == "fixed_volume");
  }
}

TEST_CASE("stability: not analysed unless asked") {
  Problem p = cap_problem(1.0, 300);
  Solver solver(build_initial_model(p), p);
  const SolveResult r = solver.run();
  CHECK_FALSE(r.stability.has_value());
}
