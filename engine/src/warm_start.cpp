#include "plateau/engine/warm_start.hpp"

#include "plateau/engine/errors.hpp"
#include "energy/constraints.hpp"

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <cmath>
#include <string>

namespace plateau::engine {

namespace {

// Moves the vertices not marked `given` by the discrete harmonic extension (uniform edge
// weights) of the shifts of `moved` (given vertices not listed stay put), from model's positions
// into out's. Leaves out as it is if the system cannot be solved.
void follow_harmonically(const Model& model, const std::vector<char>& given,
                         const std::vector<int>& moved, const std::vector<Vec3>& shift, Model& out) {
  const int n = model.mesh.num_vertices();
  std::vector<int> unknown(n, -1);
  int m = 0;
  for (int v = 0; v < n; ++v)
    if (!given[v]) unknown[v] = m++;
  if (m == 0) return;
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
  if (solver.info() != Eigen::Success) return;
  const Eigen::MatrixXd d = solver.solve(rhs);
  if (!d.allFinite()) return;
  for (int v = 0; v < n; ++v)
    if (unknown[v] >= 0) out.mesh.set_point(v, model.mesh.point(v) + Vec3(d.row(unknown[v]).transpose()));
}

}  // namespace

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
  std::vector<char> given(n, 0);
  for (int v = 0; v < n; ++v) {
    const VertexConstraint& c = model.constraints[v];
    given[v] = c.kind == VertexKind::OnSurface || c.curve >= 0;
  }
  follow_harmonically(model, given, moved, shift, out);
  return out;
}

Model with_body_controls(const Model& model, const std::vector<BodyControl>& bodies) {
  if (!model.is_cluster())
    throw InvalidInput("/bodies", "only a bubble cluster has bodies; this film takes \"control\"");
  if (bodies.size() != model.bodies.size())
    throw InvalidInput("/bodies", "expected " + std::to_string(model.bodies.size()) +
                                      " body controls, one per body, got " +
                                      std::to_string(bodies.size()));
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    if (bodies[b].kind == BodyControl::Kind::Pressure)
      throw InvalidInput("/bodies/" + std::to_string(b) + "/pressure",
                         "a bubble under fixed pressure has no stable equilibrium (it inflates or "
                         "collapses without bound): hold its volume instead");
    if (!(bodies[b].value > 0.0) || !std::isfinite(bodies[b].value))
      throw InvalidInput("/bodies/" + std::to_string(b),
                         bodies[b].kind == BodyControl::Kind::Volume ? "expected a positive volume"
                                                                     : "expected a positive pressure");
  }
  Model out = model;
  out.bodies = bodies;
  return out;
}

Model with_cable_lengths(const Model& model, const std::vector<double>& lengths) {
  if (model.cables.empty())
    throw InvalidInput("/cables", "this problem has no cables");
  if (lengths.size() != model.cables.size())
    throw InvalidInput("/cables", "expected " + std::to_string(model.cables.size()) +
                                      " cable lengths, one per cable, got " +
                                      std::to_string(lengths.size()));
  for (std::size_t c = 0; c < lengths.size(); ++c) {
    const Cable& cable = model.cables[c];
    const double chord = (cable.to - cable.from).norm();
    if (!std::isfinite(lengths[c]) || !(lengths[c] > chord))
      throw InvalidInput("/cables/" + std::to_string(c) + "/length",
                         "expected a length greater than the distance between the cable's ends (" +
                             std::to_string(chord) + ")");
  }
  Model out = model;
  for (std::size_t c = 0; c < lengths.size(); ++c) out.cables[c].length = lengths[c];
  const int n = model.mesh.num_vertices();
  // Each cable's vertices keep their place along its chord and scale their offset from it by one
  // factor s, found by bisection, so that the polyline has the new length: the length is convex
  // in s with zero slope at s = 0 (the offsets are normal to the chord), so it grows with s.
  const energy::CableLengths measure(model);
  std::vector<int> moved;
  std::vector<Vec3> shift;
  Eigen::VectorXd x = model.mesh.x, len;
  const auto place = [&](int cable, double s) {
    const Cable& k = model.cables[cable];
    const Vec3 u = (k.to - k.from).normalized();
    for (int v = 0; v < n; ++v) {
      const VertexConstraint& vc = model.constraints[v];
      if (vc.kind != VertexKind::Cable || vc.cable != cable) continue;
      const Vec3 p = model.mesh.point(v);
      const Vec3 q = k.from + (p - k.from).dot(u) * u;
      x.segment<3>(3 * v) = q + s * (p - q);
    }
    measure.evaluate(x, len, nullptr);
    return len[cable];
  };
  for (int c = 0; c < static_cast<int>(lengths.size()); ++c) {
    if (place(c, 1.0) == lengths[c]) continue;
    double lo = 0.0, hi = 1.0;
    if (place(c, 0.0) >= lengths[c]) {
      hi = 0.0;  // the vertices do not sit in order along the chord: the solver's retraction
    } else {   // takes the length from the straight chain
      while (place(c, hi) < lengths[c] && hi < 1e6) hi *= 2.0;
      for (int it = 0; it < 60; ++it) {
        const double mid = 0.5 * (lo + hi);
        (place(c, mid) < lengths[c] ? lo : hi) = mid;
      }
    }
    place(c, hi);
  }
  for (int v = 0; v < n; ++v) {
    if (model.constraints[v].kind != VertexKind::Cable) continue;
    out.mesh.set_point(v, x.segment<3>(3 * v));
    moved.push_back(v);
    shift.push_back(out.mesh.point(v) - model.mesh.point(v));
  }
  // The film follows its cables harmonically; curves, pinned corners and contact lines hold.
  std::vector<char> given(n, 0);
  for (int v = 0; v < n; ++v) {
    const VertexConstraint& vc = model.constraints[v];
    given[v] = vc.kind != VertexKind::Free || vc.curve >= 0;
  }
  follow_harmonically(model, given, moved, shift, out);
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
