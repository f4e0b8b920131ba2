// Vertex density control: progressive splits and collapses (docs/METHOD.md section 7).
#include "remesh/density.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "remesh/flips.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <vector>

using namespace plateau::engine;
using remesh::adjust_density;
using remesh::DensityOptions;
using remesh::DensityReport;

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Shape {
  int euler = 0;
  int loops = 0;
};

Shape shape_of(const Mesh& mesh) {
  const Topology topo = build_topology(mesh);
  return {mesh.num_vertices() - topo.num_edges() + mesh.num_faces(),
          static_cast<int>(topo.boundary_loops.size())};
}

double quality(const Mesh& mesh, const Face& t) {
  const Vec3 a = mesh.point(t[0]), b = mesh.point(t[1]), c = mesh.point(t[2]);
  const double s = (b - a).squaredNorm() + (c - b).squaredNorm() + (a - c).squaredNorm();
  return 2.0 * std::sqrt(3.0) * (b - a).cross(c - a).norm() / s;
}

double min_quality(const Mesh& mesh) {
  double q = 1.0;
  for (const Face& t : mesh.faces) q = std::min(q, quality(mesh, t));
  return q;
}

double mean_edge_length(const Mesh& mesh) {
  const Topology topo = build_topology(mesh);
  double sum = 0.0;
  for (const auto& [a, b] : topo.edges) sum += (mesh.point(a) - mesh.point(b)).norm();
  return sum / topo.num_edges();
}

// Validation after every mutation: a consistently oriented 2-manifold of the expected Euler
// characteristic and boundary loops, no faceless or degenerate element, constraints in step
// with the vertices and constrained boundary vertices on their curves.
void check_valid(const Model& model, const Shape& expected) {
  const Mesh& mesh = model.mesh;
  const Topology topo = build_topology(mesh);
  CHECK(topo.non_manifold_edges == 0);
  CHECK(topo.non_manifold_vertices == 0);
  CHECK(mesh.num_vertices() - topo.num_edges() + mesh.num_faces() == expected.euler);
  CHECK(static_cast<int>(topo.boundary_loops.size()) == expected.loops);
  std::map<std::pair<int, int>, int> directed;
  bool once = true;
  for (const Face& t : mesh.faces)
    for (int k = 0; k < 3; ++k) once &= ++directed[{t[k], t[(k + 1) % 3]}] == 1;
  CHECK(once);
  CHECK(static_cast<int>(model.constraints.size()) == mesh.num_vertices());
  CHECK_NOTHROW(check_model(model));
  int faceless = 0;
  for (int v = 0; v < mesh.num_vertices(); ++v)
    faceless += topo.vertex_face_offsets[v + 1] == topo.vertex_face_offsets[v];
  CHECK(faceless == 0);
  CHECK(min_quality(mesh) > 0.02);
  double off_curve = 0.0;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const VertexConstraint& c = model.constraints[v];
    if (c.kind == VertexKind::Free || c.curve < 0) continue;
    const Vec3 p = mesh.point(v);
    off_curve = std::max(off_curve, (model.curves[c.curve].closest_point(p) - p).norm());
  }
  CHECK(off_curve < 1e-9);
}

// Boundary vertices carry the boundary constraint and interior ones are free: the constraints
// were permuted with the vertices.
void check_constraints_follow_boundary(const Model& model, VertexKind boundary_kind) {
  const Topology topo = build_topology(model.mesh);
  std::vector<char> on_boundary(model.mesh.num_vertices(), 0);
  for (const BoundaryHalfedge& h : topo.boundary) on_boundary[h.from] = 1;
  int wrong = 0;
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    const VertexKind expected = on_boundary[v] ? boundary_kind : VertexKind::Free;
    wrong += model.constraints[v].kind != expected;
    if (on_boundary[v]) wrong += model.constraints[v].curve != 0;
  }
  CHECK(wrong == 0);
}

Model unit_disk(int vertices, BoundaryMode mode, std::uint64_t seed) {
  Problem problem;
  problem.boundaries = {Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 1.0)};
  problem.vertices = vertices;
  problem.boundary_mode = mode;
  problem.seed = seed;
  return build_initial_model(problem);
}

// Stands in for the solver's CVT round: damped Laplacian steps of the free interior vertices
// (pulled back onto the sphere of `radius` when it is positive), each followed by a Delaunay
// flip pass.
void relax(Model& model, int steps, double radius = 0.0) {
  Mesh& mesh = model.mesh;
  for (int s = 0; s < steps; ++s) {
    const Topology topo = build_topology(mesh);
    std::vector<Vec3> sum(mesh.num_vertices(), Vec3::Zero());
    std::vector<int> count(mesh.num_vertices(), 0);
    std::vector<char> fixed(mesh.num_vertices(), 0);
    for (const BoundaryHalfedge& h : topo.boundary) fixed[h.from] = 1;
    for (const auto& [a, b] : topo.edges) {
      sum[a] += mesh.point(b);
      sum[b] += mesh.point(a);
      ++count[a];
      ++count[b];
    }
    for (int v = 0; v < mesh.num_vertices(); ++v) {
      if (fixed[v] || model.constraints[v].kind != VertexKind::Free || count[v] == 0) continue;
      const Vec3 p = 0.5 * mesh.point(v) + 0.5 * sum[v] / count[v];
      mesh.set_point(v, radius > 0.0 ? Vec3(radius * p.normalized()) : p);
    }
    remesh::delaunay_flip_pass(model);
  }
}

// The budget: splits and collapses together stay within max_change_fraction of the count.
void check_progressive(const DensityReport& r, double fraction) {
  const int budget = std::max(1, static_cast<int>(std::floor(fraction * r.vertices_before)));
  CHECK(r.splits + r.collapses <= budget);
  CHECK(r.vertices_after == r.vertices_before + r.splits - r.collapses);
}

}  // namespace

TEST_CASE("density: target_edge_length_for_count is the equilateral edge for 2N faces") {
  // The unit square has area 1; 2N equilateral faces of edge h cover sqrt(3)/4 h^2 2N = 1.
  const Mesh square = plateau::test::jittered_grid(10, 0.0, 0.0, 1);
  CHECK(remesh::target_edge_length_for_count(square, 1000) ==
        doctest::Approx(std::sqrt(2.0 / (std::sqrt(3.0) * 1000.0))).epsilon(1e-12));
  // A hexagonal patch of edge 0.1 has 6 r^2 faces on 3 r^2 + 3 r + 1 vertices: h -> 0.1 as r
  // grows, h = 0.1 sqrt(3 r^2 / (3 r^2 + 3 r + 1)) exactly.
  const Mesh hex = plateau::test::hex_patch(20, 0.1);
  CHECK(remesh::target_edge_length_for_count(hex, hex.num_vertices()) ==
        doctest::Approx(0.1 * std::sqrt(1200.0 / 1261.0)).epsilon(1e-12));
  CHECK_THROWS_AS(remesh::target_edge_length_for_count(hex, 0), InvalidInput);
  CHECK_THROWS_AS(remesh::target_edge_length_for_count(Mesh{}, 10), InvalidInput);
}

TEST_CASE("density: options and models that cannot be used are rejected") {
  Model model = plateau::test::free_model(plateau::test::hex_patch(3, 1.0));
  DensityOptions none;
  CHECK_THROWS_AS(adjust_density(model, none), InvalidInput);
  DensityOptions inverted;
  inverted.target_edge_length = 1.0;
  inverted.split_ratio = 0.5;
  CHECK_THROWS_AS(adjust_density(model, inverted), InvalidInput);
  DensityOptions fine;
  fine.target_edge_length = 1.0;
  model.constraints.pop_back();
  CHECK_THROWS_AS(adjust_density(model, fine), InvalidInput);
}

TEST_CASE("density: a mesh already at its target edge length is left bit for bit alone") {
  Model model = plateau::test::free_model(plateau::test::hex_patch(6, 0.25));
  const Model before = model;
  DensityOptions options;
  options.target_edge_length = 0.25;
  const DensityReport r = adjust_density(model, options);
  CHECK(r.splits == 0);
  CHECK(r.collapses == 0);
  CHECK(r.vertices_after == r.vertices_before);
  CHECK(r.target_edge_length == 0.25);
  CHECK(model.mesh.faces == before.mesh.faces);
  CHECK(model.mesh.x == before.mesh.x);
}

TEST_CASE("density: a sliding disk scaled by 2 grows toward 4x the vertices at the old density") {
  Model model = unit_disk(300, BoundaryMode::Slide, 3);
  const Shape shape = shape_of(model.mesh);
  REQUIRE(shape.euler == 1);
  REQUIRE(shape.loops == 1);
  const int n0 = model.mesh.num_vertices();
  const double h = remesh::target_edge_length_for_count(model.mesh, n0);
  model.mesh.x *= 2.0;
  model.curves[0] = Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 2.0);
  DensityOptions options;
  options.target_edge_length = h;
  for (int call = 0; call < 30; ++call) {
    CAPTURE(call);
    const DensityReport r = adjust_density(model, options);
    check_progressive(r, options.max_change_fraction);
    // Far from the target every call grows the mesh by the full budget.
    if (r.vertices_before < 2 * n0)
      CHECK(r.vertices_after == r.vertices_before + static_cast<int>(0.1 * r.vertices_before));
    check_valid(model, shape);
    check_constraints_follow_boundary(model, VertexKind::OnCurve);
    relax(model, 5);
    check_valid(model, shape);
  }
  const double ratio = static_cast<double>(model.mesh.num_vertices()) / n0;
  const double mean = mean_edge_length(model.mesh);
  MESSAGE("vertices " << n0 << " -> " << model.mesh.num_vertices() << " (x" << ratio
                      << "), mean edge / h = " << mean / h);
  // 4x the area at the density of n0 vertices (seed 3: x3.99, mean edge 1.03 h).
  CHECK(ratio > 3.4);
  CHECK(ratio < 4.6);
  CHECK(std::abs(mean / h - 1.0) < 0.15);
  // Converged: one more call finds (almost) nothing to split.
  const DensityReport last = adjust_density(model, options);
  CHECK(last.splits + last.collapses <= n0 / 50);
}

TEST_CASE("density: a target vertex count holds the count while the area grows") {
  Model model = unit_disk(400, BoundaryMode::Slide, 4);
  const Shape shape = shape_of(model.mesh);
  const int n0 = model.mesh.num_vertices();
  const double h0 = remesh::target_edge_length_for_count(model.mesh, n0);
  model.mesh.x *= 2.0;
  model.curves[0] = Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 2.0);
  DensityOptions options;
  options.target_vertex_count = n0;
  for (int call = 0; call < 10; ++call) {
    const DensityReport r = adjust_density(model, options);
    CHECK(r.target_edge_length == doctest::Approx(2.0 * h0).epsilon(1e-9));  // h ~ sqrt(A)
    check_valid(model, shape);
    relax(model, 3);
  }
  CHECK(std::abs(model.mesh.num_vertices() - n0) < n0 / 10);
}

TEST_CASE("density: a larger target edge length removes vertices progressively") {
  Model model = unit_disk(1200, BoundaryMode::Slide, 5);
  const Shape shape = shape_of(model.mesh);
  const int n0 = model.mesh.num_vertices();
  DensityOptions options;
  options.target_vertex_count = 300;
  double h = 0.0;
  for (int call = 0; call < 30; ++call) {
    CAPTURE(call);
    const DensityReport r = adjust_density(model, options);
    h = r.target_edge_length;
    check_progressive(r, options.max_change_fraction);
    if (r.vertices_before > 2 * 300) CHECK(r.vertices_after < r.vertices_before);
    check_valid(model, shape);
    check_constraints_follow_boundary(model, VertexKind::OnCurve);
    relax(model, 5);
    check_valid(model, shape);
  }
  const double mean = mean_edge_length(model.mesh);
  MESSAGE("vertices " << n0 << " -> " << model.mesh.num_vertices()
                      << ", mean edge / h = " << mean / h);
  CHECK(model.mesh.num_vertices() < n0 / 2);
  CHECK(std::abs(mean / h - 1.0) < 0.15);
}

TEST_CASE("density: pinned boundary vertices never move and are refined only when asked") {
  for (const bool refine : {false, true}) {
    CAPTURE(refine);
    Model model = unit_disk(200, BoundaryMode::Pin, 7);
    const Shape shape = shape_of(model.mesh);
    std::vector<Vec3> pinned;
    for (int v = 0; v < model.mesh.num_vertices(); ++v)
      if (model.constraints[v].kind == VertexKind::Pinned) pinned.push_back(model.mesh.point(v));
    DensityOptions options;
    options.target_edge_length = 0.5 * mean_edge_length(model.mesh);
    options.split_pinned_boundary = refine;
    for (int call = 0; call < 12; ++call) {
      const DensityReport r = adjust_density(model, options);
      check_progressive(r, options.max_change_fraction);
      check_valid(model, shape);
      check_constraints_follow_boundary(model, VertexKind::Pinned);
      relax(model, 3);
    }
    // Every original pinned vertex is still there, exactly where it was.
    std::vector<Vec3> now;
    for (int v = 0; v < model.mesh.num_vertices(); ++v)
      if (model.constraints[v].kind == VertexKind::Pinned) now.push_back(model.mesh.point(v));
    int missing = 0;
    for (const Vec3& p : pinned)
      missing += std::none_of(now.begin(), now.end(), [&](const Vec3& q) { return p == q; });
    CHECK(missing == 0);
    if (refine)
      CHECK(now.size() > pinned.size());  // the new ones lie on the circle (check_valid)
    else
      CHECK(now.size() == pinned.size());
  }
}

TEST_CASE("density: pinned vertices survive collapses around them") {
  Model model = unit_disk(1000, BoundaryMode::Pin, 9);
  const Shape shape = shape_of(model.mesh);
  // Pin a scattered set of interior vertices too, so collapses meet pinned interior ends.
  std::map<int, Vec3> pins;
  for (int v = 0; v < model.mesh.num_vertices(); v += 7) {
    model.constraints[v] = {VertexKind::Pinned, -1};
    pins[v] = model.mesh.point(v);
  }
  std::vector<Vec3> pinned;
  for (int v = 0; v < model.mesh.num_vertices(); ++v)
    if (model.constraints[v].kind == VertexKind::Pinned) pinned.push_back(model.mesh.point(v));
  DensityOptions options;
  options.target_edge_length = 2.0 * mean_edge_length(model.mesh);
  int collapses = 0;
  for (int call = 0; call < 10; ++call) {
    const DensityReport r = adjust_density(model, options);
    collapses += r.collapses;
    check_valid(model, shape);
    relax(model, 3);
  }
  CHECK(collapses > 0);
  std::vector<Vec3> now;
  for (int v = 0; v < model.mesh.num_vertices(); ++v)
    if (model.constraints[v].kind == VertexKind::Pinned) now.push_back(model.mesh.point(v));
  CHECK(now.size() == pinned.size());
  int missing = 0;
  for (const Vec3& p : pinned)
    missing += std::none_of(now.begin(), now.end(), [&](const Vec3& q) { return p == q; });
  CHECK(missing == 0);
}

TEST_CASE("density: boundary splits land midway in arc length, across s = 0 too") {
  // A fan over a circle with 8 rim vertices at s = (k + 1/2) / 8: the rim edge across s = 0
  // must be split at s = 0, not at s = 1/2 (the average of its two parameters).
  Model model;
  model.curves = {Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 1.0)};
  const Curve& circle = model.curves[0];
  model.mesh.x.resize(27);
  model.mesh.set_point(0, Vec3::Zero());
  model.constraints.assign(9, {});
  for (int k = 0; k < 8; ++k) {
    model.mesh.set_point(1 + k, circle.point_at((k + 0.5) / 8.0));
    model.constraints[1 + k] = {VertexKind::OnCurve, 0};
    model.mesh.faces.push_back({0, 1 + k, 1 + (k + 1) % 8});
  }
  DensityOptions options;
  options.target_edge_length = 0.2;  // every edge is longer than 4/3 h
  options.max_change_fraction = 10.0;
  const DensityReport r = adjust_density(model, options);
  CHECK(r.splits == 16);  // the 8 spokes and the 8 rim edges of the original mesh
  check_valid(model, {1, 1});
  check_constraints_follow_boundary(model, VertexKind::OnCurve);
  std::vector<double> s;
  for (int v = 0; v < model.mesh.num_vertices(); ++v)
    if (model.constraints[v].kind == VertexKind::OnCurve)
      s.push_back(circle.parameter_of(model.mesh.point(v)));
  std::sort(s.begin(), s.end());
  REQUIRE(s.size() == 16);
  for (int k = 0; k < 16; ++k) CHECK(s[k] == doctest::Approx(k / 16.0).epsilon(1e-12));
}

TEST_CASE("density: an icosphere keeps Euler characteristic 2 through splits and collapses") {
  Mesh sphere = plateau::test::icosphere(3, 1.0);
  // Tangential-ish jitter so edge lengths spread and one call both splits and collapses.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double h0 = mean_edge_length(sphere);
  for (int v = 0; v < sphere.num_vertices(); ++v) {
    const Vec3 p = sphere.point(v) + 0.3 * h0 * Vec3(u(rng), u(rng), u(rng));
    sphere.set_point(v, p.normalized());
  }
  Model model = plateau::test::free_model(sphere);
  Shape shape = shape_of(model.mesh);
  REQUIRE(shape.euler == 2);
  const int n0 = model.mesh.num_vertices();
  int splits = 0, collapses = 0, mixed_calls = 0;
  // Enough calls per phase for the 10 % budget to reach each target (1.1^40 > 2.5^2 / 0.6^2).
  for (const double scale : {1.0, 2.5, 0.6}) {
    DensityOptions options;
    options.target_edge_length = scale * h0;
    for (int call = 0; call < 40; ++call) {
      const DensityReport r = adjust_density(model, options);
      check_progressive(r, options.max_change_fraction);
      splits += r.splits;
      collapses += r.collapses;
      mixed_calls += r.splits > 0 && r.collapses > 0;
      check_valid(model, shape);
      // The flip pass may do surgery on a curved mesh (docs/METHOD.md section 7); the shape it
      // leaves is the baseline for the next call.
      relax(model, 3, 1.0);
      shape = shape_of(model.mesh);
    }
    const double mean = mean_edge_length(model.mesh) / options.target_edge_length;
    MESSAGE("h = " << scale << " h0: " << n0 << " -> " << model.mesh.num_vertices()
                   << " vertices, mean edge / h = " << mean);
    CHECK(std::abs(mean - 1.0) < 0.15);
  }
  CHECK(shape.euler == 2);
  CHECK(splits > 0);
  CHECK(collapses > 0);
  CHECK(mixed_calls > 0);
}

TEST_CASE("density: a free-boundary grid refines and coarsens with its boundary loop intact") {
  Model model = plateau::test::free_model(plateau::test::jittered_grid(16, 0.3, 0.0, 2));
  const Shape shape = shape_of(model.mesh);
  const double h0 = mean_edge_length(model.mesh);
  for (const double scale : {0.5, 2.0}) {
    DensityOptions options;
    options.target_edge_length = scale * h0;
    for (int call = 0; call < 12; ++call) {
      const DensityReport r = adjust_density(model, options);
      check_progressive(r, options.max_change_fraction);
      check_valid(model, shape);
      relax(model, 2);
    }
  }
}

TEST_CASE("density: a one-sided Moebius band is edited face by face") {
  // Strip of 24 quads around the core circle with a half twist; faces cannot be oriented.
  const int n = 24;
  Mesh mesh;
  mesh.x.resize(6 * n);
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * kPi * i / n;
    const Vec3 centre(2.0 * std::cos(a), 2.0 * std::sin(a), 0.0);
    const Vec3 across = std::cos(a / 2) * Vec3(std::cos(a), std::sin(a), 0) +
                        std::sin(a / 2) * Vec3::UnitZ();
    mesh.set_point(2 * i, centre - 0.3 * across);
    mesh.set_point(2 * i + 1, centre + 0.3 * across);
  }
  for (int i = 0; i < n; ++i) {
    const bool seam = i == n - 1;  // the twist swaps the two rims
    const int a = 2 * i, b = 2 * i + 1;
    const int c = seam ? 1 : 2 * (i + 1), d = seam ? 0 : 2 * (i + 1) + 1;
    mesh.faces.push_back({a, c, d});
    mesh.faces.push_back({a, d, b});
  }
  Model model = plateau::test::free_model(mesh);
  const Topology before = build_topology(model.mesh);
  REQUIRE(before.non_manifold_edges == 0);
  // One boundary curve, but its half-edges reverse at the seam, so build_topology walks it as
  // two pieces; the count must not change either way.
  const std::size_t loops = before.boundary_loops.size();
  const int euler = model.mesh.num_vertices() - before.num_edges() + model.mesh.num_faces();
  REQUIRE(euler == 0);
  DensityOptions options;
  options.target_edge_length = 0.2;
  int splits = 0;
  for (int call = 0; call < 10; ++call) {
    splits += adjust_density(model, options).splits;
    const Topology topo = build_topology(model.mesh);
    CHECK(topo.non_manifold_edges == 0);
    CHECK(topo.non_manifold_vertices == 0);
    CHECK(topo.boundary_loops.size() == loops);
    CHECK(model.mesh.num_vertices() - topo.num_edges() + model.mesh.num_faces() == 0);
    CHECK(min_quality(model.mesh) > 0.02);
  }
  CHECK(splits > 0);
}

TEST_CASE("density: an edge with three faces (a Plateau border) passes through unchanged") {
  // Three fins of a hexagonal patch, each hinged on the edge (0, 1) of the first.
  Mesh fin = plateau::test::hex_patch(2, 1.0);
  Mesh mesh;
  std::vector<Vec3> pts;
  // Fin k: the patch rotated by 120 k degrees about the x axis through vertices hinge_a,
  // hinge_b, which lie on y = 0.
  int hinge_a = -1, hinge_b = -1;
  for (int v = 0; v < fin.num_vertices(); ++v)
    if (std::abs(fin.point(v).y()) < 1e-12 && std::abs(fin.point(v).x()) < 1e-12) hinge_a = v;
  for (int v = 0; v < fin.num_vertices(); ++v)
    if (std::abs(fin.point(v).y()) < 1e-12 && std::abs(fin.point(v).x() - 1.0) < 1e-12)
      hinge_b = v;
  REQUIRE(hinge_a >= 0);
  REQUIRE(hinge_b >= 0);
  // Keep only the half y >= 0 of the patch so that the hinge is a boundary edge of each fin.
  std::vector<int> index(fin.num_vertices(), -1);
  for (int k = 0; k < 3; ++k) {
    const Eigen::AngleAxisd turn(2.0 * kPi * k / 3.0, Vec3::UnitX());
    std::vector<int> local(fin.num_vertices(), -1);
    for (const Face& t : fin.faces) {
      bool upper = true;
      for (int v : t) upper &= fin.point(v).y() >= -1e-12;
      if (!upper) continue;
      Face g;
      for (int c = 0; c < 3; ++c) {
        const int v = t[c];
        if (k > 0 && (v == hinge_a || v == hinge_b)) {
          g[c] = index[v];
          continue;
        }
        if (local[v] < 0) {
          local[v] = static_cast<int>(pts.size());
          pts.push_back(turn * fin.point(v));
          if (k == 0) index[v] = local[v];
        }
        g[c] = local[v];
      }
      mesh.faces.push_back(g);
    }
  }
  mesh.x.resize(3 * static_cast<Eigen::Index>(pts.size()));
  for (std::size_t i = 0; i < pts.size(); ++i) mesh.set_point(static_cast<int>(i), pts[i]);
  const int a = index[hinge_a], b = index[hinge_b];
  const auto faces_on_hinge = [&](const Mesh& m) {
    int count = 0;
    for (const Face& t : m.faces)
      count += std::count(t.begin(), t.end(), a) + std::count(t.begin(), t.end(), b) == 2;
    return count;
  };
  REQUIRE(build_topology(mesh).non_manifold_edges == 1);
  REQUIRE(faces_on_hinge(mesh) == 3);
  Model model = plateau::test::free_model(mesh);
  for (const double h : {0.4, 3.0}) {
    DensityOptions options;
    options.target_edge_length = h;
    for (int call = 0; call < 6; ++call) {
      const DensityReport r = adjust_density(model, options);
      CHECK(r.vertices_after == model.mesh.num_vertices());
      const Topology topo = build_topology(model.mesh);
      CHECK(topo.non_manifold_edges == 1);
      CHECK(min_quality(model.mesh) > 0.02);
    }
  }
  // Vertices are renumbered, but the hinge ends are never collapsed; find them by position.
  int na = -1, nb = -1;
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    if (model.mesh.point(v) == pts[a]) na = v;
    if (model.mesh.point(v) == pts[b]) nb = v;
  }
  REQUIRE(na >= 0);
  REQUIRE(nb >= 0);
  int on_hinge = 0;
  for (const Face& t : model.mesh.faces)
    on_hinge += std::count(t.begin(), t.end(), na) + std::count(t.begin(), t.end(), nb) == 2;
  CHECK(on_hinge == 3);
}

TEST_CASE("density: collapses stop at the smallest closed surface, a tetrahedron") {
  // Only the topological guards stand between an icosahedron and nothing: the normal-turn and
  // quality limits are off and every edge is far below the target.
  Model model = plateau::test::free_model(plateau::test::icosphere(0, 1.0));
  DensityOptions options;
  options.target_edge_length = 100.0;
  options.max_normal_turn_degrees = 180.0;
  options.min_face_quality = 0.0;
  options.max_change_fraction = 1.0;
  for (int call = 0; call < 20; ++call) {
    adjust_density(model, options);
    const Topology topo = build_topology(model.mesh);
    CHECK(topo.non_manifold_edges == 0);
    CHECK(topo.non_manifold_vertices == 0);
    CHECK(model.mesh.num_vertices() - topo.num_edges() + model.mesh.num_faces() == 2);
  }
  CHECK(model.mesh.num_vertices() >= 4);
  MESSAGE("icosahedron collapsed to " << model.mesh.num_vertices() << " vertices");
}

TEST_CASE("density: random targets on a rough sphere keep a closed manifold (fuzz)") {
  Mesh sphere = plateau::test::icosphere(2, 1.0);
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double h0 = mean_edge_length(sphere);
  for (int v = 0; v < sphere.num_vertices(); ++v)
    sphere.set_point(v, sphere.point(v) + 0.35 * h0 * Vec3(u(rng), u(rng), u(rng)));
  Model model = plateau::test::free_model(sphere);
  std::uniform_real_distribution<double> scale(0.3, 3.0);
  for (int call = 0; call < 60; ++call) {
    CAPTURE(call);
    const Shape before = shape_of(model.mesh);
    DensityOptions options;
    options.target_edge_length = scale(rng) * h0;
    options.max_change_fraction = 0.3;
    options.max_normal_turn_degrees = call % 2 == 0 ? 60.0 : 150.0;
    const DensityReport r = adjust_density(model, options);
    check_progressive(r, options.max_change_fraction);
    const Topology topo = build_topology(model.mesh);
    CHECK(topo.non_manifold_edges == 0);
    CHECK(topo.non_manifold_vertices == 0);
    CHECK(topo.boundary.empty());
    CHECK(model.mesh.num_vertices() - topo.num_edges() + model.mesh.num_faces() == before.euler);
    std::map<std::pair<int, int>, int> directed;
    bool once = true;
    for (const Face& t : model.mesh.faces)
      for (int k = 0; k < 3; ++k) once &= ++directed[{t[k], t[(k + 1) % 3]}] == 1;
    CHECK(once);
    CHECK(min_quality(model.mesh) > 0.0);
    if (call % 3 == 0) remesh::delaunay_flip_pass(model);
  }
}

TEST_CASE("density: edge sets and switches restrict the edits to boundary or interior") {
  // The solver balances each sliding curve's vertex count separately from the interior's
  // (solver.cpp): Boundary edits add or remove only vertices on that curve, Interior edits only
  // interior ones, and a switched-off operation never runs.
  const auto boundary_count = [](const Model& m) {
    int nb = 0;
    for (const VertexConstraint& c : m.constraints) nb += c.kind != VertexKind::Free;
    return nb;
  };
  const Model start = unit_disk(300, BoundaryMode::Slide, 5);
  const Shape shape = shape_of(start.mesh);
  const int n0 = start.mesh.num_vertices(), b0 = boundary_count(start);
  const double h = mean_edge_length(start.mesh);
  {
    Model model = start;
    DensityOptions options;
    options.target_edge_length = 0.5 * h;  // everything is "long"
    options.edges = DensityOptions::EdgeSet::Boundary;
    options.boundary_curve = 0;
    const DensityReport r = adjust_density(model, options);
    CHECK(r.splits > 0);
    CHECK(r.collapses == 0);
    CHECK(boundary_count(model) == b0 + r.splits);
    CHECK(model.mesh.num_vertices() == n0 + r.splits);
    check_valid(model, shape);
    check_constraints_follow_boundary(model, VertexKind::OnCurve);
  }
  {
    Model model = start;
    DensityOptions options;
    options.target_edge_length = 0.5 * h;
    options.edges = DensityOptions::EdgeSet::Boundary;
    options.boundary_curve = 1;  // no such curve on this disk: nothing qualifies
    const DensityReport r = adjust_density(model, options);
    CHECK(r.splits + r.collapses == 0);
    CHECK(model.mesh.x == start.mesh.x);
  }
  {
    Model model = start;
    DensityOptions options;
    options.target_edge_length = 0.5 * h;
    options.edges = DensityOptions::EdgeSet::Interior;
    const DensityReport r = adjust_density(model, options);
    CHECK(r.splits > 0);
    CHECK(boundary_count(model) == b0);
    check_valid(model, shape);
    check_constraints_follow_boundary(model, VertexKind::OnCurve);
  }
  {
    Model model = start;
    DensityOptions options;
    options.target_edge_length = 2.0 * h;  // everything is "short"
    options.split_ratio = 4.0 / 3.0;
    options.collapse_ratio = 1.0;
    options.edges = DensityOptions::EdgeSet::Boundary;
    options.boundary_curve = 0;
    const DensityReport r = adjust_density(model, options);
    CHECK(r.collapses > 0);
    CHECK(r.splits == 0);
    CHECK(boundary_count(model) == b0 - r.collapses);
    check_valid(model, shape);
    check_constraints_follow_boundary(model, VertexKind::OnCurve);
  }
  {
    Model model = start;
    DensityOptions options;
    options.target_edge_length = 0.5 * h;
    options.splits = false;
    options.collapses = false;
    const DensityReport r = adjust_density(model, options);
    CHECK(r.splits + r.collapses == 0);
    CHECK(model.mesh.x == start.mesh.x);
  }
}

TEST_CASE("density: a boundary row denser than its film sheds vertices, meeting halfway on the curve") {
  // A unit disk's row of sliding vertices, collapsed as the solver does when the row holds more
  // vertices than its length needs (boundary edges only, new edges up to 1.75 h): with the kept
  // vertex left in place every collapse doubled a boundary edge and was refused once the spacing
  // passed 2/3 of the split length; meeting halfway along the arc, the row loses vertices and
  // every vertex stays on the circle.
  const auto boundary_count = [](const Model& m) {
    int nb = 0;
    for (const VertexConstraint& c : m.constraints) nb += c.kind == VertexKind::OnCurve;
    return nb;
  };
  Model model = unit_disk(400, BoundaryMode::Slide, 3);
  const Shape shape = shape_of(model.mesh);
  const int b0 = boundary_count(model);
  const double spacing = 2.0 * 3.14159265358979323846 / b0;
  DensityOptions options;
  options.target_edge_length = 1.1 * spacing;  // every row edge is "short"
  options.split_ratio = 1.75;
  options.collapse_ratio = 1.0;
  options.splits = false;
  options.edges = DensityOptions::EdgeSet::Boundary;
  options.boundary_curve = 0;
  options.max_change_fraction = 5.5 / model.mesh.num_vertices();
  const DensityReport r = adjust_density(model, options);
  CHECK(r.collapses == 5);
  CHECK(boundary_count(model) == b0 - 5);
  check_valid(model, shape);
  check_constraints_follow_boundary(model, VertexKind::OnCurve);
  for (int v = 0; v < model.mesh.num_vertices(); ++v)
    if (model.constraints[v].kind == VertexKind::OnCurve)
      CHECK(std::abs(model.mesh.point(v).head<2>().norm() - 1.0) < 1e-9);
}
