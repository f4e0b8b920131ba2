// Mesh surgery for unflippable edges (docs/METHOD.md section 7) on the shared topology fixtures.
#include "remesh/flips.hpp"

#include "plateau/engine/io.hpp"

#include <doctest/doctest.h>

#include <fstream>
#include <map>
#include <sstream>
#include <string>

using namespace plateau::engine;

namespace {

// Reads tests/fixtures/topology/NAME with its "# fixed i j k" line as pinned vertices.
Model load_fixture(const std::string& name) {
  const std::string path = std::string(PLATEAU_FIXTURE_DIR) + "/topology/" + name;
  Model model;
  model.mesh = read_mesh_file(path);
  model.constraints.assign(model.mesh.num_vertices(), {});
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("# fixed", 0) != 0) continue;
    std::istringstream ids(line.substr(7));
    int v;
    while (ids >> v) model.constraints.at(v).kind = VertexKind::Pinned;
  }
  return model;
}

// Every directed half-edge at most once (consistent orientation) and a 2-manifold.
void check_manifold(const Mesh& mesh) {
  const Topology topo = build_topology(mesh);
  CHECK(topo.non_manifold_edges == 0);
  CHECK(topo.non_manifold_vertices == 0);
  std::map<std::pair<int, int>, int> directed;
  for (const Face& t : mesh.faces)
    for (int k = 0; k < 3; ++k) CHECK(++directed[{t[k], t[(k + 1) % 3]}] == 1);
  for (const Face& t : mesh.faces) CHECK((t[0] != t[1] && t[1] != t[2] && t[0] != t[2]));
}

int euler(const Mesh& mesh) {
  return mesh.num_vertices() - build_topology(mesh).num_edges() + mesh.num_faces();
}

}  // namespace

TEST_CASE("surgery: the 3-exposed fixture loses its valence-3 vertex") {
  Model model = load_fixture("fixture_3exposed.obj");
  REQUIRE(model.mesh.num_faces() == 6);
  const Vec3 pinned = model.mesh.point(1);
  const remesh::FlipReport r = remesh::delaunay_flip_pass(model);
  REQUIRE(r.events.size() == 1);
  CHECK(r.events[0].kind == remesh::TopologyEvent::Kind::VertexRemoved);
  CHECK(model.mesh.num_faces() == 4);
  CHECK(model.mesh.num_vertices() == 6);
  CHECK(r.vertices_removed == 1);
  CHECK(model.constraints.size() == 6u);
  check_manifold(model.mesh);
  // The pinned vertices are all still there, unmoved.
  int pinned_count = 0;
  bool found = false;
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    pinned_count += model.constraints[v].kind == VertexKind::Pinned;
    found |= (model.mesh.point(v) - pinned).norm() == 0.0;
  }
  CHECK(pinned_count == 6);
  CHECK(found);
}

TEST_CASE("surgery: the 4-exposed fixture (a flat tetrahedron) is deleted") {
  Model model = load_fixture("fixture_4exposed.obj");
  const remesh::FlipReport r = remesh::delaunay_flip_pass(model);
  REQUIRE(r.events.size() == 1);
  CHECK(r.events[0].kind == remesh::TopologyEvent::Kind::TetrahedronRemoved);
  CHECK(model.mesh.num_faces() == 0);
  CHECK(model.mesh.num_vertices() == 0);
  CHECK(model.constraints.empty());
}

TEST_CASE("surgery: the hourglass is cut at its waist into two cones") {
  Model model = load_fixture("fixture_hourglass.obj");
  const int chi = euler(model.mesh);
  REQUIRE(build_topology(model.mesh).components == 1);
  const remesh::FlipReport r = remesh::delaunay_flip_pass(model);
  int cuts = 0;
  for (const auto& ev : r.events) cuts += ev.kind == remesh::TopologyEvent::Kind::NeckCut;
  CHECK(cuts == 1);
  check_manifold(model.mesh);
  CHECK(build_topology(model.mesh).components == 2);
  CHECK(euler(model.mesh) == chi + 2);
}

TEST_CASE("surgery: the tube just before its first cut is cut by the pass") {
  Model model = load_fixture("fixture_neck_before_cut.obj");
  const int chi = euler(model.mesh);
  const remesh::FlipReport r = remesh::delaunay_flip_pass(model);
  int cuts = 0;
  for (const auto& ev : r.events) cuts += ev.kind == remesh::TopologyEvent::Kind::NeckCut;
  CHECK(cuts >= 1);
  check_manifold(model.mesh);
  CHECK(euler(model.mesh) > chi);
  // Pinned ring vertices are never removed or split.
  int pinned = 0;
  for (const auto& c : model.constraints) pinned += c.kind == VertexKind::Pinned;
  CHECK(pinned == 72);
}
