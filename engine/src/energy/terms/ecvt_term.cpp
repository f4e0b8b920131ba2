#include "energy/terms/ecvt_term.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace plateau::engine::energy {

EcvtTerm::EcvtTerm(const Model& model)
    : n_(model.mesh.num_vertices()), faces_(model.mesh.faces), assembler_(model), g_(3 * n_) {}

double EcvtTerm::value_gradient(const Eigen::VectorXd& x, double weight, Eigen::VectorXd* grad) {
  if (!grad) return assembler_.evaluate(x, {nullptr, nullptr, nullptr, true}).ecvt;
  const double f = assembler_.evaluate(x, {&g_, nullptr, nullptr, true}).ecvt;
  grad->noalias() += weight * g_;
  return f;
}

void EcvtTerm::element_hessian(const Eigen::VectorXd& x, int e, double weight, HessianKind kind,
                               double* h) const {
  if (kind == HessianKind::Exact)
    throw std::logic_error("EcvtTerm: no exact Hessian, only the Projected surrogate");
  std::fill(h, h + 81, 0.0);
  if (!(weight > 0.0)) return;
  const Face& t = faces_[e];
  const std::array<Vec3, 3> p = {x.segment<3>(3 * t[0]), x.segment<3>(3 * t[1]),
                                 x.segment<3>(3 * t[2])};
  const double twice_area = (p[1] - p[0]).cross(p[2] - p[0]).norm();
  if (!(twice_area > 0.0)) return;
  const double scale = weight * n_ * (0.5 * twice_area / std::sqrt(3.0));  // w N S_T / sqrt 3
  for (int k = 0; k < 3; ++k) {
    // Edge (i, j) opposite corner k: cot at k = (u . v) / |u x v| with u, v the corner's edges.
    const int i = (k + 1) % 3, j = (k + 2) % 3;
    const double cot = (p[i] - p[k]).dot(p[j] - p[k]) / twice_area;
    const double c = scale * 0.5 * std::max(cot, 0.0);
    for (int d = 0; d < 3; ++d) {
      h[9 * (3 * i + d) + 3 * i + d] += c;
      h[9 * (3 * j + d) + 3 * j + d] += c;
      h[9 * (3 * i + d) + 3 * j + d] -= c;
      h[9 * (3 * j + d) + 3 * i + d] -= c;
    }
  }
}

}  // namespace plateau::engine::energy
