#include "energy/terms/body_volume_term.hpp"

#include "energy/terms/volume_term.hpp"
#include "plateau/engine/errors.hpp"

#include <algorithm>

namespace plateau::engine::energy {

BodyVolumeTerm::BodyVolumeTerm(const Model& model, int body)
    : n_(model.mesh.num_vertices()), body_(body) {
  if (body < 0 || body >= static_cast<int>(model.bodies.size()))
    throw InvalidInput("body", "is not a body of the model");
  const BodyVolumes all(model);
  for (const BodyVolumes::Side& s : all.sides()) {
    if (s.body != body) continue;
    Face t = all.faces()[s.face];
    // sign * a.(b x c) = a.(c x b): a reversed face carries the sign.
    if (s.sign < 0.0) std::swap(t[1], t[2]);
    faces_.push_back(t);
  }
  for (const BodyVolumes::OpenEdge& e : all.open_edges())
    if (e.body == body) open_.push_back(e);
  anchor_ = all.anchor(body);
}

double BodyVolumeTerm::value_gradient(const Eigen::VectorXd& x, double weight,
                                      Eigen::VectorXd* grad) {
  double vol = 0.0;
  for (const Face& t : faces_) {
    const Vec3 a = x.segment<3>(3 * t[0]), b = x.segment<3>(3 * t[1]), c = x.segment<3>(3 * t[2]);
    vol += a.dot(b.cross(c)) / 6.0;
    if (grad) {
      grad->segment<3>(3 * t[0]) += (weight / 6.0) * b.cross(c);
      grad->segment<3>(3 * t[1]) += (weight / 6.0) * c.cross(a);
      grad->segment<3>(3 * t[2]) += (weight / 6.0) * a.cross(b);
    }
  }
  for (const BodyVolumes::OpenEdge& e : open_) {
    const Vec3 a = x.segment<3>(3 * e.a), b = x.segment<3>(3 * e.b);
    vol += e.count * anchor_.dot(b.cross(a)) / 6.0;
    if (grad) {
      grad->segment<3>(3 * e.b) += (weight * e.count / 6.0) * a.cross(anchor_);
      grad->segment<3>(3 * e.a) += (weight * e.count / 6.0) * anchor_.cross(b);
    }
  }
  return vol;
}

Stencil BodyVolumeTerm::element(int e) const {
  const int nf = static_cast<int>(faces_.size());
  if (e < nf) return faces_[e];
  const BodyVolumes::OpenEdge& o = open_[e - nf];
  return {o.b, o.a, -1};  // the cone face (anchor, b, a)
}

void BodyVolumeTerm::element_hessian(const Eigen::VectorXd& x, int e, double weight,
                                     HessianKind kind, double* h) const {
  const int nf = static_cast<int>(faces_.size());
  if (e < nf) {
    const Face& t = faces_[e];
    volume_triangle_hessian(x.segment<3>(3 * t[0]), x.segment<3>(3 * t[1]),
                            x.segment<3>(3 * t[2]), h);
    for (int i = 0; i < 81; ++i) h[i] *= weight;
  } else {
    std::fill(h, h + 81, 0.0);
    const Eigen::Matrix3d m = -(weight * open_[e - nf].count / 6.0) * cross_matrix(anchor_);
    add_block(h, 0, 1, m);
    add_block(h, 1, 0, m.transpose());
  }
  if (kind == HessianKind::Projected) project_psd(h, 9);
}

}  // namespace plateau::engine::energy
