// Robust start: poor initial meshes converge, unusable ones are rejected.
#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/io.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/engine/solver.hpp"

#include "support/solver_cases.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <random>

using namespace plateau::engine;
using namespace plateau::test;

namespace {

constexpr double kPi = 3.14159265358979323846;

Problem saddle_problem(int vertices) {
  std::vector<Vec3> pts;
  for (int i = 0; i < 96; ++i) {
    const double s = 2 * kPi * i / 96;
    pts.emplace_back(std::cos(s), std::sin(s), 0.5 * std::cos(2 * s));
  }
  Problem p;
  p.boundaries = {Curve::polyline(pts)};
  p.vertices = vertices;
  return p;
}

}  // namespace

TEST_CASE("robust: the saddle from a creased disk reaches the area of the flat start") {
  // The paper's saddle example: fold the spanning disk along x = 0 into a sharp V (the crease
  // vanishes at the boundary) and let the solver unfold it.
  const Problem problem = saddle_problem(800);
  const Model flat = build_initial_model(problem);
  Model creased = flat;
  for (int v = 0; v < creased.mesh.num_vertices(); ++v) {
    if (creased.constraints[v].kind != VertexKind::Free) continue;
    Vec3 p = creased.mesh.point(v);
    const double r2 = p.x() * p.x() + p.y() * p.y();
    p.z() += 0.9 * std::abs(p.x()) * (1.0 - r2);
    creased.mesh.set_point(v, p);
  }
  REQUIRE(angle_stats(creased.mesh).min_angle_deg < angle_stats(flat.mesh).min_angle_deg);
  Solver from_flat(flat, problem), from_crease(creased, problem);
  const SolveResult a = from_flat.run(), b = from_crease.run();
  MESSAGE("saddle: flat start area " << a.status.area << " (" << a.status.iteration
                                     << " its), creased start " << b.status.area << " ("
                                     << b.status.iteration << " its); Evolver Lagrange-6 "
                                     << 3.826973666276);
  CHECK(a.converged());
  CHECK(b.converged());
  CHECK(std::abs(a.status.area - b.status.area) / a.status.area <= 1e-3);
  // Both near the reference area of bench/evolver/results.md (Lagrange order 6).
  CHECK(std::abs(a.status.area - 3.826973666276) / 3.826973666276 <= 3e-3);
}

TEST_CASE("robust: irregular, non-Delaunay meshes with slivers and near-duplicates converge") {
  // A jittered grid whose diagonals ignore the Delaunay criterion, mapped onto the unit disk
  // (square -> disk: x sqrt(1 - y^2/2), y sqrt(1 - x^2/2), so its rim lies on the circle), with
  // one interior vertex moved to within 1e-7 of a neighbour: a cap under volume control must
  // still converge, with no NaN on the way.
  Mesh mesh = jittered_grid(16, 0.45, 0.0, 9);
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const int i = v % 17, j = v / 17;
    Vec3 p = mesh.point(v);
    // Keep the rim straight before mapping: rim vertices are not jittered across the edge.
    const double x = (i == 0 || i == 16) ? i / 8.0 - 1 : 2 * p.x() - 1;
    const double y = (j == 0 || j == 16) ? j / 8.0 - 1 : 2 * p.y() - 1;
    p.x() = x * std::sqrt(1 - y * y / 2);
    p.y() = y * std::sqrt(1 - x * x / 2);
    mesh.set_point(v, p);
  }
  const int a = 8 * 17 + 8, b = a + 1;
  mesh.set_point(b, mesh.point(a) + Vec3(1e-7, 0, 0));
  REQUIRE(angle_stats(mesh).min_angle_deg < 1e-3);  // the near-duplicate makes slivers
  Problem problem;
  problem.initial.kind = InitialSpec::Kind::Mesh;
  problem.initial.mesh = mesh;
  problem.control = {Control::Kind::Volume, 0.8};
  Solver solver(build_initial_model(problem), problem);
  int non_finite = 0;
  const SolveResult r = solver.run([&](const Model& m, const IterationStatus& s) {
    non_finite += !m.mesh.x.allFinite() || !std::isfinite(s.energy);
  });
  MESSAGE("irregular start: " << r.message << " min angle "
                              << angle_stats(r.model.mesh).min_angle_deg);
  CHECK(non_finite == 0);
  CHECK(r.converged());
  CHECK(std::abs(r.status.volume - 0.8) <= 1e-9);
  CHECK(angle_stats(r.model.mesh).min_angle_deg > 20.0);
}

TEST_CASE("robust: unusable meshes are rejected with a message naming what is wrong") {
  const auto rejected = [](Mesh mesh, const std::string& expect) {
    Problem problem;
    problem.initial.kind = InitialSpec::Kind::Mesh;
    problem.initial.mesh = std::move(mesh);
    try {
      build_initial_model(problem);
      FAIL("accepted a mesh that should be rejected: " << expect);
    } catch (const InvalidInput& e) {
      CAPTURE(e.what());
      CHECK(std::string(e.what()).find(expect) != std::string::npos);
    }
  };
  Mesh nan_mesh = icosphere(1, 1.0);
  nan_mesh.x[7] = std::nan("");
  rejected(nan_mesh, "NaN");

  Mesh zero_area = icosphere(1, 1.0);
  zero_area.set_point(zero_area.faces[3][0], zero_area.point(zero_area.faces[3][1]));
  rejected(zero_area, "face");

  Mesh fin = hex_patch(2, 1.0);
  const int n = fin.num_vertices();
  fin.x.conservativeResize(3 * (n + 1));
  fin.set_point(n, Vec3(0.2, 0.1, 1.0));
  fin.faces.push_back({fin.faces[0][0], fin.faces[0][1], n});  // a third face on an edge
  rejected(fin, "non-manifold");
}

TEST_CASE("robust: a run from a degenerate but valid start never produces NaN") {
  // A flat disk whose interior is squashed into a thin band: many near-degenerate triangles.
  Problem problem = cap_problem(1.0, 500);
  Model model = build_initial_model(problem);
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    if (model.constraints[v].kind != VertexKind::Free) continue;
    Vec3 p = model.mesh.point(v);
    p.y() *= 0.05;
    model.mesh.set_point(v, p);
  }
  Solver solver(model, problem);
  int non_finite = 0;
  const SolveResult r = solver.run([&](const Model& m, const IterationStatus& s) {
    non_finite += !m.mesh.x.allFinite() || !std::isfinite(s.energy) || !std::isfinite(s.area);
  });
  MESSAGE("squashed start: " << r.message);
  CHECK(non_finite == 0);
  CHECK(r.model.mesh.x.allFinite());
  CHECK(std::isfinite(r.status.area));
}
