#include "energy/terms/cable_length_term.hpp"

#include "plateau/engine/errors.hpp"

#include <algorithm>

namespace plateau::engine::energy {

CableLengthTerm::CableLengthTerm(const Model& model, int cable)
    : n_(model.mesh.num_vertices()), cable_(cable) {
  if (cable < 0 || cable >= static_cast<int>(model.cables.size()))
    throw InvalidInput("cable", "is not a cable of the model");
  const CableLengths all(model);
  for (const CableLengths::Edge& e : all.edges())
    if (e.cable == cable) edges_.push_back({e.a, e.b});
}

double CableLengthTerm::value_gradient(const Eigen::VectorXd& x, double weight,
                                       Eigen::VectorXd* grad) {
  double total = 0.0;
  for (const auto& [a, b] : edges_) {
    const Vec3 d = x.segment<3>(3 * a) - x.segment<3>(3 * b);
    const double len = d.norm();
    total += len;
    if (grad && len > 0.0) {
      grad->segment<3>(3 * a) += (weight / len) * d;
      grad->segment<3>(3 * b) -= (weight / len) * d;
    }
  }
  return total;
}

void CableLengthTerm::element_hessian(const Eigen::VectorXd& x, int e, double weight,
                                      HessianKind kind, double* h) const {
  std::fill(h, h + 81, 0.0);
  const Vec3 d = x.segment<3>(3 * edges_[e][0]) - x.segment<3>(3 * edges_[e][1]);
  const double len = d.norm();
  if (!(len > 0.0)) return;
  const Vec3 u = d / len;
  const Eigen::Matrix3d m = (weight / len) * (Eigen::Matrix3d::Identity() - u * u.transpose());
  add_block(h, 0, 0, m);
  add_block(h, 1, 1, m);
  add_block(h, 0, 1, -m);
  add_block(h, 1, 0, -m);
  if (kind == HessianKind::Projected) project_psd(h, 9);
}

}  // namespace plateau::engine::energy
