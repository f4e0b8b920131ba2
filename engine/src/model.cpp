#include "plateau/engine/model.hpp"

#include "plateau/engine/errors.hpp"

#include "energy/constraints.hpp"
#include "energy/objective.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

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
  if (!model.face_bodies.empty() && model.face_bodies.size() != model.mesh.faces.size())
    throw InvalidInput("face_bodies", "expected one entry per face");
  for (const FaceBodies& fb : model.face_bodies)
    if (fb.inside >= static_cast<int>(model.bodies.size()) ||
        fb.outside >= static_cast<int>(model.bodies.size()))
      throw InvalidInput("face_bodies", "names a body the model does not have");
  if (static_cast<int>(model.constraints.size()) != n)
    throw InvalidInput("constraints", "expected one per vertex");
  for (int v = 0; v < n; ++v) {
    const VertexConstraint& c = model.constraints[v];
    if (c.curve >= static_cast<int>(model.curves.size()) ||
        (c.kind == VertexKind::OnCurve && c.curve < 0))
      throw InvalidInput("vertex " + std::to_string(v), "constraint names no valid curve");
    if (c.kind == VertexKind::OnSurface &&
        (c.surface < 0 || c.surface >= static_cast<int>(model.surfaces.size())))
      throw InvalidInput("vertex " + std::to_string(v), "constraint names no valid support surface");
    if (c.kind == VertexKind::Cable && (c.cable < 0 || c.cable >= static_cast<int>(model.cables.size())))
      throw InvalidInput("vertex " + std::to_string(v), "constraint names no valid cable");
  }
}

std::vector<double> body_volumes(const Model& model) {
  const energy::BodyVolumes volumes(model);
  Eigen::VectorXd v;
  volumes.evaluate(model.mesh.x, v, nullptr);
  return std::vector<double>(v.data(), v.data() + v.size());
}

double enclosed_volume(const Model& model) {
  energy::Assembler assembler(model);
  return assembler.evaluate(model.mesh.x, {nullptr, nullptr, nullptr, false}).volume;
}

}  // namespace plateau::engine
