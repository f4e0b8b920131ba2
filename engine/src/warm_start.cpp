#include "plateau/engine/warm_start.hpp"

#include "plateau/engine/errors.hpp"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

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

Model with_supports(const Model& model, const std::vector<Surface>& surfaces) {
  if (surfaces.size() != model.surfaces.size())
    throw InvalidInput("/boundaries", "a warm start needs " + std::to_string(model.surfaces.size()) +
                                          " supports, got " + std::to_string(surfaces.size()));
  Model out = model;
  out.surfaces = surfaces;
  const int n = model.mesh.num_vertices();
  std::vector<int> moved;
  std::vector<Vec3> shift;
  for (int v = 0; v < n; ++v) {
    const VertexConstraint& c = model.constraints[v];
    if (c.kind != VertexKind::OnSurface) continue;
    const Vec3 old_p = model.mesh.point(v);
    const Surface& a = model.surfaces[c.surface];
    const Surface& b = surfaces[c.surface];
    const Vec3 new_p = b.closest_point(old_p + (b.point() - a.point()));
    out.mesh.set_point(v, new_p);
    moved.push_back(v);
    shift.push_back(new_p - old_p);
  }
  if (moved.empty()) return out;
  // The other vertices follow by the discrete harmonic extension of the contact lines' shifts
  // (uniform edge weights), with vertices on fixed curves held: between two plates pulled apart
  // that is a uniform stretch, where a blend by distance would crowd the rows at the plates and
  // leave the CVT a long redistribution to do.
  std::vector<int> unknown(n, -1);
  int m = 0;
  for (int v = 0; v < n; ++v) {
    const VertexConstraint& c = model.constraints[v];
    if (c.kind != VertexKind::OnSurface && c.curve < 0) unknown[v] = m++;
  }
  if (m == 0) return out;
  Eigen::VectorXd known = Eigen::VectorXd::Zero(3 * n);
  for (std::size_t i = 0; i < moved.size(); ++i) known.segment<3>(3 * moved[i]) = shift[i];
  std::vector<Eigen::Triplet<double>> entries;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(m, 3);
  std::vector<double> degree(m, 0.0);
  const Topology topo = build_topology(model.mesh);
  for (const auto& e : topo.edges) {
    const int a = e[0], b = e[1];
    for (const auto& [i, j] : {std::make_pair(a, b), std::make_pair(b, a)}) {
      if (unknown[i] < 0) continue;
      degree[unknown[i]] += 1.0;
      if (unknown[j] >= 0)
        entries.emplace_back(unknown[i], unknown[j], -1.0);
      else
        rhs.row(unknown[i]) += known.segment<3>(3 * j).transpose();
    }
  }
  // A hair on the diagonal keeps a piece with no moved vertex (a closed drop) where it is.
  for (int u = 0; u < m; ++u) entries.emplace_back(u, u, degree[u] + 1e-9);
  Eigen::SparseMatrix<double> lap(m, m);
  lap.setFromTriplets(entries.begin(), entries.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(lap);
  if (solver.info() != Eigen::Success) return out;
  const Eigen::MatrixXd d = solver.solve(rhs);
  if (!d.allFinite()) return out;
  for (int v = 0; v < n; ++v)
    if (unknown[v] >= 0) out.mesh.set_point(v, model.mesh.point(v) + Vec3(d.row(unknown[v]).transpose()));
  return out;
}

Surface interpolate_surface(const Surface& a, const Surface& b, double s, const std::string& field) {
  if (a.kind() != b.kind()) throw InvalidInput(field + "/type", "must be the same kind of support");
  const Vec3 p = (1.0 - s) * a.point() + s * b.point();
  const double r = (1.0 - s) * a.radius() + s * b.radius();
  const auto direction = [&](const char* name) {
    const Vec3 d = (1.0 - s) * a.axis() + s * b.axis();
    if (!(d.norm() > 1e-12)) throw InvalidInput(field + "/" + name, "cannot turn a support by 180 degrees");
    return d;
  };
  switch (a.kind()) {
    case Surface::Kind::Plane:
      return Surface::plane(p, direction("normal"));
    case Surface::Kind::Sphere:
      return Surface::sphere(p, r);
    case Surface::Kind::Cylinder:
      break;
  }
  return Surface::cylinder(p, direction("axis"), r);
}

}  // namespace plateau::engine
