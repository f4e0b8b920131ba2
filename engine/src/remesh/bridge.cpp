#include "remesh/bridge.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <tuple>
#include <utility>
#include <vector>

namespace plateau::engine::remesh {
namespace {

// Boundary loops walked over undirected boundary edges: build_topology follows half-edge
// directions, which reverse at a one-sided seam, so it may report one loop of a Moebius band
// in pieces; here a loop is a cycle of boundary edges whatever the faces' orientations.
struct BoundaryWalk {
  std::vector<int> loop;     // per vertex: its loop, or -1 (interior, or not a regular boundary)
  std::vector<double> arc;   // per vertex: arc length from its loop's start
  std::vector<double> length;  // per loop: its length
  std::vector<std::array<int, 2>> next;  // per vertex: its two boundary neighbours
};

BoundaryWalk walk_boundary(const Mesh& mesh, const Topology& topo) {
  const int n = mesh.num_vertices();
  std::vector<std::array<int, 2>> next(n, {-1, -1});
  std::vector<int> count(n, 0);
  for (int e = 0; e < topo.num_edges(); ++e) {
    if (topo.edge_valence(e) != 1) continue;
    const auto [a, b] = topo.edges[e];
    if (count[a] < 2) next[a][count[a]] = b;
    if (count[b] < 2) next[b][count[b]] = a;
    ++count[a];
    ++count[b];
  }
  BoundaryWalk w;
  w.next = next;
  w.loop.assign(n, -1);
  w.arc.assign(n, 0.0);
  for (int start = 0; start < n; ++start) {
    if (count[start] != 2 || w.loop[start] >= 0) continue;
    // Walk until back at the start; a vertex with other than two boundary edges ends the walk
    // and the whole chain stays unassigned (no loop there to measure along).
    std::vector<int> chain = {start};
    std::vector<double> arcs = {0.0};
    int prev = start, cur = next[start][0];
    double s = (mesh.point(start) - mesh.point(cur)).norm();
    bool closed = false;
    while (count[cur] == 2 && w.loop[cur] < 0) {
      if (cur == start) {
        closed = true;
        break;
      }
      chain.push_back(cur);
      arcs.push_back(s);
      const int nxt = next[cur][0] == prev ? next[cur][1] : next[cur][0];
      s += (mesh.point(cur) - mesh.point(nxt)).norm();
      prev = cur;
      cur = nxt;
    }
    if (!closed) {
      for (int v : chain) w.loop[v] = -2;  // visited, not measurable
      continue;
    }
    const int id = static_cast<int>(w.length.size());
    w.length.push_back(s);
    for (std::size_t i = 0; i < chain.size(); ++i) {
      w.loop[chain[i]] = id;
      w.arc[chain[i]] = arcs[i];
    }
  }
  for (int& l : w.loop) l = std::max(l, -1);
  return w;
}

double segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double l2 = ab.squaredNorm();
  const double s = l2 > 0.0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return (p - (a + s * ab)).norm();
}

// How wide the film is across the edge (a, b) between the boundary stretches through a and b:
// the distance from each end to the other's two boundary edges, the smaller. In a single row of
// triangles between two stretches the rungs zigzag, so a rung is longer than the gap (up to
// half an edge more); this is the gap.
double width_across(const Mesh& mesh, const BoundaryWalk& w, int a, int b) {
  double width = std::numeric_limits<double>::infinity();
  for (const auto& [p, q] : {std::pair{a, b}, std::pair{b, a}})
    for (int r : w.next[q])
      width = std::min(width, segment_distance(mesh.point(p), mesh.point(q), mesh.point(r)));
  return width;
}

bool has_vertex(const Face& t, int v) { return t[0] == v || t[1] == v || t[2] == v; }

// The faces of v reached from face `from` by crossing edges (v, w) other than (v, blocked);
// cut_edge checks that the two pieces either side of (v, blocked) partition v's fan.
std::vector<int> fan_piece(const Mesh& mesh, const Topology& topo, int v, int from, int blocked) {
  std::vector<int> faces;
  for (int k = topo.vertex_face_offsets[v]; k < topo.vertex_face_offsets[v + 1]; ++k)
    faces.push_back(topo.vertex_face_list[k][0]);
  std::vector<int> piece = {from};
  for (std::size_t i = 0; i < piece.size(); ++i) {
    const Face& t = mesh.faces[piece[i]];
    for (int w : t) {
      if (w == v || w == blocked) continue;
      for (int g : faces)
        if (has_vertex(mesh.faces[g], w) &&
            std::find(piece.begin(), piece.end(), g) == piece.end())
          piece.push_back(g);
    }
  }
  return piece;
}

struct Candidate {
  double length;
  double width;
  int a, b;
  double gap;  // along the boundary; infinity across loops
};

// Cuts the edge (a, b) on a copy of the mesh; false (model untouched) when the fans of a and b
// do not split into two pieces at the edge or the result is not the same number of components
// with no new non-manifold vertex.
bool cut_edge(Model& model, const Topology& topo, int a, int b, bool hold) {
  const Mesh& mesh = model.mesh;
  std::vector<int> ab;
  for (int k = topo.vertex_face_offsets[a]; k < topo.vertex_face_offsets[a + 1]; ++k) {
    const int f = topo.vertex_face_list[k][0];
    if (has_vertex(mesh.faces[f], b)) ab.push_back(f);
  }
  if (ab.size() != 2) return false;
  const int f1 = ab[0], f2 = ab[1];
  const int fan_a = topo.vertex_face_offsets[a + 1] - topo.vertex_face_offsets[a];
  const int fan_b = topo.vertex_face_offsets[b + 1] - topo.vertex_face_offsets[b];
  const std::vector<int> a1 = fan_piece(mesh, topo, a, f1, b);
  const std::vector<int> a2 = fan_piece(mesh, topo, a, f2, b);
  const std::vector<int> b1 = fan_piece(mesh, topo, b, f1, a);
  const std::vector<int> b2 = fan_piece(mesh, topo, b, f2, a);
  const auto splits = [](const std::vector<int>& p, const std::vector<int>& q, int all, int other) {
    return std::find(p.begin(), p.end(), other) == p.end() &&
           static_cast<int>(p.size() + q.size()) == all;
  };
  if (!splits(a1, a2, fan_a, f2) || !splits(b1, b2, fan_b, f2)) return false;

  Model cut = model;
  const int n = mesh.num_vertices();
  cut.mesh.x.conservativeResize(3 * static_cast<Eigen::Index>(n + 2));
  cut.mesh.set_point(n, mesh.point(a));
  cut.mesh.set_point(n + 1, mesh.point(b));
  cut.constraints.push_back(model.constraints[a]);
  cut.constraints.push_back(model.constraints[b]);
  for (int f : a2)
    for (int& v : cut.mesh.faces[f])
      if (v == a) v = n;
  for (int f : b2)
    for (int& v : cut.mesh.faces[f])
      if (v == b) v = n + 1;
  if (hold)
    for (int v : {a, b, n, n + 1})
      if (cut.constraints[v].kind == VertexKind::OnCurve) cut.constraints[v].kind = VertexKind::Pinned;
  const Topology after = build_topology(cut.mesh);
  if (after.components != topo.components || after.non_manifold_edges > topo.non_manifold_edges ||
      after.non_manifold_vertices > topo.non_manifold_vertices)
    return false;
  model = std::move(cut);
  return true;
}

}  // namespace

BridgeReport cut_thin_bridges(Model& model, double edge_length, const BridgeOptions& options) {
  BridgeReport report;
  if (!(edge_length > 0.0) || !std::isfinite(edge_length)) return report;
  const double max_width = options.min_width_edges * edge_length;
  const double min_gap = options.min_boundary_gap_edges * edge_length;
  while (report.cuts < options.max_cuts) {
    const Mesh& mesh = model.mesh;
    const Topology topo = build_topology(mesh);
    const BoundaryWalk walk = walk_boundary(mesh, topo);
    std::vector<Candidate> candidates;
    for (int e = 0; e < topo.num_edges(); ++e) {
      if (topo.edge_valence(e) != 2) continue;
      const auto [a, b] = topo.edges[e];
      if (walk.loop[a] < 0 || walk.loop[b] < 0) continue;
      if (model.constraints[a].kind == VertexKind::Cable ||
          model.constraints[b].kind == VertexKind::Cable)
        continue;
      const double width = width_across(mesh, walk, a, b);
      if (!(width < max_width)) continue;
      double gap = std::numeric_limits<double>::infinity();
      if (walk.loop[a] == walk.loop[b]) {
        const double d = std::abs(walk.arc[a] - walk.arc[b]);
        gap = std::min(d, walk.length[walk.loop[a]] - d);
      }
      if (!(gap >= min_gap)) continue;
      candidates.push_back({(mesh.point(a) - mesh.point(b)).norm(), width, a, b, gap});
    }
    // The shortest rung first (the new boundary edges are its copies; ties by index, so the
    // choice is deterministic).
    std::sort(candidates.begin(), candidates.end(), [](const Candidate& p, const Candidate& q) {
      return std::tie(p.length, p.a, p.b) < std::tie(q.length, q.a, q.b);
    });
    bool cut_one = false;
    for (const Candidate& c : candidates) {
      const int before = model.mesh.num_vertices();
      if (!cut_edge(model, topo, c.a, c.b, options.hold_ends)) continue;
      std::ostringstream os;
      os << "bridge cut: the film was " << c.width << " wide (" << c.width / edge_length
         << " h) between two stretches of its boundary ";
      if (std::isfinite(c.gap))
        os << c.gap << " apart along it";
      else
        os << "on different loops";
      os << "; cut along the edge of length " << c.length << " (" << c.length / edge_length
         << " h) between boundary vertices " << c.a << " and " << c.b << " split, " << before << " -> "
         << model.mesh.num_vertices() << " vertices";
      report.descriptions.push_back(os.str());
      ++report.cuts;
      cut_one = true;
      break;  // the connectivity changed: look again
    }
    if (!cut_one) break;
  }
  return report;
}

}  // namespace plateau::engine::remesh
