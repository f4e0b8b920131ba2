// The length of one cable (docs/METHOD.md section 7, free boundaries (a)): L_c = sum over the cable's
// boundary edges (a, b) of |a - b| (energy::CableLengths, whose value and gradient this
// reproduces). Gradient d|a - b|/da = u = (a - b) / |a - b|. Exact Hessian per edge:
//   d2/da2 = d2/db2 = (I - u u^T) / |a - b|,  d2/da db = -(I - u u^T) / |a - b|,
// PSD already; the Projected kind only clamps what a negative weight (a tension multiplier) makes
// negative.
#pragma once
#include "energy/constraints.hpp"
#include "energy/terms/term.hpp"

namespace plateau::engine::energy {

class CableLengthTerm final : public Term {
 public:
  /// Throws InvalidInput when `cable` is not a cable of the model.
  CableLengthTerm(const Model& model, int cable);
  std::string name() const override { return "cable_length " + std::to_string(cable_); }
  int num_vertices() const override { return n_; }
  double value_gradient(const Eigen::VectorXd& x, double weight, Eigen::VectorXd* grad) override;
  int num_elements() const override { return static_cast<int>(edges_.size()); }
  Stencil element(int e) const override { return {edges_[e][0], edges_[e][1], -1}; }
  void element_hessian(const Eigen::VectorXd& x, int e, double weight, HessianKind kind,
                       double* h) const override;

 private:
  int n_ = 0;
  int cable_ = 0;
  std::vector<std::array<int, 2>> edges_;
};

}  // namespace plateau::engine::energy
