#include "energy/terms/boundary_spacing_term.hpp"

#include <algorithm>

namespace plateau::engine::energy {

double contact_spacing_energy(const Eigen::VectorXd& x, const std::vector<std::array<int, 2>>& loop,
                              double w, Eigen::VectorXd* grad) {
  if (loop.empty()) return 0.0;
  double sum = 0.0, cubes = 0.0;
  for (const auto& [a, b] : loop) {
    const double len = (x.segment<3>(3 * a) - x.segment<3>(3 * b)).norm();
    sum += len;
    cubes += len * len * len;
  }
  const double n = static_cast<double>(loop.size());
  if (grad) {
    const double mean_sq = sum * sum / (n * n);
    for (const auto& [a, b] : loop) {
      const Vec3 d = x.segment<3>(3 * a) - x.segment<3>(3 * b);
      const double len = d.norm();
      if (!(len > 0.0)) continue;
      const Vec3 gd = (w / 4.0) * (len - mean_sq / len) * d;
      grad->segment<3>(3 * a) += gd;
      grad->segment<3>(3 * b) -= gd;
    }
  }
  return w * (cubes - sum * sum * sum / (n * n)) / 12.0;
}

BoundarySpacingTerm::BoundarySpacingTerm(const Model& model, double spacing_weight)
    : n_(model.mesh.num_vertices()) {
  const Topology topo = build_topology(model.mesh);
  const auto slides = [&](int v) { return model.constraints[v].kind == VertexKind::OnCurve; };
  const auto held = [&](int v) { return model.constraints[v].kind == VertexKind::Pinned; };
  double boundary_length = 0.0;
  for (const BoundaryHalfedge& h : topo.boundary) {
    if ((slides(h.from) && (slides(h.to) || held(h.to))) || (held(h.from) && slides(h.to))) {
      edges_.push_back({h.from, h.to});
      boundary_length += (model.mesh.point(h.from) - model.mesh.point(h.to)).norm();
    }
  }
  if (spacing_weight >= 0.0) {
    w_ = spacing_weight;
  } else if (!edges_.empty()) {
    const double h = boundary_length / static_cast<double>(edges_.size());
    w_ = kBoundarySpacingFactor * n_ * h;
  }
}

double BoundarySpacingTerm::value_gradient(const Eigen::VectorXd& x, double weight,
                                           Eigen::VectorXd* grad) {
  double f = 0.0;
  for (const auto& [a, b] : edges_) {
    const Vec3 d = x.segment<3>(3 * a) - x.segment<3>(3 * b);
    const double len = d.norm();
    f += w_ * len * len * len / 12.0;
    if (grad) {
      const Vec3 gd = (weight * w_ * len / 4.0) * d;
      grad->segment<3>(3 * a) += gd;
      grad->segment<3>(3 * b) -= gd;
    }
  }
  return f;
}

void BoundarySpacingTerm::element_hessian(const Eigen::VectorXd& x, int e, double weight,
                                          HessianKind kind, double* h) const {
  std::fill(h, h + 81, 0.0);
  const Vec3 d = x.segment<3>(3 * edges_[e][0]) - x.segment<3>(3 * edges_[e][1]);
  const double len = d.norm();
  if (!(len > 0.0)) return;
  const Eigen::Matrix3d m =
      (weight * w_ / 4.0) * (len * Eigen::Matrix3d::Identity() + d * d.transpose() / len);
  add_block(h, 0, 0, m);
  add_block(h, 1, 1, m);
  add_block(h, 0, 1, -m);
  add_block(h, 1, 0, -m);
  if (kind == HessianKind::Projected) project_psd(h, 9);
}

}  // namespace plateau::engine::energy
