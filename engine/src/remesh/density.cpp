#include "remesh/density.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/quality.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <string>
#include <tuple>
#include <unordered_map>
#include <utility>
#include <vector>

namespace plateau::engine::remesh {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::uint64_t edge_key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b);
}

// 1 for an equilateral triangle, 0 for a degenerate one; scale-free, so one threshold serves
// every mesh size.
double face_quality(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double s = (b - a).squaredNorm() + (c - b).squaredNorm() + (a - c).squaredNorm();
  if (!(s > 0.0)) return 0.0;
  return 2.0 * std::sqrt(3.0) * (b - a).cross(c - a).norm() / s;
}

// Faces of one undirected edge. Per-face orientation is never consulted, so a one-sided sheet
// (a Moebius seam) is edited like any other. An edge that ever had more than two faces is
// frozen: its face slots are not tracked and it is never split, nor are its ends collapsed.
struct EdgeRecord {
  int f[2] = {-1, -1};
  int count = 0;
  bool frozen = false;
};

struct Limits {
  DensityOptions::EdgeSet edges = DensityOptions::EdgeSet::All;
  int boundary_curve = -1;
  int boundary_surface = -1;
  double split_length = 0.0;
  double collapse_length = 0.0;
  double cos_max_turn = 0.0;
  double min_quality = 0.0;
  bool split_pinned = false;
};

struct Fan {
  bool regular = false;  // one fan of faces, every edge with one or two faces
  bool boundary = false;
};

// The mesh as an editable face soup with edge -> faces and vertex -> faces incidence, so each
// split or collapse costs O(valence) hash look-ups instead of a topology rebuild.
class DensityEditor {
 public:
  DensityEditor(const Model& model, const Limits& limits)
      : limits_(limits), curves_(model.curves), surfaces_(model.surfaces), constraints_(model.constraints) {
    const Mesh& mesh = model.mesh;
    const int n = mesh.num_vertices();
    points_.resize(n);
    for (int v = 0; v < n; ++v) points_[v] = mesh.point(v);
    vertex_faces_.resize(n);
    edges_.reserve(3 * mesh.faces.size() / 2 + 16);
    faces_.reserve(mesh.faces.size() + mesh.faces.size() / 4);
    for (const Face& t : mesh.faces) {
      faces_.push_back(t);
      alive_.push_back(1);
      attach(static_cast<int>(faces_.size()) - 1);
    }
  }

  int split_long_edges(int budget) {
    std::vector<std::tuple<double, int, int>> candidates;
    for (const auto& [key, e] : edges_) {
      if (e.frozen || e.count > 2) continue;
      const int a = static_cast<int>(key >> 32), b = static_cast<int>(key & 0xffffffffu);
      if (!selected(e, a, b)) continue;
      const double len = (points_[a] - points_[b]).norm();
      if (len > limits_.split_length) candidates.emplace_back(len, a, b);
    }
    // Longest first, ties by index, so a call is deterministic whatever the hash order.
    std::sort(candidates.begin(), candidates.end(), [](const auto& p, const auto& q) {
      if (std::get<0>(p) != std::get<0>(q)) return std::get<0>(p) > std::get<0>(q);
      return std::make_pair(std::get<1>(p), std::get<2>(p)) <
             std::make_pair(std::get<1>(q), std::get<2>(q));
    });
    int splits = 0;
    for (const auto& [len, a, b] : candidates) {
      if (splits >= budget) break;
      if (split_edge(a, b)) ++splits;
    }
    return splits;
  }

  int collapse_short_edges(int budget) {
    std::vector<std::tuple<double, int, int>> candidates;
    for (const auto& [key, e] : edges_) {
      if (e.frozen || e.count > 2) continue;
      const int a = static_cast<int>(key >> 32), b = static_cast<int>(key & 0xffffffffu);
      if (!selected(e, a, b)) continue;
      const double len = (points_[a] - points_[b]).norm();
      if (len < limits_.collapse_length) candidates.emplace_back(len, a, b);
    }
    std::sort(candidates.begin(), candidates.end());
    int collapses = 0;
    for (const auto& [len, a, b] : candidates) {
      if (collapses >= budget) break;
      // Earlier collapses may have removed the edge or moved its ends apart.
      if (edges_.find(edge_key(a, b)) == edges_.end()) continue;
      if ((points_[a] - points_[b]).norm() >= limits_.collapse_length) continue;
      if (collapse_edge(a, b) || collapse_edge(b, a)) ++collapses;
    }
    return collapses;
  }

  // Writes faces, positions and constraints back, dropping removed faces and faceless vertices.
  void write_back(Model& model) const {
    Mesh& mesh = model.mesh;
    mesh.faces.clear();
    for (std::size_t f = 0; f < faces_.size(); ++f)
      if (alive_[f]) mesh.faces.push_back(faces_[f]);
    const int n = static_cast<int>(points_.size());
    mesh.x.resize(3 * static_cast<Eigen::Index>(n));
    for (int v = 0; v < n; ++v) mesh.set_point(v, points_[v]);
    const std::vector<int> remap = compact_vertices(mesh);
    std::vector<VertexConstraint> constraints(mesh.num_vertices());
    for (int v = 0; v < n; ++v)
      if (remap[v] >= 0) constraints[remap[v]] = constraints_[v];
    model.constraints = std::move(constraints);
  }

 private:
  // The edge set the options allow (DensityOptions::edges, boundary_curve).
  bool selected(const EdgeRecord& e, int a, int b) const {
    using EdgeSet = DensityOptions::EdgeSet;
    if (limits_.edges == EdgeSet::Interior) return e.count == 2;
    if (limits_.edges == EdgeSet::Boundary) {
      if (e.count != 1) return false;
      if (limits_.boundary_surface >= 0)
        return constraints_[a].kind == VertexKind::OnSurface &&
               constraints_[b].kind == VertexKind::OnSurface &&
               constraints_[a].surface == limits_.boundary_surface &&
               constraints_[b].surface == limits_.boundary_surface;
      return limits_.boundary_curve < 0 || (constraints_[a].curve == limits_.boundary_curve &&
                                            constraints_[b].curve == limits_.boundary_curve);
    }
    return true;
  }

  void attach(int f) {
    const Face& t = faces_[f];
    for (int k = 0; k < 3; ++k) {
      EdgeRecord& e = edges_[edge_key(t[k], t[(k + 1) % 3])];
      if (!e.frozen && e.count < 2)
        e.f[e.count] = f;
      else
        e.frozen = true;
      ++e.count;
      vertex_faces_[t[k]].push_back(f);
    }
  }

  void detach(int f) {
    const Face& t = faces_[f];
    for (int k = 0; k < 3; ++k) {
      const auto it = edges_.find(edge_key(t[k], t[(k + 1) % 3]));
      EdgeRecord& e = it->second;
      if (!e.frozen) {
        if (e.f[0] == f) e.f[0] = e.f[1];
        e.f[1] = -1;
      }
      if (--e.count == 0) edges_.erase(it);
      std::vector<int>& vf = vertex_faces_[t[k]];
      vf.erase(std::find(vf.begin(), vf.end(), f));
    }
  }

  int add_vertex(const Vec3& p, const VertexConstraint& c) {
    points_.push_back(p);
    constraints_.push_back(c);
    vertex_faces_.emplace_back();
    return static_cast<int>(points_.size()) - 1;
  }

  const EdgeRecord* edge(int a, int b) const {
    const auto it = edges_.find(edge_key(a, b));
    return it == edges_.end() ? nullptr : &it->second;
  }

  // Walks the faces around v across its edges; a bow-tie (two fans) or an edge with more than
  // two faces makes v irregular, and collapses never touch such a vertex.
  Fan fan(int v) const {
    Fan result;
    const std::vector<int>& faces = vertex_faces_[v];
    if (faces.empty()) return result;
    int boundary_edges = 0;
    for (int f : faces) {
      const Face& t = faces_[f];
      for (int k = 0; k < 3; ++k) {
        if (t[k] == v) continue;
        const EdgeRecord* e = edge(v, t[k]);
        if (e->frozen || e->count > 2) return result;
        boundary_edges += e->count == 1;
      }
    }
    if (boundary_edges != 0 && boundary_edges != 2) return result;
    std::vector<int> visited = {faces[0]};
    for (std::size_t i = 0; i < visited.size(); ++i) {
      const Face& t = faces_[visited[i]];
      for (int k = 0; k < 3; ++k) {
        if (t[k] == v) continue;
        const EdgeRecord* e = edge(v, t[k]);
        for (int s = 0; s < e->count; ++s)
          if (std::find(visited.begin(), visited.end(), e->f[s]) == visited.end())
            visited.push_back(e->f[s]);
      }
    }
    result.regular = visited.size() == faces.size();
    result.boundary = boundary_edges == 2;
    return result;
  }

  std::vector<int> neighbours(int v) const {
    std::vector<int> out;
    for (int f : vertex_faces_[v])
      for (int w : faces_[f])
        if (w != v) out.push_back(w);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  }

  static int third_vertex(const Face& t, int a, int b) {
    for (int w : t)
      if (w != a && w != b) return w;
    return -1;
  }

  // A created face is acceptable when it keeps the side of the face it replaces (within the
  // turn limit) and is not a sliver.
  bool acceptable(const Vec3& old_normal, const Vec3& a, const Vec3& b, const Vec3& c) const {
    const Vec3 n = (b - a).cross(c - a);
    const double scale = old_normal.norm() * n.norm();
    if (!(scale > 0.0) || old_normal.dot(n) < limits_.cos_max_turn * scale) return false;
    return face_quality(a, b, c) >= limits_.min_quality;
  }

  // Where a boundary edge is split and what the new vertex may do; false leaves the edge alone.
  bool boundary_split_point(int a, int b, Vec3& p, VertexConstraint& c) const {
    const VertexConstraint& ca = constraints_[a];
    const VertexConstraint& cb = constraints_[b];
    const Vec3 mid = 0.5 * (points_[a] + points_[b]);
    if (ca.kind == VertexKind::Free && cb.kind == VertexKind::Free) {
      p = mid;
      c = {};
      return true;
    }
    // Between a free and a constrained vertex, or two curves, nothing says where the boundary
    // runs.
    if (ca.kind == VertexKind::Free || cb.kind == VertexKind::Free) return false;
    // A contact line on a support: the midpoint projected onto the support.
    if (ca.kind == VertexKind::OnSurface || cb.kind == VertexKind::OnSurface) {
      if (ca.kind != cb.kind || ca.surface != cb.surface) return false;
      p = surfaces_[ca.surface].closest_point(mid);
      c = ca;
      return true;
    }
    // A cable runs straight between its vertices (and its pinned ends).
    if (ca.kind == VertexKind::Cable || cb.kind == VertexKind::Cable) {
      const VertexConstraint& cc = ca.kind == VertexKind::Cable ? ca : cb;
      const VertexConstraint& other = ca.kind == VertexKind::Cable ? cb : ca;
      if (!(other.kind == VertexKind::Pinned ||
            (other.kind == VertexKind::Cable && other.cable == cc.cable)))
        return false;
      p = mid;
      c = cc;
      return true;
    }
    if (ca.curve != cb.curve) return false;
    const bool pinned = ca.kind == VertexKind::Pinned && cb.kind == VertexKind::Pinned;
    if (pinned && !limits_.split_pinned) return false;
    c.kind = pinned ? VertexKind::Pinned : VertexKind::OnCurve;
    c.curve = ca.curve;
    if (ca.curve < 0) {  // pinned without a curve: the straight edge is all we know
      p = mid;
      return true;
    }
    // The shorter arc is the edge's own unless the loop has very few, uneven vertices; the
    // edge's arc is the one whose middle lies near the chord's middle, which settles both the
    // wrap at s = 0 and that case.
    p = curve_midpoint(ca.curve, a, b);
    return true;
  }

  bool split_edge(int a, int b) {
    const EdgeRecord* found = edge(a, b);
    if (found == nullptr || found->frozen || found->count < 1 || found->count > 2) return false;
    const EdgeRecord e = *found;
    Vec3 p = 0.5 * (points_[a] + points_[b]);
    VertexConstraint c;
    if (e.count == 1 && !boundary_split_point(a, b, p, c)) return false;
    // An interior edge between two boundary vertices (a sliver along a straight side) would put a
    // free vertex on, or outside, the boundary.
    if (e.count == 2 && constraints_[a].kind != VertexKind::Free &&
        constraints_[b].kind != VertexKind::Free)
      return false;
    // Each face (x, y, o) with x -> y along the edge becomes (x, m, o) and (m, y, o): both keep
    // the face's own orientation.
    struct Half {
      int f, x, y, o;
    };
    Half halves[2];
    for (int s = 0; s < e.count; ++s) {
      const Face& t = faces_[e.f[s]];
      int k = 0;
      while (!((t[k] == a || t[k] == b) && (t[(k + 1) % 3] == a || t[(k + 1) % 3] == b))) ++k;
      halves[s] = {e.f[s], t[k], t[(k + 1) % 3], t[(k + 2) % 3]};
      // A midpoint halves the face and cannot fold it; a point on a curve can.
      if (e.count == 1 && c.kind != VertexKind::Free) {
        const Vec3& px = points_[halves[s].x];
        const Vec3& py = points_[halves[s].y];
        const Vec3& po = points_[halves[s].o];
        const Vec3 old_normal = (py - px).cross(po - px);
        if (!acceptable(old_normal, px, p, po) || !acceptable(old_normal, p, py, po)) return false;
      }
    }
    const int m = add_vertex(p, c);
    for (int s = 0; s < e.count; ++s) {
      const Half& h = halves[s];
      detach(h.f);
      faces_[h.f] = {h.x, m, h.o};
      attach(h.f);
      faces_.push_back({m, h.y, h.o});
      alive_.push_back(1);
      attach(static_cast<int>(faces_.size()) - 1);
    }
    return true;
  }

  // Whether u may disappear into v. The boundary polygon only loses vertices along its own
  // edges, and only between vertices that run along the same curve (or are both free).
  bool may_remove(int u, int v, bool u_boundary, bool boundary_edge) const {
    const VertexConstraint& cu = constraints_[u];
    const VertexConstraint& cv = constraints_[v];
    if (cu.kind == VertexKind::Pinned) return false;
    // Through an interior edge a boundary vertex would pull the boundary inward, or, when v is
    // on the boundary too, pinch the surface into a non-manifold vertex.
    if (u_boundary && !boundary_edge) return false;
    if (cu.kind == VertexKind::Free) return !u_boundary || cv.kind == VertexKind::Free;
    if (cu.kind == VertexKind::OnSurface)
      return cv.kind == VertexKind::OnSurface && cv.surface == cu.surface;
    if (cu.kind == VertexKind::Cable)
      return (cv.kind == VertexKind::Cable && cv.cable == cu.cable) || cv.kind == VertexKind::Pinned;
    return cv.kind != VertexKind::Free && cv.kind != VertexKind::OnSurface &&
           cv.kind != VertexKind::Cable && cv.curve == cu.curve;
  }

  // Where u and v meet when the collapse may move v: halfway between two Free vertices on the
  // same side of the boundary, and halfway along the curve, support or cable that two sliding
  // boundary vertices share (a boundary edge). Otherwise v stays (false). Keeping v in place on
  // a boundary doubles the boundary edge there, which the split-length check then refuses
  // whenever the boundary spacing is above 2/3 of the split length: a boundary row denser than
  // the film (a ring under a cap that inflates, a contact line that shrinks) could never shed
  // vertices, and its triangles stayed flat (smallest angles near 30 deg).
  bool meeting_point(int u, int v, bool u_boundary, bool v_boundary, bool boundary_edge,
                     Vec3& p) const {
    const VertexConstraint& cu = constraints_[u];
    const VertexConstraint& cv = constraints_[v];
    const Vec3 mid = 0.5 * (points_[u] + points_[v]);
    if (cu.kind == VertexKind::Free && cv.kind == VertexKind::Free) {
      if (u_boundary != v_boundary) return false;
      p = mid;
      return true;
    }
    if (!boundary_edge || cu.kind != cv.kind) return false;
    switch (cu.kind) {
      case VertexKind::OnSurface:
        if (cu.surface != cv.surface) return false;
        p = surfaces_[cu.surface].closest_point(mid);
        return true;
      case VertexKind::Cable:
        if (cu.cable != cv.cable) return false;
        p = mid;
        return true;
      case VertexKind::OnCurve:
        if (cu.curve != cv.curve || cu.curve < 0) return false;
        p = curve_midpoint(cu.curve, u, v);
        return true;
      default:
        return false;
    }
  }

  // The point of curve c halfway in arc length between vertices a and b on it, on the arc whose
  // middle lies nearer the chord's middle (the edge's own arc, also across the wrap at s = 0).
  Vec3 curve_midpoint(int c, int a, int b) const {
    const Curve& curve = curves_[c];
    const Vec3 mid = 0.5 * (points_[a] + points_[b]);
    const double sa = curve.parameter_of(points_[a]);
    double gap = curve.parameter_of(points_[b]) - sa;
    gap -= std::round(gap);  // shorter way round, in [-1/2, 1/2]
    const Vec3 p0 = curve.point_at(sa + 0.5 * gap);
    const Vec3 p1 = curve.point_at(sa + 0.5 * gap + 0.5);
    return (p0 - mid).squaredNorm() <= (p1 - mid).squaredNorm() ? p0 : p1;
  }

  bool collapse_edge(int u, int v) {
    const EdgeRecord* found = edge(u, v);
    if (found == nullptr || found->frozen || found->count < 1 || found->count > 2) return false;
    const EdgeRecord e = *found;
    const bool boundary_edge = e.count == 1;
    const Fan fu = fan(u), fv = fan(v);
    if (!fu.regular || !fv.regular) return false;
    if (!may_remove(u, v, fu.boundary, boundary_edge)) return false;

    // Link condition: u and v share exactly the vertices opposite their edge.
    std::vector<int> opposite;
    for (int s = 0; s < e.count; ++s) opposite.push_back(third_vertex(faces_[e.f[s]], u, v));
    std::sort(opposite.begin(), opposite.end());
    if (std::unique(opposite.begin(), opposite.end()) != opposite.end()) return false;
    const std::vector<int> nu = neighbours(u), nv = neighbours(v);
    std::vector<int> common;
    std::set_intersection(nu.begin(), nu.end(), nv.begin(), nv.end(), std::back_inserter(common));
    if (common != opposite) return false;
    // A boundary loop of three (a lone triangle) would close up and change the topology.
    if (boundary_edge) {
      const EdgeRecord* uo = edge(u, opposite[0]);
      const EdgeRecord* vo = edge(v, opposite[0]);
      if (uo->count == 1 && vo->count == 1) return false;
    }

    Vec3 p = points_[v];
    const bool midpoint = meeting_point(u, v, fu.boundary, fv.boundary, boundary_edge, p);

    // Every face that survives with a moved corner: u's (u becomes v at p), and v's when v moves.
    const auto faces_ok = [&](int moved) {
      for (int f : vertex_faces_[moved]) {
        const Face& t = faces_[f];
        if (std::find(t.begin(), t.end(), moved == u ? v : u) != t.end()) continue;
        Vec3 q[3];
        for (int k = 0; k < 3; ++k) q[k] = t[k] == moved ? p : points_[t[k]];
        const Vec3 old_normal =
            (points_[t[1]] - points_[t[0]]).cross(points_[t[2]] - points_[t[0]]);
        if (!acceptable(old_normal, q[0], q[1], q[2])) return false;
      }
      return true;
    };
    if (!faces_ok(u) || (midpoint && !faces_ok(v))) return false;
    // No new edge above the split length, so a collapse is never undone by the next split.
    const double max_sq = limits_.split_length * limits_.split_length;
    for (int w : nu)
      if (w != v && (points_[w] - p).squaredNorm() > max_sq) return false;
    if (midpoint)
      for (int w : nv)
        if (w != u && (points_[w] - p).squaredNorm() > max_sq) return false;
    // A face of u that v already has (a tetrahedron's last collapse) would be doubled.
    for (int f : vertex_faces_[u]) {
      const Face& t = faces_[f];
      if (std::find(t.begin(), t.end(), v) != t.end()) continue;
      int w[2], k = 0;
      for (int x : t)
        if (x != u) w[k++] = x;
      for (int g : vertex_faces_[v]) {
        const Face& s = faces_[g];
        if (std::find(s.begin(), s.end(), w[0]) != s.end() &&
            std::find(s.begin(), s.end(), w[1]) != s.end())
          return false;
      }
    }

    for (int s = 0; s < e.count; ++s) {
      detach(e.f[s]);
      alive_[e.f[s]] = 0;
    }
    const std::vector<int> moved = vertex_faces_[u];
    for (int f : moved) {
      detach(f);
      for (int& x : faces_[f])
        if (x == u) x = v;
      attach(f);
    }
    points_[v] = p;
    return true;
  }

  Limits limits_;
  const std::vector<Curve>& curves_;
  std::vector<Vec3> points_;
  std::vector<Surface> surfaces_;
  std::vector<VertexConstraint> constraints_;
  std::vector<Face> faces_;
  std::vector<char> alive_;
  std::vector<std::vector<int>> vertex_faces_;
  std::unordered_map<std::uint64_t, EdgeRecord> edges_;
};

void check_options(const DensityOptions& o) {
  if (!(o.split_ratio > o.collapse_ratio) || !(o.collapse_ratio > 0.0) ||
      !std::isfinite(o.split_ratio))
    throw InvalidInput("split_ratio", "expected split_ratio > collapse_ratio > 0");
  if (!(o.max_change_fraction > 0.0))
    throw InvalidInput("max_change_fraction", "expected > 0");
  if (!(o.max_normal_turn_degrees > 0.0) || !(o.max_normal_turn_degrees <= 180.0))
    throw InvalidInput("max_normal_turn_degrees", "expected in (0, 180]");
  if (!(o.min_face_quality >= 0.0) || !(o.min_face_quality < 1.0))
    throw InvalidInput("min_face_quality", "expected in [0, 1)");
  if (!(o.target_edge_length >= 0.0) || !std::isfinite(o.target_edge_length))
    throw InvalidInput("target_edge_length", "expected a finite length >= 0");
  if (o.target_edge_length == 0.0 && o.target_vertex_count <= 0)
    throw InvalidInput("target_edge_length", "expected > 0, or target_vertex_count > 0");
}

}  // namespace

double target_edge_length_for_count(const Mesh& mesh, int vertices) {
  if (vertices <= 0) throw InvalidInput("vertices", "expected > 0");
  const double area = surface_area(mesh);
  if (!(area > 0.0) || !std::isfinite(area))
    throw InvalidInput("mesh", "area must be positive to derive an edge length");
  // N vertices make about 2N faces; an equilateral face of edge h has area sqrt(3) h^2 / 4.
  return std::sqrt(2.0 * area / (std::sqrt(3.0) * vertices));
}

DensityReport adjust_density(Model& model, const DensityOptions& options) {
  check_options(options);
  check_model(model);
  DensityReport report;
  report.vertices_before = report.vertices_after = model.mesh.num_vertices();
  const double h = options.target_edge_length > 0.0
                       ? options.target_edge_length
                       : target_edge_length_for_count(model.mesh, options.target_vertex_count);
  report.target_edge_length = h;
  if (model.mesh.faces.empty()) return report;

  Limits limits;
  limits.split_length = options.split_ratio * h;
  limits.collapse_length = options.collapse_ratio * h;
  limits.cos_max_turn = std::cos(options.max_normal_turn_degrees * kPi / 180.0);
  limits.min_quality = options.min_face_quality;
  limits.split_pinned = options.split_pinned_boundary;
  limits.edges = options.edges;
  limits.boundary_curve = options.boundary_curve;
  limits.boundary_surface = options.boundary_surface;
  const double allowed = std::floor(options.max_change_fraction * report.vertices_before);
  const int budget = static_cast<int>(std::clamp(allowed, 1.0, 1e9));

  DensityEditor editor(model, limits);
  // Splits first: collapses then see the refined mesh, and their edge-length check keeps them
  // from undoing a split. One budget for both, so a call never changes more than its share.
  report.splits = options.splits ? editor.split_long_edges(budget) : 0;
  report.collapses = options.collapses ? editor.collapse_short_edges(budget - report.splits) : 0;
  // A call that changes nothing leaves the model bit for bit as it was (the solver may keep its
  // state); otherwise everything is renumbered.
  if (report.splits + report.collapses > 0) editor.write_back(model);
  report.vertices_after = model.mesh.num_vertices();
  return report;
}

}  // namespace plateau::engine::remesh
