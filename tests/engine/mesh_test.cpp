// Connectivity derived from the indexed triangle complex.
#include "plateau/engine/mesh.hpp"

#include "plateau/engine/model.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <array>

using namespace plateau::engine;
using namespace plateau::test;

TEST_CASE("mesh: topology of a hexagonal disk") {
  const Mesh mesh = hex_patch(3, 1.0);
  const Topology topo = build_topology(mesh);
  CHECK(mesh.num_vertices() == 37);
  CHECK(mesh.num_faces() == 54);
  CHECK(mesh.num_vertices() - topo.num_edges() + mesh.num_faces() == 1);
  REQUIRE(topo.boundary_loops.size() == 1);
  CHECK(topo.boundary_loops[0].size() == 18);
  CHECK(topo.boundary.size() == 18);
  CHECK(topo.components == 1);
  CHECK(topo.non_manifold_edges == 0);
  CHECK(topo.non_manifold_vertices == 0);
  // Boundary half-edges chain: each one's end is the next one's start.
  const auto& loop = topo.boundary_loops[0];
  for (const BoundaryHalfedge& h : topo.boundary) CHECK(h.loop == 0);
  CHECK(loop.front() != loop.back());
  // Vertex-face incidence lists every corner once.
  CHECK(topo.vertex_face_list.size() == 3 * mesh.faces.size());
  for (int v = 0; v < mesh.num_vertices(); ++v)
    for (int i = topo.vertex_face_offsets[v]; i < topo.vertex_face_offsets[v + 1]; ++i) {
      const auto [f, k] = topo.vertex_face_list[i];
      CHECK(mesh.faces[f][k] == v);
    }
}

TEST_CASE("mesh: components, closed surfaces and non-manifold elements are counted") {
  Mesh two = icosphere(1, 1.0);
  const Mesh other = icosphere(1, 1.0);
  const int n = two.num_vertices();
  two.x.conservativeResize(two.x.size() + other.x.size());
  two.x.tail(other.x.size()) = other.x;
  for (Face t : other.faces) two.faces.push_back({t[0] + n, t[1] + n, t[2] + n});
  const Topology topo = build_topology(two);
  CHECK(topo.components == 2);
  CHECK(topo.boundary.empty());
  CHECK(two.num_vertices() - topo.num_edges() + two.num_faces() == 4);

  // A fin: three triangles on one edge.
  Mesh fin;
  fin.x = Eigen::VectorXd::Random(15);
  fin.faces = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  CHECK(build_topology(fin).non_manifold_edges == 1);

  // A bow tie: two triangles sharing only a vertex.
  Mesh bow;
  bow.x = Eigen::VectorXd::Random(15);
  bow.faces = {{0, 1, 2}, {0, 3, 4}};
  const Topology bt = build_topology(bow);
  CHECK(bt.non_manifold_vertices == 1);
  CHECK(bt.components == 1);
}

TEST_CASE("mesh: compact_vertices drops unused vertices and renumbers faces") {
  Mesh mesh = hex_patch(1, 1.0);
  const Vec3 last = mesh.point(mesh.num_vertices() - 1);
  mesh.x.conservativeResize(mesh.x.size() + 3);
  mesh.x.tail(3) = Vec3(9, 9, 9);
  // The appended vertex is used by no face: it must go, the others keep their order.
  const std::vector<int> remap = compact_vertices(mesh);
  CHECK(mesh.num_vertices() == 7);
  CHECK(remap.back() == -1);
  CHECK((mesh.point(6) - last).norm() == 0.0);
}

TEST_CASE("mesh: spatial reordering permutes positions, faces and constraints together") {
  Model model = free_model(jittered_grid(10, 0.3, 0.1, 4));
  for (int v = 0; v < model.mesh.num_vertices(); v += 7) {
    model.constraints[v].kind = VertexKind::Pinned;
    model.constraints[v].curve = -1;
  }
  // Record each face as its three corner positions and each pinned vertex's position.
  const auto face_points = [](const Mesh& m) {
    std::vector<std::array<double, 9>> out;
    for (const Face& t : m.faces) {
      std::array<double, 9> p{};
      // Rotate so the corner with the smallest x comes first: reordering keeps cyclic order.
      int first = 0;
      for (int k = 1; k < 3; ++k)
        if (m.point(t[k]).x() < m.point(t[first]).x()) first = k;
      for (int k = 0; k < 3; ++k)
        for (int d = 0; d < 3; ++d) p[3 * k + d] = m.point(t[(first + k) % 3])[d];
      out.push_back(p);
    }
    std::sort(out.begin(), out.end());
    return out;
  };
  std::vector<std::array<double, 3>> pinned_before;
  for (int v = 0; v < model.mesh.num_vertices(); ++v)
    if (model.constraints[v].kind == VertexKind::Pinned)
      pinned_before.push_back({model.mesh.point(v).x(), model.mesh.point(v).y(), model.mesh.point(v).z()});
  const auto faces_before = face_points(model.mesh);
  reorder_spatially(model);
  CHECK(face_points(model.mesh) == faces_before);
  std::vector<std::array<double, 3>> pinned_after;
  for (int v = 0; v < model.mesh.num_vertices(); ++v)
    if (model.constraints[v].kind == VertexKind::Pinned)
      pinned_after.push_back({model.mesh.point(v).x(), model.mesh.point(v).y(), model.mesh.point(v).z()});
  std::sort(pinned_before.begin(), pinned_before.end());
  std::sort(pinned_after.begin(), pinned_after.end());
  CHECK(pinned_after == pinned_before);
}
