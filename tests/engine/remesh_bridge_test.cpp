// The bridge cut (remesh/bridge.hpp): a film one row of triangles wide between two distant
// stretches of its boundary is cut across; wide films and disks are never cut.
#include "remesh/bridge.hpp"

#include "plateau/engine/initial.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/engine/solver.hpp"

#include "support/moebius.hpp"
#include "support/solver_cases.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

using namespace plateau::engine;
using namespace plateau::test;
using plateau::engine::remesh::BridgeOptions;
using plateau::engine::remesh::BridgeReport;
using plateau::engine::remesh::cut_thin_bridges;

namespace {

int euler(const Mesh& mesh) {
  return mesh.num_vertices() - build_topology(mesh).num_edges() + mesh.num_faces();
}

// Every edge carries one or two faces, every vertex one fan, one component.
void check_manifold(const Mesh& mesh) {
  const Topology topo = build_topology(mesh);
  CHECK(topo.non_manifold_edges == 0);
  CHECK(topo.non_manifold_vertices == 0);
  CHECK(topo.components == 1);
  for (int e = 0; e < topo.num_edges(); ++e) {
    CHECK(topo.edge_valence(e) >= 1);
    CHECK(topo.edge_valence(e) <= 2);
  }
}

// Whether the faces agree across every two-face edge (they run it in opposite directions).
bool consistently_oriented(const Mesh& mesh) {
  const Topology topo = build_topology(mesh);
  const auto runs = [&](int f, int u, int v) {
    const Face& t = mesh.faces[f];
    for (int k = 0; k < 3; ++k)
      if (t[k] == u && t[(k + 1) % 3] == v) return true;
    return false;
  };
  for (int e = 0; e < topo.num_edges(); ++e) {
    if (topo.edge_valence(e) != 2) continue;
    const int f = topo.edge_face_list[topo.edge_face_offsets[e]];
    const int g = topo.edge_face_list[topo.edge_face_offsets[e] + 1];
    const auto [a, b] = topo.edges[e];
    if (runs(f, a, b) == runs(g, a, b)) return false;
  }
  return true;
}

// A band of rim vertices only (every rung an interior edge between the two rims), about the
// unit circle with half-width 0.3, 24 columns (rungs 0.26 apart along the core). `pinch` 0.9
// narrows the rungs near theta = pi (a rung is 2 w(theta), MoebiusCurve): the one at pi is
// 2 * 0.3 * 0.1 = 0.06 long, its neighbours at pi -+ 2 pi / 24 are
// 2 * 0.3 * (1 - 0.9 * cos^12(pi / 24)) = 0.113 long ((1 - cos s) / 2 = cos^2((pi - s) / 2),
// sharpness 6), the next ones 0.244.
Model rim_band(double pinch) {
  MoebiusCurve c;
  c.pinch = pinch;
  return moebius_band(c, 24, 2, 0.0, 1);
}

}  // namespace

TEST_CASE("bridge: a Moebius band pinched to one short rung is cut there into a disk") {
  using plateau::engine::remesh::BridgeEnds;
  for (const BridgeEnds ends : {BridgeEnds::Contact, BridgeEnds::Held, BridgeEnds::Sliding}) {
    CAPTURE(static_cast<int>(ends));
    Model model = rim_band(0.9);
    const Model before = model;
    REQUIRE(euler(model.mesh) == 0);
    REQUIRE(!is_orientable(model.mesh));
    check_manifold(model.mesh);
    // h = 0.2: rungs below 0.1 are bridges (the one at pi, 0.06); the ends of the rung at pi
    // are half the loop (about 6.3) apart along the boundary, far above 4 h.
    BridgeOptions options;
    options.ends = ends;
    const BridgeReport r = cut_thin_bridges(model, 0.2, options);
    REQUIRE(r.cuts == 1);
    REQUIRE(r.descriptions.size() == 1);
    CHECK(r.descriptions[0].find("bridge cut") != std::string::npos);
    check_manifold(model.mesh);
    CHECK(euler(model.mesh) == 1);
    CHECK(is_orientable(model.mesh));
    // ... and its faces are turned to agree (before the cut they disagree across the seam).
    CHECK_FALSE(consistently_oriented(before.mesh));
    CHECK(consistently_oriented(model.mesh));
    REQUIRE(model.constraints.size() == static_cast<std::size_t>(model.mesh.num_vertices()));
    const Topology topo = build_topology(model.mesh);
    std::vector<std::vector<int>> boundary_neighbours(model.mesh.num_vertices());
    for (int e = 0; e < topo.num_edges(); ++e) {
      if (topo.edge_valence(e) != 1) continue;
      boundary_neighbours[topo.edges[e][0]].push_back(topo.edges[e][1]);
      boundary_neighbours[topo.edges[e][1]].push_back(topo.edges[e][0]);
    }
    int pinned = 0;
    for (int v = 0; v < model.mesh.num_vertices(); ++v) {
      const VertexConstraint& c = model.constraints[v];
      CHECK(c.curve == 0);
      CHECK(boundary_neighbours[v].size() == 2);  // every vertex is on the rim
      const Vec3 p = model.mesh.point(v);
      const double off = (model.curves[0].closest_point(p) - p).norm();
      if (c.kind == VertexKind::OnCurve) {
        CHECK(off < 1e-12);
        continue;
      }
      REQUIRE(c.kind == VertexKind::Pinned);
      ++pinned;
      CHECK(std::abs(std::atan2(p.y(), p.x())) > 3.14);  // at theta = pi
      if (ends == BridgeEnds::Contact) {
        // At the rung's middle, half the 0.06 gap from either stretch, and its boundary runs
        // from one stretch (z > 0 near theta = pi) to the other (z < 0).
        CHECK(off == doctest::Approx(0.03).epsilon(0.02));
        const double z0 = model.mesh.point(boundary_neighbours[v][0]).z();
        const double z1 = model.mesh.point(boundary_neighbours[v][1]).z();
        CHECK(z0 * z1 < 0.0);
      } else {
        CHECK(off < 1e-12);
      }
    }
    if (ends == BridgeEnds::Contact) {
      CHECK(model.mesh.num_vertices() == before.mesh.num_vertices());
      CHECK(model.mesh.num_faces() == before.mesh.num_faces() - 2);
      CHECK(pinned == 2);
    } else {
      CHECK(model.mesh.num_vertices() == before.mesh.num_vertices() + 2);
      CHECK(model.mesh.num_faces() == before.mesh.num_faces());
      CHECK(pinned == (ends == BridgeEnds::Held ? 4 : 0));
      // The two new boundary edges are copies of the 0.06 rung, the only boundary edges whose
      // ends are far apart along the curve.
      int across = 0;
      for (int e = 0; e < topo.num_edges(); ++e) {
        if (topo.edge_valence(e) != 1) continue;
        const auto [a, b] = topo.edges[e];
        double gap = std::abs(model.curves[0].parameter_of(model.mesh.point(a)) -
                              model.curves[0].parameter_of(model.mesh.point(b)));
        gap = std::min(gap, 1.0 - gap);
        if (gap > 0.1) {
          ++across;
          CHECK((model.mesh.point(a) - model.mesh.point(b)).norm() ==
                doctest::Approx(0.06).epsilon(0.02));
        }
      }
      CHECK(across == 2);
    }
    // A second call finds nothing: the neighbouring rungs (0.113) are wider than 0.1, and any
    // rung now has its ends close along the boundary, through the cut.
    Model again = model;
    CHECK(cut_thin_bridges(again, 0.2, options).cuts == 0);
    CHECK(again.mesh.faces == model.mesh.faces);
  }
}

TEST_CASE("bridge: only the narrowest of several short rungs is cut") {
  // h = 0.4: the rungs at pi (0.06) and its two neighbours (0.113) are all below 0.2. After the
  // first cut a neighbour's ends are 2 rung spacings plus a 0.06 edge (about 0.6 < 4 h) apart
  // along the new boundary, so it is no longer a bridge: one cut, not three.
  Model model = rim_band(0.9);
  const BridgeReport r = cut_thin_bridges(model, 0.4);
  CHECK(r.cuts == 1);
  CHECK(euler(model.mesh) == 1);
  check_manifold(model.mesh);
}

TEST_CASE("bridge: a wide band and ends close along the boundary are left alone") {
  Model model = rim_band(0.0);  // every rung 0.6 long
  const Model before = model;
  CHECK(cut_thin_bridges(model, 0.2).cuts == 0);  // bridges below 0.1 only
  CHECK(model.mesh.faces == before.mesh.faces);
  CHECK(model.mesh.x == before.mesh.x);
  // With the gap requirement above half the loop (the rim polygon is shorter than 13, and
  // 40 h = 8 at h = 0.2), even the pinched rung's ends are too close along the boundary.
  Model pinched = rim_band(0.9);
  BridgeOptions far;
  far.min_boundary_gap_edges = 40.0;
  CHECK(cut_thin_bridges(pinched, 0.2, far).cuts == 0);
  // Cable vertices are never cut (a cable's length is held along its chain of vertices).
  Model cabled = rim_band(0.9);
  for (VertexConstraint& c : cabled.constraints) c = {VertexKind::Cable, -1, -1, 0};
  CHECK(cut_thin_bridges(cabled, 0.2).cuts == 0);
  // No edge length: nothing to compare with.
  CHECK(cut_thin_bridges(pinched, 0.0).cuts == 0);
  CHECK(cut_thin_bridges(pinched, std::nan("")).cuts == 0);
}

TEST_CASE("bridge: a thin disk is never cut in two") {
  // A flat strip 10 long and 0.05 wide, one row of 40 quads: every rung (0.05) is narrower than
  // 0.5 h = 0.1 and the middle rungs' ends are about 10 apart along the boundary, but every
  // cut across a disk separates it.
  const int columns = 41;
  Model model;
  model.mesh.x.resize(3 * 2 * columns);
  for (int i = 0; i < columns; ++i) {
    model.mesh.set_point(2 * i, Vec3(0.25 * i, 0.0, 0.0));
    model.mesh.set_point(2 * i + 1, Vec3(0.25 * i, 0.05, 0.0));
  }
  for (int i = 0; i + 1 < columns; ++i) {
    model.mesh.faces.push_back({2 * i, 2 * i + 2, 2 * i + 3});
    model.mesh.faces.push_back({2 * i, 2 * i + 3, 2 * i + 1});
  }
  model.constraints.resize(2 * columns);
  const Model before = model;
  CHECK(cut_thin_bridges(model, 0.2).cuts == 0);
  CHECK(model.mesh.faces == before.mesh.faces);
  CHECK(model.mesh.num_vertices() == before.mesh.num_vertices());
}

TEST_CASE("bridge: a sliver ear on a boundary is not a bridge") {
  // A ribbon 4 long and 1 wide (4 squares, split), and an ear: face (1, 2, 10) on the top edge
  // (1, 2) of the second square, vertex 10 at (0.6, 1.02), so that (1, 2) becomes a rung with
  // a sliver on one side. Across it the film is thin: the boundary edge (2, 10) passes vertex 1
  // at 0.02 * 0.4 / 1.4 = 0.0057 (< 0.5 h = 0.1), and the rung's ends are
  // |1 - 10| + |10 - 2| = 0.4005 + 1.4001 = 1.80 apart along the boundary (> 4 h = 0.8); but
  // that is only 1.8 rung lengths (< 4): an ear, not a bridge.
  Model model;
  model.mesh.x.resize(3 * 11);
  for (int i = 0; i < 5; ++i) {
    model.mesh.set_point(i, Vec3(i, 1.0, 0.0));      // top row 0..4
    model.mesh.set_point(5 + i, Vec3(i, 0.0, 0.0));  // bottom row 5..9
  }
  model.mesh.set_point(10, Vec3(0.6, 1.02, 0.0));
  for (int i = 0; i < 4; ++i) {
    model.mesh.faces.push_back({5 + i, 6 + i, i + 1});
    model.mesh.faces.push_back({5 + i, i + 1, i});
  }
  model.mesh.faces.push_back({1, 2, 10});
  model.constraints.resize(11);
  REQUIRE(euler(model.mesh) == 1);
  check_manifold(model.mesh);
  using plateau::engine::remesh::BridgeEnds;
  for (const BridgeEnds ends : {BridgeEnds::Contact, BridgeEnds::Held, BridgeEnds::Sliding}) {
    CAPTURE(static_cast<int>(ends));
    BridgeOptions options;
    options.ends = ends;
    Model m = model;
    CHECK(cut_thin_bridges(m, 0.2, options).cuts == 0);
    CHECK(m.mesh.faces == model.mesh.faces);
    // With the gap requirement lowered to 1.5 (0.3 and 1.5 rung lengths, both passed) the ear
    // is a candidate, and the cut is still refused: it would cut the ear off (Held, Sliding:
    // a second component) or leave its tip without a face (Contact).
    options.min_boundary_gap_edges = 1.5;
    CHECK(cut_thin_bridges(m, 0.2, options).cuts == 0);
    CHECK(m.mesh.faces == model.mesh.faces);
  }
}

TEST_CASE("bridge: solves of a catenoid and of a disk on a square frame never cut") {
  SUBCASE("catenoid") {
    const Problem problem = catenoid_problem(0.6, 400);
    const SolveResult r = Solver(build_initial_model(problem), problem).run();
    MESSAGE("catenoid: " << r.status.vertices << " vertices, " << r.status.iteration
                         << " iterations, area " << r.status.area);
    CHECK(r.converged());
    CHECK(r.status.vertices > 300);
    for (const SolverEvent& ev : r.events) CHECK(ev.description.find("bridge") == std::string::npos);
    CHECK(euler(r.model.mesh) == 0);
    CHECK(r.status.components == 1);
    CHECK(r.status.orientable);
  }
  SUBCASE("square") {
    Problem problem;
    problem.boundaries = {Curve::polyline(
        {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(1, 1, 0.3), Vec3(0, 1, 0.3)}, true)};
    problem.vertices = 300;
    const SolveResult r = Solver(build_initial_model(problem), problem).run();
    MESSAGE("square: " << r.status.vertices << " vertices, " << r.status.iteration
                       << " iterations, area " << r.status.area);
    CHECK(r.converged());
    CHECK(r.status.vertices > 200);
    for (const SolverEvent& ev : r.events) CHECK(ev.description.find("bridge") == std::string::npos);
    CHECK(euler(r.model.mesh) == 1);
    CHECK(r.status.components == 1);
    // And a direct call that takes every edge shorter than 10 h as a bridge still cuts nothing:
    // the only interior edges between boundary vertices cross the corners (ends 2 edges apart).
    Model m = r.model;
    BridgeOptions wide;
    wide.min_width_edges = 10.0;
    CHECK(cut_thin_bridges(m, 0.05, wide).cuts == 0);
  }
}
