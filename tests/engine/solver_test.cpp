// The CVT-CMC solver against analytic answers (METHOD.md section 8).
#include "plateau/engine/solver.hpp"

#include "support/solver_cases.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace plateau::engine;
using namespace plateau::test;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kSigma = 5.0 * 1.7320508075688772 / 54.0;
}  // namespace

TEST_CASE("solver: a sphere under fixed t settles at R = 3t / (16 pi sigma rho)") {
  // METHOD.md section 4: at the optimum F_ECVT = rho sigma A^2 and stationarity under scaling
  // gives t = (4/3) F_ECVT / F_Vol = (16/3) pi sigma rho R. N = 642, t = 2: R about 0.738.
  Problem problem;
  problem.control = {Control::Kind::T, 2.0};
  problem.tolerance = 1e-7;
  Solver solver(free_model(icosphere(3, 1.0)), problem);
  const SolveResult r = solver.run();
  REQUIRE(r.converged());
  const Mesh& mesh = r.model.mesh;
  double rmean = 0.0, rmin = 1e9, rmax = 0.0;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const double rv = mesh.point(v).norm();
    rmean += rv / mesh.num_vertices();
    rmin = std::min(rmin, rv);
    rmax = std::max(rmax, rv);
  }
  const double rho = r.status.ecvt / (kSigma * r.status.area * r.status.area);
  const double predicted = 3.0 * 2.0 / (16.0 * kPi * kSigma * rho);
  MESSAGE("R = " << rmean << " predicted " << predicted << " rho " << rho << " spread "
                 << (rmax - rmin) << " iterations " << r.status.iteration);
  CHECK(rmean == doctest::Approx(predicted).epsilon(2e-3));
  CHECK(rmax - rmin < 0.01 * rmean);
  // p = 2H = 2 / R for the implied pressure of the converged t.
  CHECK(r.status.pressure == doctest::Approx(2.0 / rmean).epsilon(0.01));
}
