// The CVT-CMC solver against analytic answers (docs/METHOD.md section 8).
#include "plateau/engine/solver.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/engine/warm_start.hpp"

#include "support/solver_cases.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <atomic>
#include <cmath>

using namespace plateau::engine;
using namespace plateau::test;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kSigma = 5.0 * 1.7320508075688772 / 54.0;
}  // namespace

TEST_CASE("solver: a sphere under fixed t settles at R = 3t / (16 pi sigma rho)") {
  // docs/METHOD.md section 4: at the optimum F_ECVT = rho sigma A^2 and stationarity under scaling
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
  // Analytic area pi (1.2 + sinh 1.2) = 8.512024 (docs/METHOD.md section 8).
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
  CHECK(dist < 0.02);  // docs/METHOD.md section 6: the ECVT optimum sits about 6e-3 off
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
  // Sphere of volume 1: area (36 pi)^(1/3) = 4.835976 (docs/METHOD.md section 8).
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

TEST_CASE("solver: a closed bubble under fixed pressure is refused before the run") {
  // A sphere under fixed pressure is an unstable equilibrium (R = 2 / p, a maximum of A - p Vol
  // along the radial mode): the solver refuses it, naming the control, rather than run away or,
  // started on the sphere itself, stop there as if converged.
  for (double radius : {1.3, 1.0}) {  // outside the equilibrium, and on it
    Problem problem;
    problem.control = {Control::Kind::Pressure, 2.0};
    CAPTURE(radius);
    try {
      Solver solver(free_model(icosphere(2, radius)), problem);
      FAIL("a closed bubble under pressure was accepted");
    } catch (const InvalidInput& e) {
      CHECK(e.field() == "/control/pressure");
      CHECK(std::string(e.what()).find("no stable equilibrium") != std::string::npos);
    }
  }
}

TEST_CASE("solver: a cap under a pressure no cap on its ring can take runs away and stops finite") {
  // On the unit ring a cap has at most the pressure of the hemisphere, p = 2 (R = 2 / p >= 1):
  // at p = 3 there is no equilibrium, the film inflates without bound, and the solver must stop,
  // say so, and return finite positions.
  Problem problem = cap_problem(1.0, 300);
  problem.control = {Control::Kind::Pressure, 3.0};
  problem.max_iterations = 200000;
  int observed = 0, non_finite = 0;
  Solver solver(build_initial_model(problem), problem);
  const SolveResult r = solver.run([&](const Model& m, const IterationStatus&) {
    ++observed;
    non_finite += !m.mesh.x.allFinite();
  });
  MESSAGE(r.message);
  CHECK(r.reason == StopReason::Diverged);
  CHECK(r.message.find("diverged") != std::string::npos);
  CHECK(r.model.mesh.x.allFinite());
  CHECK(non_finite == 0);
  CHECK(observed > 0);
  CHECK(std::isfinite(r.status.area));
}

TEST_CASE("solver: cancellation from the observer stops after the current iteration") {
  const Problem problem = catenoid_problem(0.6, 400);
  std::atomic<bool> cancel{false};
  int calls = 0;
  Solver solver(build_initial_model(problem), problem);
  const SolveResult r = solver.run(
      [&](const Model&, const IterationStatus& s) {
        ++calls;
        if (s.iteration == 5) cancel = true;
      },
      &cancel);
  CHECK(r.reason == StopReason::Cancelled);
  CHECK(r.status.iteration == 5);
  CHECK(calls == 5);
}

TEST_CASE("solver: iteration and time limits stop the run with the last good state") {
  Problem problem = catenoid_problem(0.6, 600);
  problem.max_iterations = 30;
  Solver solver(build_initial_model(problem), problem);
  const SolveResult r = solver.run();
  CHECK(r.reason == StopReason::IterationLimit);
  CHECK(r.status.iteration == 30);
  CHECK(r.model.mesh.x.allFinite());

  Problem timed = catenoid_problem(0.6, 20000);
  timed.time_limit_seconds = 0.3;
  Solver slow(build_initial_model(timed), timed);
  const SolveResult rt = slow.run();
  CHECK(rt.reason == StopReason::TimeLimit);
  CHECK(rt.status.seconds < 5.0);
}

TEST_CASE("solver: t = auto takes the t0 estimate, which keeps a sphere where it is") {
  // docs/METHOD.md section 5: t0 = <dF_ECVT, dF_Vol> / |dF_Vol|^2 (our sign). Started from a
  // CVT-optimised sphere, t0 is its own stationary t and the radius barely moves.
  Problem fixed;
  fixed.control = {Control::Kind::T, 2.0};
  Solver first(free_model(icosphere(3, 1.0)), fixed);
  const SolveResult optimised = first.run();
  REQUIRE(optimised.converged());
  Problem automatic;
  automatic.control = {Control::Kind::TAuto, 0.0};
  Solver second(optimised.model, automatic);
  const SolveResult r = second.run();
  CHECK(r.status.t == doctest::Approx(2.0).epsilon(4e-3));
  CHECK(r.status.area == doctest::Approx(optimised.status.area).epsilon(1e-2));
}

TEST_CASE("solver: rings beyond the critical separation split into two flat disks") {
  // Unit rings at separation 1.5 (separation / radius above 1.3255): no catenoid exists, the
  // film pinches and becomes the Goldschmidt solution, two disks of total area 2 pi.
  for (std::uint64_t seed : {1u, 2u}) {
    Problem problem;
    problem.boundaries = {Curve::circle(Vec3(0, 0, 0.75), Vec3::UnitZ(), 1.0),
                          Curve::circle(Vec3(0, 0, -0.75), Vec3::UnitZ(), 1.0)};
    problem.vertices = 500;
    problem.seed = seed;
    Solver solver(build_initial_model(problem), problem);
    const SolveResult r = solver.run();
    const Topology topo = build_topology(r.model.mesh);
    double worst_plane = 0.0;
    for (int v = 0; v < r.model.mesh.num_vertices(); ++v)
      worst_plane = std::max(worst_plane, 0.75 - std::abs(r.model.mesh.point(v).z()));
    MESSAGE("rings 1.5 seed " << seed << ": components " << topo.components << " area "
                              << r.status.area << " (2 pi = " << 2 * kPi << ") events "
                              << r.status.topology_events << " off-plane " << worst_plane
                              << " its " << r.status.iteration << " " << r.message);
    CAPTURE(seed);
    CHECK(r.converged());
    CHECK(topo.components == 2);
    CHECK(topo.non_manifold_edges == 0);
    CHECK(topo.non_manifold_vertices == 0);
    CHECK(worst_plane <= 1e-3);
    CHECK(std::abs(r.status.area - 2 * kPi) / (2 * kPi) <= 5e-3);
    CHECK(r.status.topology_events >= 1);
    CHECK(r.status.components == 2);
  }
}

TEST_CASE("solver: rings pulled apart with warm starts stay a catenoid, then pinch off") {
  // docs/METHOD.md section 7: the smooth critical separation / radius is 1.3255; the ECVT energy
  // holds the catenoid a little longer (neck radius about 0.6 at 1.30-1.35) and pinches by 1.45.
  const auto rings = [](double d) {
    return std::vector<Curve>{Curve::circle(Vec3(0, 0, d / 2), Vec3::UnitZ(), 1.0),
                              Curve::circle(Vec3(0, 0, -d / 2), Vec3::UnitZ(), 1.0)};
  };
  Problem problem;
  problem.boundaries = rings(1.0);
  problem.vertices = 600;
  Model model = build_initial_model(problem);
  double split_at = 0.0;
  for (int step = 0; step <= 12; ++step) {
    const double d = 1.0 + 0.05 * step;  // no accumulated round-off in d
    problem.boundaries = rings(d);
    model = with_boundaries(model, problem.boundaries);
    Solver solver(model, problem);
    const SolveResult r = solver.run();
    CHECK(r.converged());
    model = r.model;
    const int components = build_topology(model.mesh).components;
    const double ref = catenoid_area_for_separation(d);
    MESSAGE("d " << d << " components " << components << " area " << r.status.area
                 << " catenoid " << ref << " its " << r.status.iteration << " "
                 << r.status.seconds << " s");
    if (components == 2) {
      split_at = d;
      break;
    }
    CAPTURE(d);
    // Wherever a catenoid exists (d < 1.3255). Warm starts used to drift here (+0.11 % at
    // d = 1.2, against +0.02 % from a cold start): the rings kept the boundary vertex count of
    // d = 1.0 while the film stretched, so its boundary rows grew denser than its interior. The
    // solver now keeps each sliding curve at about length / h vertices (solver.cpp, density),
    // which gives +0.06 % without the polish, and the polish (on by default) +0.02 %.
    if (std::isfinite(ref)) CHECK(std::abs(r.status.area - ref) / ref <= 1e-3);
  }
  MESSAGE("split at separation / radius " << split_at);
  CHECK(split_at >= 1.30);
  CHECK(split_at <= 1.45);
}

TEST_CASE("solver: the sqrt(F_ECVT) variant makes t proportional to H") {
  // docs/METHOD.md section 4: stationarity of sqrt(F_ECVT) - t F_Vol with F_ECVT ~ rho sigma A^2 gives
  // t = (2/3) sqrt(rho sigma) H: at a fixed t the mean curvature is the same whatever the size
  // of the boundary (with F_ECVT - t F_Vol it would scale as 1 / size^2). Like pressure control
  // it has no stable closed sphere, so test caps on circles of radius 1 and 1.5.
  const double t = 0.06;
  double p_small = 0.0;
  for (double radius : {1.0, 1.5}) {
    Problem problem;
    problem.boundaries = {Curve::circle(Vec3::Zero(), Vec3::UnitZ(), radius)};
    problem.vertices = 800;
    problem.energy = EnergyForm::SqrtEcvt;
    problem.control = {Control::Kind::T, t};
    Solver solver(build_initial_model(problem), problem);
    const SolveResult r = solver.run();
    CAPTURE(radius);
    REQUIRE(r.converged());
    const double rho = r.status.ecvt / (kSigma * r.status.area * r.status.area);
    MESSAGE("sqrt form, circle radius " << radius << ": measured p " << r.pressure_measured
                                        << ", 3 t / sqrt(rho sigma) = "
                                        << 3 * t / std::sqrt(rho * kSigma));
    CHECK(r.pressure_measured == doctest::Approx(3 * t / std::sqrt(rho * kSigma)).epsilon(0.08));
    if (radius == 1.0) p_small = r.pressure_measured;
    else CHECK(r.pressure_measured == doctest::Approx(p_small).epsilon(0.03));
  }
}

TEST_CASE("solver: pressure control gives p = 2H independent of the vertex count") {
  // A cap on the unit circle at p = 1 lies on a sphere of radius 2 (small branch: h = 2 - sqrt 3).
  const double h = 2.0 - std::sqrt(3.0);
  const double ref_volume = kPi * h * (3 + h * h) / 6;
  for (int n : {300, 1200}) {
    Problem problem = cap_problem(1.0, n);
    problem.control = {Control::Kind::Pressure, 1.0};
    Solver solver(build_initial_model(problem), problem);
    const SolveResult r = solver.run();
    CAPTURE(n);
    CHECK(r.converged());
    MESSAGE("p=1 cap N " << r.status.vertices << ": volume " << r.status.volume << " (analytic "
                         << ref_volume << ") measured p " << r.pressure_measured);
    CHECK(r.status.volume == doctest::Approx(ref_volume).epsilon(0.02));
    CHECK(r.pressure_measured == doctest::Approx(1.0).epsilon(0.02));
  }
}

TEST_CASE("solver: a coarse irregular mesh with a vertex count is resampled to that count") {
  // A closed Poisson-sampled mesh of about 66 vertices (irregular: no lattice) given as the
  // initial surface beside vertices = 1000 and volume 2 is refined to 1000 +- 2 % before the
  // solve, and the solve ends at the sphere of volume 2: area (36 pi V^2)^(1/3) = 7.676633
  // (docs/METHOD.md section 8). Without the count the mesh keeps its own size.
  Problem coarse;
  coarse.initial.kind = InitialSpec::Kind::Sphere;
  coarse.initial.radius = 0.9;
  coarse.vertices = 66;
  coarse.control = {Control::Kind::Volume, 2.0};
  const Mesh given = build_initial_model(coarse).mesh;
  REQUIRE(given.num_vertices() < 80);

  Problem problem;
  problem.control = {Control::Kind::Volume, 2.0};
  problem.initial.kind = InitialSpec::Kind::Mesh;
  problem.initial.mesh = given;
  CHECK(build_initial_model(problem).mesh.num_vertices() == given.num_vertices());

  problem.initial.mesh_vertices = 1000;
  const Model start = build_initial_model(problem);
  CHECK(std::abs(start.mesh.num_vertices() - 1000) <= 20);
  Solver solver(start, problem);
  const SolveResult r = solver.run();
  const double ref = std::cbrt(36.0 * kPi * 4.0);
  MESSAGE("66 -> " << start.mesh.num_vertices() << " -> " << r.status.vertices << " vertices, area "
                   << r.status.area << " rel.err " << (r.status.area - ref) / ref << ", "
                   << r.message);
  CHECK(r.converged());
  CHECK(std::abs(r.status.vertices - 1000) <= 50);
  CHECK(std::abs(r.status.area - ref) / ref <= 3e-3);
  CHECK(std::abs(r.status.volume - 2.0) <= 1e-9);

  // Coarsening: the 1000-vertex result asked down to 300.
  Problem down = problem;
  down.initial.mesh = r.model.mesh;
  down.initial.mesh_vertices = 300;
  CHECK(std::abs(build_initial_model(down).mesh.num_vertices() - 300) <= 6);
}
