// Delaunay flip passes (docs/METHOD.md section 7).
#include "remesh/flips.hpp"

#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <map>
#include <random>

using namespace plateau::engine;

namespace {

constexpr double kPi = 3.14159265358979323846;

double angle(const Vec3& apex, const Vec3& p, const Vec3& q) {
  return std::atan2((p - apex).cross(q - apex).norm(), (p - apex).dot(q - apex));
}

// Largest sum of the two angles opposite an interior edge.
double worst_opposite_sum(const Mesh& mesh) {
  const Topology topo = build_topology(mesh);
  double worst = 0.0;
  for (int e = 0; e < topo.num_edges(); ++e) {
    if (topo.edge_valence(e) != 2) continue;
    const auto [i, j] = topo.edges[e];
    double sum = 0.0;
    for (int s = 0; s < 2; ++s) {
      const Face& t = mesh.faces[topo.edge_face_list[topo.edge_face_offsets[e] + s]];
      for (int v : t)
        if (v != i && v != j) sum += angle(mesh.point(v), mesh.point(i), mesh.point(j));
    }
    worst = std::max(worst, sum);
  }
  return worst;
}

// Every interior edge has two faces that use it in opposite directions.
bool consistently_oriented(const Mesh& mesh) {
  std::map<std::pair<int, int>, int> directed;
  for (const Face& t : mesh.faces)
    for (int k = 0; k < 3; ++k)
      if (++directed[{t[k], t[(k + 1) % 3]}] > 1) return false;
  return true;
}

}  // namespace

TEST_CASE("flips: a pass makes a jittered grid Delaunay and keeps it a consistent manifold") {
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    Model model = plateau::test::free_model(plateau::test::jittered_grid(12, 0.4, 0.0, seed));
    Mesh& mesh = model.mesh;
    const int faces = mesh.num_faces();
    const Topology before = build_topology(mesh);
    REQUIRE(worst_opposite_sum(mesh) > kPi + 0.1);
    const remesh::FlipReport r = remesh::delaunay_flip_pass(model);
    CAPTURE(seed);
    CHECK(r.flips > 0);
    CHECK(r.refused == 0);
    CHECK(!r.topology_changed());
    CHECK(worst_opposite_sum(mesh) <= kPi + 1e-9);
    CHECK(mesh.num_faces() == faces);
    const Topology after = build_topology(mesh);
    CHECK(after.num_edges() == before.num_edges());
    CHECK(after.boundary.size() == before.boundary.size());
    CHECK(after.non_manifold_edges == 0);
    CHECK(after.non_manifold_vertices == 0);
    CHECK(consistently_oriented(mesh));
    // A second pass finds nothing to do.
    CHECK(remesh::delaunay_flip_pass(model).flips == 0);
  }
}

TEST_CASE("flips: the two triangles of a thin quad are flipped to the short diagonal") {
  Mesh mesh;
  mesh.x.resize(12);
  mesh.set_point(0, Vec3(-1, 0, 0));
  mesh.set_point(1, Vec3(1, 0, 0));
  mesh.set_point(2, Vec3(0, 0.2, 0));
  mesh.set_point(3, Vec3(0, -0.2, 0));
  mesh.faces = {{0, 1, 2}, {1, 0, 3}};
  Model model = plateau::test::free_model(mesh);
  const remesh::FlipReport r = remesh::delaunay_flip_pass(model);
  mesh = model.mesh;
  CHECK(r.flips == 1);
  const Topology topo = build_topology(mesh);
  bool has_short = false;
  for (const auto& e : topo.edges) has_short |= (e[0] == 2 && e[1] == 3);
  CHECK(has_short);
  CHECK(consistently_oriented(mesh));
}

TEST_CASE("flips: without surgery a flip whose new edge exists already is refused") {
  // A flat tetrahedron: every edge's flipped edge exists.
  Mesh mesh;
  mesh.x.resize(12);
  mesh.set_point(0, Vec3(0, 0, 0));
  mesh.set_point(1, Vec3(1, 0, 0));
  mesh.set_point(2, Vec3(0, 1, 0));
  mesh.set_point(3, Vec3(0.3, 0.3, 0.01));  // almost flat: opposite angles near pi
  mesh.faces = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {2, 0, 3}};
  Model model = plateau::test::free_model(mesh);
  remesh::FlipOptions options;
  options.surgery = false;
  const remesh::FlipReport r = remesh::delaunay_flip_pass(model, options);
  CHECK(r.flips == 0);
  CHECK(r.refused > 0);
  CHECK(model.mesh.faces == mesh.faces);
}
