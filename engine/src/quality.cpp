// Mesh measurements for reports: triangle angles, valences, discrete mean curvature, area.
#include "plateau/engine/quality.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace plateau::engine {
namespace {

// Below this many elements the OpenMP fork/join costs more than the loop.
constexpr int kParallelMin = 20000;

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

// Angle between u and v in radians. atan2(|u x v|, u.v) stays accurate near 0 and pi, where
// acos of the normalised dot product loses half its digits.
double angle_between(const Vec3& u, const Vec3& v) {
  return std::atan2(u.cross(v).norm(), u.dot(v));
}

}  // namespace

AngleStats angle_stats(const Mesh& mesh) {
  const int m = mesh.num_faces();
  AngleStats stats;
  if (m == 0) return stats;
  stats.min_angles_deg.resize(m);
  std::vector<double> max_angles(m);
#pragma omp parallel for schedule(static) if (m >= kParallelMin)
  for (int f = 0; f < m; ++f) {
    const Face& t = mesh.faces[f];
    const Vec3 a = mesh.point(t[0]), b = mesh.point(t[1]), c = mesh.point(t[2]);
    const double alpha = angle_between(b - a, c - a);
    const double beta = angle_between(a - b, c - b);
    const double gamma = angle_between(a - c, b - c);
    stats.min_angles_deg[f] = std::min({alpha, beta, gamma}) * kRadToDeg;
    max_angles[f] = std::max({alpha, beta, gamma}) * kRadToDeg;
  }
  stats.min_angle_deg = *std::min_element(stats.min_angles_deg.begin(), stats.min_angles_deg.end());
  stats.max_angle_deg = *std::max_element(max_angles.begin(), max_angles.end());
  const auto below = std::count_if(stats.min_angles_deg.begin(), stats.min_angles_deg.end(),
                                   [](double a) { return a < 30.0; });
  stats.frac_min_angle_below_30 = static_cast<double>(below) / m;
  return stats;
}

std::map<int, int> valence_histogram(const Mesh& mesh, const Topology& topo) {
  // The number of edges at a vertex equals its face count inside a sheet and exceeds it by one
  // on a boundary, so one count serves both cases of the header's definition.
  std::vector<int> valence(mesh.num_vertices(), 0);
  for (const auto& e : topo.edges) {
    ++valence[e[0]];
    ++valence[e[1]];
  }
  std::map<int, int> histogram;
  for (int v : valence) ++histogram[v];
  return histogram;
}

double vertex_mean_curvature(const Mesh& mesh, int v, const std::array<int, 2>* begin,
                             const std::array<int, 2>* end) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  Vec3 laplace = Vec3::Zero();  // sum over faces of cot(k)(x_i - x_j) + cot(j)(x_i - x_k)
  Vec3 normal = Vec3::Zero();   // sum of 2A n_f
  double area = 0.0;            // mixed Voronoi area (Meyer et al. 2003, figure 4)
  const Vec3 pi = mesh.point(v);
  for (const std::array<int, 2>* c = begin; c != end; ++c) {
    const Face& t = mesh.faces[(*c)[0]];
    const int corner = (*c)[1];
    const Vec3 pj = mesh.point(t[(corner + 1) % 3]);
    const Vec3 pk = mesh.point(t[(corner + 2) % 3]);
    const Vec3 eij = pj - pi, eik = pk - pi, ejk = pk - pj;
    const Vec3 cross = eij.cross(eik);
    const double twice_area = cross.norm();
    if (!(twice_area > 0.0)) return kNaN;
    const double dot_i = eij.dot(eik);
    const double dot_j = -eij.dot(ejk);  // (pi - pj).(pk - pj)
    const double dot_k = eik.dot(ejk);   // (pi - pk).(pj - pk)
    const double cot_j = dot_j / twice_area;
    const double cot_k = dot_k / twice_area;
    laplace -= cot_k * eij + cot_j * eik;
    normal += cross;
    const double face_area = 0.5 * twice_area;
    if (dot_i < 0.0) {
      area += 0.5 * face_area;  // obtuse at v: the Voronoi cell leaves the triangle
    } else if (dot_j < 0.0 || dot_k < 0.0) {
      area += 0.25 * face_area;
    } else {
      area += 0.125 * (eij.squaredNorm() * cot_k + eik.squaredNorm() * cot_j);
    }
  }
  const double normal_length = normal.norm();
  if (begin == end || !(area > 0.0) || !(normal_length > 0.0)) return kNaN;
  // K = laplace / (2A) is the mean curvature normal 2H n; project on the vertex normal.
  return laplace.dot(normal / normal_length) / (4.0 * area);
}

std::vector<double> mean_curvature(const Mesh& mesh, const Topology& topo) {
  const int n = mesh.num_vertices();
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  // The cotangent Laplacian is a one-ring formula for a vertex whose faces close around it;
  // at a boundary or on a Plateau border it measures something else, so those get NaN.
  std::vector<char> excluded(n, 0);
  for (const BoundaryHalfedge& h : topo.boundary) excluded[h.from] = excluded[h.to] = 1;
  for (int e = 0; e < topo.num_edges(); ++e)
    if (topo.edge_valence(e) > 2) excluded[topo.edges[e][0]] = excluded[topo.edges[e][1]] = 1;

  std::vector<double> h(n, kNaN);
  // Per vertex over its own faces: each face's cotangents are computed three times, but no two
  // threads ever write the same entry.
#pragma omp parallel for schedule(static) if (n >= kParallelMin)
  for (int v = 0; v < n; ++v) {
    const int begin = topo.vertex_face_offsets[v], end = topo.vertex_face_offsets[v + 1];
    if (excluded[v] || begin == end) continue;
    h[v] = vertex_mean_curvature(mesh, v, topo.vertex_face_list.data() + begin,
                                 topo.vertex_face_list.data() + end);
  }
  return h;
}

CurvatureStats curvature_stats(const std::vector<double>& h) {
  CurvatureStats stats;
  double sum = 0.0;
  for (double value : h) {
    if (!std::isfinite(value)) continue;
    sum += value;
    ++stats.count;
  }
  if (stats.count == 0) return stats;
  stats.mean = sum / stats.count;
  // Two passes: the one-pass sum of squares cancels badly when the spread is tiny (a CMC
  // surface near convergence), which is exactly when the number matters.
  double squares = 0.0;
  for (double value : h)
    if (std::isfinite(value)) squares += (value - stats.mean) * (value - stats.mean);
  stats.std = std::sqrt(squares / stats.count);
  return stats;
}

double surface_area(const Mesh& mesh) {
  const int m = mesh.num_faces();
  double area = 0.0;
#pragma omp parallel for schedule(static) reduction(+ : area) if (m >= kParallelMin)
  for (int f = 0; f < m; ++f) {
    const Face& t = mesh.faces[f];
    const Vec3 a = mesh.point(t[0]);
    area += 0.5 * (mesh.point(t[1]) - a).cross(mesh.point(t[2]) - a).norm();
  }
  return area;
}

}  // namespace plateau::engine

namespace plateau::engine {

bool is_orientable(const Mesh& mesh) {
  const Topology topo = build_topology(mesh);
  const int m = mesh.num_faces();
  // flip[f]: whether face f must be reversed to agree with its component's first face.
  std::vector<signed char> flip(m, -1);
  std::vector<int> stack;
  // Whether faces f and g traverse their shared edge (a, b) the same way (then they disagree).
  const auto same_direction = [&](int f, int g, int a, int b) {
    const auto runs = [&](int face, int u, int v) {
      const Face& t = mesh.faces[face];
      for (int k = 0; k < 3; ++k)
        if (t[k] == u && t[(k + 1) % 3] == v) return true;
      return false;
    };
    return runs(f, a, b) == runs(g, a, b);
  };
  std::vector<std::vector<int>> face_edges(m);
  for (int e = 0; e < topo.num_edges(); ++e)
    if (topo.edge_valence(e) == 2)
      for (int k = topo.edge_face_offsets[e]; k < topo.edge_face_offsets[e + 1]; ++k)
        face_edges[topo.edge_face_list[k]].push_back(e);
  for (int start = 0; start < m; ++start) {
    if (flip[start] >= 0) continue;
    flip[start] = 0;
    stack.push_back(start);
    while (!stack.empty()) {
      const int f = stack.back();
      stack.pop_back();
      for (int e : face_edges[f]) {
        const int o = topo.edge_face_offsets[e];
        const int g = topo.edge_face_list[o] == f ? topo.edge_face_list[o + 1] : topo.edge_face_list[o];
        const int a = topo.edges[e][0], b = topo.edges[e][1];
        const signed char want = static_cast<signed char>(flip[f] ^ (same_direction(f, g, a, b) ? 1 : 0));
        if (flip[g] < 0) {
          flip[g] = want;
          stack.push_back(g);
        } else if (flip[g] != want) {
          return false;
        }
      }
    }
  }
  return true;
}

}  // namespace plateau::engine
