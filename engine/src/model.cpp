#include "plateau/engine/model.hpp"

#include "plateau/engine/errors.hpp"

#include "energy/objective.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <unordered_map>

namespace plateau::engine {

Vec3 Model::loop_anchor(const std::vector<int>& loop) const {
  for (int v : loop) {
    const int c = constraints[v].curve;
    if (c >= 0) return curves[c].anchor();
  }
  Vec3 g = Vec3::Zero();
  for (int v : loop) g += mesh.point(v);
  if (!loop.empty()) g /= static_cast<double>(loop.size());
  // A contact line on a support closes on the support: on a plane the cone then lies in the
  // plane, and the volume is exactly the one between film and plane.
  for (int v : loop) {
    const VertexConstraint& c = constraints[v];
    if (c.kind == VertexKind::OnSurface && c.surface >= 0 && c.surface < static_cast<int>(surfaces.size()))
      return surfaces[c.surface].closest_point(g);
  }
  return g;
}

namespace {

// Spreads the low 21 bits of v so that there are two zero bits between each pair.
std::uint64_t spread_bits(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

}  // namespace

void reorder_spatially(Model& model) {
  Mesh& mesh = model.mesh;
  const int n = mesh.num_vertices();
  if (n == 0) return;
  Vec3 lo = mesh.point(0), hi = lo;
  for (int v = 1; v < n; ++v) {
    lo = lo.cwiseMin(mesh.point(v));
    hi = hi.cwiseMax(mesh.point(v));
  }
  const Vec3 extent = (hi - lo).cwiseMax(Vec3::Constant(1e-300));
  std::vector<std::pair<std::uint64_t, int>> keys(n);
  for (int v = 0; v < n; ++v) {
    const Vec3 u = (mesh.point(v) - lo).cwiseQuotient(extent) * 2097151.0;
    keys[v] = {spread_bits(static_cast<std::uint64_t>(u.x())) |
                   spread_bits(static_cast<std::uint64_t>(u.y())) << 1 |
                   spread_bits(static_cast<std::uint64_t>(u.z())) << 2,
               v};
  }
  std::sort(keys.begin(), keys.end());
  std::vector<int> new_index(n);
  Eigen::VectorXd x(3 * n);
  std::vector<VertexConstraint> constraints(n);
  for (int i = 0; i < n; ++i) {
    const int old = keys[i].second;
    new_index[old] = i;
    x.segment<3>(3 * i) = mesh.x.segment<3>(3 * old);
    if (!model.constraints.empty()) constraints[i] = model.constraints[old];
  }
  mesh.x = std::move(x);
  if (!model.constraints.empty()) model.constraints = std::move(constraints);
  for (Face& t : mesh.faces)
    for (int& v : t) v = new_index[v];
  std::sort(mesh.faces.begin(), mesh.faces.end(), [](const Face& a, const Face& b) {
    return std::min({a[0], a[1], a[2]}) < std::min({b[0], b[1], b[2]});
  });
}

int pin_feature_corners(Model& model) {
  int pinned = 0;
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    VertexConstraint& c = model.constraints[v];
    if (c.kind != VertexKind::OnCurve) continue;
    const Curve& curve = model.curves[c.curve];
    if (curve.feature_at(model.mesh.point(v), 1e-9 * curve.length()) >= 0) {
      c.kind = VertexKind::Pinned;
      ++pinned;
    }
  }
  return pinned;
}

void check_model(const Model& model) {
  const Mesh& mesh = model.mesh;
  const int n = mesh.num_vertices();
  for (int i = 0; i < 3 * n; ++i)
    if (!std::isfinite(mesh.x[i]))
      throw InvalidInput("vertex " + std::to_string(i / 3), "coordinate is not finite");
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Face& t = mesh.faces[f];
    for (int v : t)
      if (v < 0 || v >= n)
        throw InvalidInput("face " + std::to_string(f), "vertex index out of range");
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2])
      throw InvalidInput("face " + std::to_string(f), "repeated vertex");
  }
  if (static_cast<int>(model.constraints.size()) != n)
    throw InvalidInput("constraints", "expected one per vertex");
  for (int v = 0; v < n; ++v) {
    const VertexConstraint& c = model.constraints[v];
    if (c.curve >= static_cast<int>(model.curves.size()) ||
        (c.kind == VertexKind::OnCurve && c.curve < 0))
      throw InvalidInput("vertex " + std::to_string(v), "constraint names no valid curve");
  }
}

std::vector<double> body_volumes(const Model& model) {
  const int k = static_cast<int>(model.bodies.size());
  std::vector<double> volumes(k, 0.0);
  if (k == 0) return volumes;
  if (model.face_bodies.size() != model.mesh.faces.size())
    throw InvalidInput("face_bodies", "expected one entry per face");
  const Mesh& mesh = model.mesh;
  // Each body's faces, oriented outward, form a closed surface except where the body rests on
  // a support: there the open edges of that chain are closed by cones to an anchor on the
  // support. Directed edge counts per body find the chain's open edges.
  std::vector<std::vector<std::array<int, 2>>> open(k);
  std::vector<std::unordered_map<std::uint64_t, int>> directed(k);
  const auto key = [](int a, int b) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) | static_cast<std::uint32_t>(b);
  };
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Face& t = mesh.faces[f];
    const Vec3 a = mesh.point(t[0]), b = mesh.point(t[1]), c = mesh.point(t[2]);
    const double v = a.dot(b.cross(c)) / 6.0;
    const FaceBodies& fb = model.face_bodies[f];
    for (int side = 0; side < 2; ++side) {
      const int body = side == 0 ? fb.inside : fb.outside;
      if (body < 0 || body >= k) continue;
      volumes[body] += side == 0 ? v : -v;
      for (int e = 0; e < 3; ++e) {
        int u = t[e], w = t[(e + 1) % 3];
        if (side == 1) std::swap(u, w);  // the outside body sees the face reversed
        auto it = directed[body].find(key(w, u));
        if (it != directed[body].end()) {
          if (--it->second == 0) directed[body].erase(it);
        } else {
          ++directed[body][key(u, w)];
        }
      }
    }
  }
  for (int body = 0; body < k; ++body) {
    if (directed[body].empty()) continue;
    Vec3 centroid = Vec3::Zero();
    int count = 0;
    for (const auto& [e, c] : directed[body]) {
      centroid += mesh.point(static_cast<int>(e >> 32));
      count += c;
    }
    centroid /= static_cast<double>(std::max(count, 1));
    Vec3 anchor = centroid;
    if (!model.surfaces.empty()) anchor = model.surfaces.front().closest_point(centroid);
    for (const auto& [e, c] : directed[body]) {
      const Vec3 a = mesh.point(static_cast<int>(e >> 32));
      const Vec3 b = mesh.point(static_cast<int>(e & 0xffffffffu));
      // Cone face (anchor, b, a) closes the chain's open edge a -> b.
      volumes[body] += c * anchor.dot(b.cross(a)) / 6.0;
    }
  }
  return volumes;
}

double enclosed_volume(const Model& model) {
  energy::Assembler assembler(model);
  return assembler.evaluate(model.mesh.x, {nullptr, nullptr, nullptr, false}).volume;
}

}  // namespace plateau::engine
