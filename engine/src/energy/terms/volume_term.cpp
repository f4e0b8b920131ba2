#include "energy/terms/volume_term.hpp"

#include <algorithm>

namespace plateau::engine::energy {

void volume_triangle_hessian(const Vec3& a, const Vec3& b, const Vec3& c, double* h) {
  std::fill(h, h + 81, 0.0);
  const std::array<Vec3, 3> p = {a, b, c};
  for (int k = 0; k < 3; ++k) {
    const int l = (k + 1) % 3;  // (a,b), (b,c), (c,a): the third corner's cross matrix
    const Eigen::Matrix3d m = -cross_matrix(p[(k + 2) % 3]) / 6.0;
    add_block(h, k, l, m);
    add_block(h, l, k, m.transpose());
  }
}

VolumeTerm::VolumeTerm(const Model& model) : gather_(model.mesh) {
  const Topology topo = build_topology(model.mesh);
  boundary_ = topo.boundary;
  for (const auto& loop : topo.boundary_loops) anchors_.push_back(model.loop_anchor(loop));
}

double VolumeTerm::value_gradient(const Eigen::VectorXd& x, double weight, Eigen::VectorXd* grad) {
  const bool want = grad != nullptr;
  double vol = gather_.run(x, weight, grad,
                           [want](int, const Vec3& a, const Vec3& b, const Vec3& c, double* out) {
                             const Vec3 bc = b.cross(c);
                             if (want) {
                               const Vec3 ca = c.cross(a), ab = a.cross(b);
                               for (int d = 0; d < 3; ++d) {
                                 out[d] = bc[d] / 6.0;
                                 out[3 + d] = ca[d] / 6.0;
                                 out[6 + d] = ab[d] / 6.0;
                               }
                             }
                             return a.dot(bc) / 6.0;
                           });
  for (const BoundaryHalfedge& e : boundary_) {
    const Vec3& g = anchors_[e.loop];
    const Vec3 p = x.segment<3>(3 * e.from), q = x.segment<3>(3 * e.to);
    vol += g.dot(q.cross(p)) / 6.0;
    if (want) {
      grad->segment<3>(3 * e.to) += (weight / 6.0) * p.cross(g);
      grad->segment<3>(3 * e.from) += (weight / 6.0) * g.cross(q);
    }
  }
  return vol;
}

Stencil VolumeTerm::element(int e) const {
  if (e < gather_.num_faces()) return gather_.faces()[e];
  const BoundaryHalfedge& b = boundary_[e - gather_.num_faces()];
  return {b.to, b.from, -1};
}

void VolumeTerm::element_hessian(const Eigen::VectorXd& x, int e, double weight, HessianKind kind,
                                 double* h) const {
  if (e < gather_.num_faces()) {
    const Face& t = gather_.faces()[e];
    volume_triangle_hessian(x.segment<3>(3 * t[0]), x.segment<3>(3 * t[1]),
                            x.segment<3>(3 * t[2]), h);
  } else {
    // The cone face (g, to, from) with g fixed: only the (to, from) blocks.
    std::fill(h, h + 81, 0.0);
    const Eigen::Matrix3d m = -cross_matrix(anchors_[boundary_[e - gather_.num_faces()].loop]) / 6.0;
    add_block(h, 0, 1, m);
    add_block(h, 1, 0, m.transpose());
  }
  for (int i = 0; i < 81; ++i) h[i] *= weight;
  if (kind == HessianKind::Projected) project_psd(h, 9);
}

}  // namespace plateau::engine::energy
