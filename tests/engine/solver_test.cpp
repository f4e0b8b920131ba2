// The CVT-CMC solver against analytic answers (METHOD.md section 8).
#include "plateau/engine/solver.hpp"

#include "plateau/engine/initial.hpp"
#include "plateau/engine/quality.hpp"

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

TEST_CASE("solver: catenoid between rings at z = +-0.6 (about 1000 vertices)") {
  // Analytic area pi (1.2 + sinh 1.2) = 8.512024 (METHOD.md section 8).
  const Problem problem = catenoid_problem(0.6, 1000);
  Solver solver(build_initial_model(problem), problem);
  const SolveResult r = solver.run();
  const double ref = catenoid_area(0.6);
  const AngleStats angles = angle_stats(r.model.mesh);
  const double dist = max_distance_to_catenoid(r.model.mesh);
  MESSAGE("catenoid: N " << r.status.vertices << " area " << r.status.area << " rel.err "
                         << (r.status.area - ref) / ref << " max distance " << dist
                         << " min angle " << angles.min_angle_deg << " iterations "
                         << r.status.iteration << " flips " << r.status.flips << " "
                         << r.message);
  CHECK(r.converged());
  CHECK(std::abs(r.status.area - ref) / ref <= 5e-4);
  CHECK(angles.min_angle_deg >= 35.0);
  CHECK(dist < 0.02);  // METHOD.md section 6: the ECVT optimum sits about 6e-3 off
  CHECK(build_topology(r.model.mesh).components == 1);
}

TEST_CASE("solver: spherical caps on the unit circle under volume control") {
  for (double volume : {0.5, 2.0943951, 4.0}) {
    const Problem problem = cap_problem(volume, 800);
    Solver solver(build_initial_model(problem), problem);
    const SolveResult r = solver.run();
    const double ref = cap_area(volume);
    const double h = cap_height(volume), R = (1 + h * h) / (2 * h);
    const AngleStats angles = angle_stats(r.model.mesh);
    MESSAGE("cap V=" << volume << ": area " << r.status.area << " rel.err "
                     << (r.status.area - ref) / ref << " volume err "
                     << (r.status.volume - volume) / volume << " pressure " << r.status.pressure
                     << " measured " << r.pressure_measured << " analytic " << 2 / R
                     << " max dist " << max_distance_to_cap_sphere(r.model.mesh, volume)
                     << " min angle " << angles.min_angle_deg << " its " << r.status.iteration
                     << " " << r.message);
    CAPTURE(volume);
    CHECK(r.converged());
    CHECK(std::abs(r.status.area - ref) / ref <= 3e-3);
    CHECK(std::abs(r.status.volume - volume) / volume <= 1e-9);
    CHECK(r.pressure_measured == doctest::Approx(2.0 / R).epsilon(0.03));
  }
}

TEST_CASE("solver: raising t from 0 follows the cap branch past the hemisphere") {
  // Pressure control cannot pass the hemisphere (p = 2H peaks there); t = (2/3) p F / A keeps
  // rising along the branch, so a t sweep with warm starts must carry the volume past 2 pi / 3.
  Problem problem = cap_problem(1.0, 600);
  problem.control = {Control::Kind::T, 0.0};
  Model model = build_initial_model(problem);
  double last_volume = -1.0;
  double max_volume = 0.0;
  for (double t = 0.0; t <= 2.4001; t += 0.2) {
    problem.control.value = t;
    Solver solver(model, problem);
    const SolveResult r = solver.run();
    CAPTURE(t);
    CHECK(r.converged());
    MESSAGE("t " << t << " volume " << r.status.volume << " area " << r.status.area
                 << " pressure " << r.pressure_measured);
    CHECK(r.status.volume > last_volume);
    last_volume = r.status.volume;
    max_volume = std::max(max_volume, r.status.volume);
    model = r.model;
  }
  CHECK(max_volume > 2.0943951 * 1.3);  // well past the hemisphere
}

TEST_CASE("solver: a cube of volume 1 becomes a sphere of area 4.835976") {
  // Sphere of volume 1: area (36 pi)^(1/3) = 4.835976 (METHOD.md section 8).
  Problem problem;
  problem.control = {Control::Kind::Volume, 1.0};
  problem.initial.kind = InitialSpec::Kind::Mesh;
  problem.initial.mesh = cube_mesh(12, 1.0, 0.2, 3);
  Solver solver(build_initial_model(problem), problem);
  const SolveResult r = solver.run();
  const double ref = std::cbrt(36.0 * kPi);
  MESSAGE("cube->sphere: area " << r.status.area << " rel.err " << (r.status.area - ref) / ref
                                << " its " << r.status.iteration << " " << r.message);
  CHECK(r.converged());
  CHECK(std::abs(r.status.area - ref) / ref <= 3e-3);
  CHECK(std::abs(r.status.volume - 1.0) <= 1e-9);
}
