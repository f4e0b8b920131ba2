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

int third_vertex(const Face& t, int a, int b) {
  for (int v : t)
    if (v != a && v != b) return v;
  return -1;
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

// Once the film is two-sided, turns its faces so that they agree across every two-face edge
// (the doc of Mesh: a sheet's faces are counter-clockwise about its normal), turning the smaller
// share in each component. A component that is still one-sided is left as it is.
void orient_consistently(Mesh& mesh) {
  const Topology topo = build_topology(mesh);
  const int m = mesh.num_faces();
  const auto runs = [&](int f, int u, int v) {
    const Face& t = mesh.faces[f];
    for (int k = 0; k < 3; ++k)
      if (t[k] == u && t[(k + 1) % 3] == v) return true;
    return false;
  };
  std::vector<signed char> flip(m, -1);
  std::vector<int> component, stack;
  for (int start = 0; start < m; ++start) {
    if (flip[start] >= 0) continue;
    component.assign(1, start);
    flip[start] = 0;
    stack.assign(1, start);
    bool consistent = true;
    while (!stack.empty()) {
      const int f = stack.back();
      stack.pop_back();
      const Face& t = mesh.faces[f];
      for (int k = 0; k < 3; ++k) {
        const int u = t[k], v = t[(k + 1) % 3];
        // The other faces of edge (u, v), through u's fan.
        int others = 0, g = -1;
        for (int q = topo.vertex_face_offsets[u]; q < topo.vertex_face_offsets[u + 1]; ++q) {
          const int h = topo.vertex_face_list[q][0];
          if (h != f && has_vertex(mesh.faces[h], v)) {
            ++others;
            g = h;
          }
        }
        if (others != 1) continue;  // boundary, or a border of three or more faces
        const signed char want = static_cast<signed char>(flip[f] ^ (runs(g, u, v) ? 1 : 0));
        if (flip[g] < 0) {
          flip[g] = want;
          component.push_back(g);
          stack.push_back(g);
        } else if (flip[g] != want) {
          consistent = false;
        }
      }
    }
    if (!consistent) continue;  // one-sided: nothing to agree with
    std::size_t turned = 0;
    for (int f : component) turned += flip[f] == 1;
    const signed char which = turned * 2 <= component.size() ? 1 : 0;
    for (int f : component)
      if (flip[f] == which) std::swap(mesh.faces[f][1], mesh.faces[f][2]);
  }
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
bool cut_edge(Model& model, const Topology& topo, int a, int b, BridgeEnds ends) {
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
  const bool contact = ends == BridgeEnds::Contact;
  if (contact) {
    // The rung's faces go: their third vertices must keep faces of their own (no ear is cut off).
    const int o1 = third_vertex(mesh.faces[f1], a, b), o2 = third_vertex(mesh.faces[f2], a, b);
    const auto valence = [&](int v) {
      return topo.vertex_face_offsets[v + 1] - topo.vertex_face_offsets[v];
    };
    if (o1 == o2 || valence(o1) < 2 || valence(o2) < 2) return false;
  }

  Model cut = model;
  const int n = mesh.num_vertices();
  // Contact: side 1 of a and b becomes vertex n, side 2 vertex n + 1, both at the rung's middle.
  // Otherwise a and b keep side 1 and their copies n, n + 1 take side 2.
  cut.mesh.x.conservativeResize(3 * static_cast<Eigen::Index>(n + 2));
  const Vec3 mid = 0.5 * (mesh.point(a) + mesh.point(b));
  cut.mesh.set_point(n, contact ? mid : mesh.point(a));
  cut.mesh.set_point(n + 1, contact ? mid : mesh.point(b));
  cut.constraints.push_back(model.constraints[a]);
  cut.constraints.push_back(model.constraints[contact ? a : b]);
  const auto move = [&](const std::vector<int>& faces, int from, int to) {
    for (int f : faces)
      for (int& v : cut.mesh.faces[f])
        if (v == from) v = to;
  };
  if (contact) {
    move(a1, a, n);
    move(b1, b, n);
    move(a2, a, n + 1);
    move(b2, b, n + 1);
    std::vector<Face> faces;
    faces.reserve(mesh.faces.size() - 2);
    for (int f = 0; f < mesh.num_faces(); ++f)
      if (f != f1 && f != f2) faces.push_back(cut.mesh.faces[f]);
    cut.mesh.faces = std::move(faces);
  } else {
    move(a2, a, n);
    move(b2, b, n + 1);
  }
  if (ends != BridgeEnds::Sliding)
    for (int v : {a, b, n, n + 1})
      if (cut.constraints[v].kind == VertexKind::OnCurve) cut.constraints[v].kind = VertexKind::Pinned;
  const Topology after = build_topology(cut.mesh);
  if (after.components != topo.components || after.non_manifold_edges > topo.non_manifold_edges ||
      after.non_manifold_vertices > topo.non_manifold_vertices)
    return false;
  if (contact) {  // a and b have no faces left
    const std::vector<int> remap = compact_vertices(cut.mesh);
    std::vector<VertexConstraint> constraints(cut.mesh.num_vertices());
    for (std::size_t v = 0; v < remap.size(); ++v)
      if (remap[v] >= 0) constraints[remap[v]] = cut.constraints[v];
    cut.constraints = std::move(constraints);
  }
  orient_consistently(cut.mesh);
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
      // Far apart along the boundary: in edge lengths, and in rung lengths too, so that a sliver
      // ear (a triangle with two boundary edges, its third a long rung) is no bridge.
      const double rung = (mesh.point(a) - mesh.point(b)).norm();
      if (!(gap >= min_gap) || !(gap >= options.min_boundary_gap_edges * rung)) continue;
      candidates.push_back({rung, width, a, b, gap});
    }
    // The shortest rung first: the closest contact of the two stretches (ties by index, so the
    // choice is deterministic).
    std::sort(candidates.begin(), candidates.end(), [](const Candidate& p, const Candidate& q) {
      return std::tie(p.length, p.a, p.b) < std::tie(q.length, q.a, q.b);
    });
    bool cut_one = false;
    for (const Candidate& c : candidates) {
      const int before = model.mesh.num_vertices();
      if (!cut_edge(model, topo, c.a, c.b, options.ends)) continue;
      std::ostringstream os;
      os << "bridge cut: the film was " << c.width << " wide (" << c.width / edge_length
         << " h) between two stretches of its boundary ";
      if (std::isfinite(c.gap))
        os << c.gap << " apart along it";
      else
        os << "on different loops";
      os << "; cut at the rung of length " << c.length << " (" << c.length / edge_length
         << " h) between boundary vertices " << c.a << " and " << c.b << ", " << before << " -> "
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
