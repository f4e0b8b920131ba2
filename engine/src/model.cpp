#include "plateau/engine/model.hpp"

#include "plateau/engine/errors.hpp"

#include <cmath>
#include <string>

namespace plateau::engine {

Vec3 Model::loop_anchor(const std::vector<int>& loop) const {
  for (int v : loop) {
    const int c = constraints[v].curve;
    if (c >= 0) return curves[c].anchor();
  }
  Vec3 g = Vec3::Zero();
  for (int v : loop) g += mesh.point(v);
  return loop.empty() ? g : Vec3(g / static_cast<double>(loop.size()));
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

}  // namespace plateau::engine
