#include "remesh/flips.hpp"

#include <cmath>
#include <unordered_map>
#include <vector>

namespace plateau::engine::remesh {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::uint64_t key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b);
}

double angle_at(const Vec3& apex, const Vec3& p, const Vec3& q) {
  const Vec3 u = p - apex, v = q - apex;
  return std::atan2(u.cross(v).norm(), u.dot(v));
}

struct EdgeFaces {
  int f[2] = {-1, -1};
  int count = 0;
  int flips = 0;
};

// Rotates face t so that it starts with the half-edge a -> b; false if t has no such half-edge.
bool starts_with(Face& t, int a, int b) {
  for (int r = 0; r < 3; ++r) {
    if (t[0] == a && t[1] == b) return true;
    t = {t[1], t[2], t[0]};
  }
  return false;
}

void replace_face(EdgeFaces& e, int from, int to) {
  for (int s = 0; s < 2; ++s)
    if (e.f[s] == from) {
      e.f[s] = to;
      return;
    }
}

}  // namespace

bool violates_delaunay(const Vec3& i, const Vec3& j, const Vec3& k, const Vec3& l,
                       double tolerance) {
  return angle_at(k, i, j) + angle_at(l, i, j) > kPi + tolerance;
}

FlipReport delaunay_flip_pass(Mesh& mesh, const FlipOptions& options) {
  FlipReport report;
  std::unordered_map<std::uint64_t, EdgeFaces> edges;
  edges.reserve(3 * mesh.faces.size());
  for (int f = 0; f < mesh.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) {
      EdgeFaces& e = edges[key(mesh.faces[f][k], mesh.faces[f][(k + 1) % 3])];
      if (e.count < 2) e.f[e.count] = f;
      ++e.count;
    }
  std::vector<std::uint64_t> stack;
  stack.reserve(edges.size());
  for (const auto& [k, e] : edges)
    if (e.count == 2) stack.push_back(k);
  std::vector<std::uint64_t> refused;

  const long long max_flips = 20LL * static_cast<long long>(edges.size()) + 100;
  while (!stack.empty() && report.flips < max_flips) {
    const std::uint64_t ek = stack.back();
    stack.pop_back();
    auto it = edges.find(ek);
    if (it == edges.end() || it->second.count != 2) continue;
    EdgeFaces& e = it->second;
    const int i = static_cast<int>(ek >> 32), j = static_cast<int>(ek & 0xffffffffu);
    const int f0 = e.f[0], f1 = e.f[1];
    Face t0 = mesh.faces[f0], t1 = mesh.faces[f1];
    int a = i, b = j;
    if (!starts_with(t0, a, b)) {
      std::swap(a, b);
      starts_with(t0, a, b);
    }
    // t0 = (a, b, k); t1 holds b -> a when the sheet is oriented, a -> b across a one-sided seam.
    const int k = t0[2];
    int l = -1;
    for (int v : t1)
      if (v != a && v != b) l = v;
    if (l < 0 || k == l) continue;
    if (!violates_delaunay(mesh.point(a), mesh.point(b), mesh.point(k), mesh.point(l),
                           options.angle_tolerance))
      continue;
    if (edges.count(key(k, l)) || e.flips >= options.max_flips_per_edge) {
      ++report.unflippable;
      continue;
    }
    // New faces keep t0's orientation: (k, a, l) and (l, b, k).
    mesh.faces[f0] = {k, a, l};
    mesh.faces[f1] = {l, b, k};
    const int flips_here = e.flips + 1;
    edges.erase(it);
    EdgeFaces ne;
    ne.f[0] = f0;
    ne.f[1] = f1;
    ne.count = 2;
    ne.flips = flips_here;
    edges.emplace(key(k, l), ne);
    replace_face(edges[key(a, l)], f1, f0);  // (a, l) moved from t1 to the new f0
    replace_face(edges[key(b, k)], f0, f1);  // (b, k) moved from t0 to the new f1
    for (const std::uint64_t nk : {key(k, a), key(a, l), key(l, b), key(b, k)}) stack.push_back(nk);
    ++report.flips;
  }
  return report;
}

}  // namespace plateau::engine::remesh
