// Forces on the supports in physical units (forces.hpp).
//  - Catenoid r = cosh z between rings at z = +-0.6: the axial force through every horizontal
//    section of a minimal surface of revolution is 2 pi r T cos(phi) = 2 pi c T (c the neck
//    radius, 1 here), so each ring is pulled toward the other with 2 pi T. The two pulls cancel:
//    the total of -dA/dx over all vertices is zero (translation invariance of A), so their sum is
//    the interior vertices' tangential area gradient that the CVT leaves (docs/METHOD.md 6).
//  - Hemisphere bubble of radius 1 on the table z = 0 at T = 1 N/m: p = 2H T = 2 Pa; the film
//    pulls the table up with 2 pi R T, the gas pushes it down with p pi R^2 T = 2 pi: net 0.
//  - Millimetres: the same catenoid read in mm gives forces 1e-3 times, moments 1e-6 times.
#include "plateau/engine/forces.hpp"

#include "plateau/engine/initial.hpp"
#include "plateau/engine/solver.hpp"

#include "support/solver_cases.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace plateau::engine;
using namespace plateau::test;

namespace {
constexpr double kPi = 3.14159265358979323846;

// Solves `p` from its initial model; the run must converge and report forces.
SolveResult solve_with_forces(const Problem& p) {
  Solver solver(build_initial_model(p), p);
  SolveResult r = solver.run();
  REQUIRE(r.converged());
  REQUIRE(r.forces.has_value());
  return r;
}
}

TEST_CASE("forces: catenoid rings pulled together with 2 pi T, balanced") {
  Problem p = catenoid_problem(0.6, 1500);
  p.units = Units{Units::Length::Metre, 1.0};
  const SolveResult r = solve_with_forces(p);
  const ForcesResult& f = *r.forces;
  REQUIRE(f.curves.size() == 2);
  // Which ring is on top.
  const int top = r.model.curves[0].anchor().z() > 0.0 ? 0 : 1;
  const Vec3 ft = f.curves[top].force, fb = f.curves[1 - top].force;
  const Vec3 sum = ft + fb;
  MESSAGE("catenoid " << r.model.mesh.num_vertices() << " vertices: top ring " << ft.transpose()
                      << ", bottom ring " << fb.transpose() << ", sum / 2 pi "
                      << sum.norm() / (2.0 * kPi) << ", top rel error "
                      << -ft.z() / (2.0 * kPi) - 1.0);
  CHECK(std::abs(-ft.z() / (2.0 * kPi) - 1.0) < 5e-3);
  CHECK(std::abs(fb.z() / (2.0 * kPi) - 1.0) < 5e-3);
  CHECK(sum.norm() < 1e-4 * 2.0 * kPi);
  // Radial pulls cancel around each ring, and so do the moments about the axis.
  CHECK(std::hypot(ft.x(), ft.y()) < 1e-3 * 2.0 * kPi);
  CHECK((f.curves[0].moment + f.curves[1].moment).norm() < 1e-3 * 2.0 * kPi);
  CHECK(f.pressure_pa == doctest::Approx(0.0).epsilon(1e-3).scale(1.0));

  // The same geometry in millimetres: 1e-3 N per model unit of force, 1e-6 N m of moment.
  const ForcesResult mm = measure_forces(r.model, r.pressure_measured, {}, {},
                                         Units{Units::Length::Millimetre, 1.0});
  CHECK(mm.curves[top].force.z() == doctest::Approx(1e-3 * ft.z()).epsilon(1e-12));
  CHECK(mm.curves[top].moment.x() == doctest::Approx(1e-6 * f.curves[top].moment.x()).epsilon(1e-9).scale(1e-12));
}

TEST_CASE("forces: a hemisphere bubble on a table, p = 2 Pa, pull and gas load cancel") {
  Problem p;
  p.surface_boundaries.push_back({Surface::plane(Vec3::Zero(), Vec3::UnitZ()), Vec3::Zero(), 1.3});
  p.control = {Control::Kind::Volume, 2.0 * kPi / 3.0};
  p.vertices = 800;
  p.units = Units{Units::Length::Metre, 1.0};
  const SolveResult r = solve_with_forces(p);
  const ForcesResult& f = *r.forces;
  REQUIRE(f.surfaces.size() == 1);
  const SupportForce& s = f.surfaces[0];
  MESSAGE("bubble: p " << f.pressure_pa << " Pa, pull " << s.pull.force.transpose() << ", gas "
                       << s.pressure.force.transpose() << ", total " << s.total.force.transpose());
  CHECK(f.pressure_pa == doctest::Approx(2.0).epsilon(0.02));
  CHECK(s.pull.force.z() == doctest::Approx(2.0 * kPi).epsilon(0.02));
  CHECK(s.pressure.force.z() == doctest::Approx(-2.0 * kPi).epsilon(0.02));
  CHECK(std::abs(s.total.force.z()) < 1e-3 * 2.0 * kPi);
  CHECK(std::abs(s.normal) < 1e-3 * 2.0 * kPi);
  CHECK(s.tangential < 1e-3 * 2.0 * kPi);
}

TEST_CASE("forces: a cable's tension is its multiplier times T") {
  Problem problem;
  problem.boundaries.push_back(Curve::polyline(
      {Vec3(1, 1, 0), Vec3(0, 1, 0), Vec3(0, 0, 0), Vec3(1, 0, 0)}, /*closed=*/false));
  problem.cables.push_back({Vec3(1, 0, 0), Vec3(1, 1, 0), 1.2});
  problem.control = {Control::Kind::T, 0.0};
  problem.vertices = 500;
  problem.units = Units{Units::Length::Millimetre, 0.05};  // 50 mN/m, lengths in mm
  const SolveResult r = solve_with_forces(problem);
  REQUIRE(r.forces->cable_tensions.size() == 1);
  CHECK(r.forces->cable_tensions[0] == doctest::Approx(r.cables[0].tension * 0.05 * 1e-3));
  // The film pulls the cable toward the frame (-x) and the frame's pull balances it.
  const Vec3 cable = r.forces->cables[0].force, frame = r.forces->curves[0].force;
  MESSAGE("cable pull " << cable.transpose() << " N, frame " << frame.transpose() << " N");
  CHECK(cable.x() < 0.0);
  CHECK((cable + frame).norm() < 1e-2 * cable.norm());
}
