#include "plateau/engine/warm_start.hpp"

#include "plateau/engine/errors.hpp"

#include <cmath>
#include <string>

namespace plateau::engine {

Model with_boundaries(const Model& model, const std::vector<Curve>& curves) {
  if (curves.size() != model.curves.size())
    throw InvalidInput("/boundaries", "a warm start needs " + std::to_string(model.curves.size()) +
                                          " curves, got " + std::to_string(curves.size()));
  Model out = model;
  out.curves = curves;
  const int n = model.mesh.num_vertices();
  std::vector<int> boundary;
  std::vector<Vec3> shift;
  for (int v = 0; v < n; ++v) {
    const int c = model.constraints[v].curve;
    if (c < 0) continue;
    const Vec3 old_p = model.mesh.point(v);
    const Vec3 new_p = curves[c].point_at(model.curves[c].parameter_of(old_p));
    out.mesh.set_point(v, new_p);
    boundary.push_back(v);
    shift.push_back(new_p - old_p);
  }
  if (boundary.empty()) return out;
  // Interior vertices: inverse-square-distance blend of the boundary displacements. O(N * B),
  // B ~ sqrt(N) boundary vertices; done once per boundary edit, not per iteration.
  for (int v = 0; v < n; ++v) {
    if (model.constraints[v].curve >= 0) continue;
    const Vec3 p = model.mesh.point(v);
    Vec3 acc = Vec3::Zero();
    double wsum = 0.0;
    for (std::size_t i = 0; i < boundary.size(); ++i) {
      const double d2 = (model.mesh.point(boundary[i]) - p).squaredNorm();
      const double w = 1.0 / (d2 * d2 + 1e-300);
      acc += w * shift[i];
      wsum += w;
    }
    out.mesh.set_point(v, p + acc / wsum);
  }
  return out;
}

}  // namespace plateau::engine
