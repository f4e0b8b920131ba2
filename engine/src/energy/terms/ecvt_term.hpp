// The ECVT energy F_ECVT = N sum_T E_T (docs/METHOD.md sections 1-2), as one term around the fused
// kernel (energy::Assembler over ecvt_stencil): the same value and exact gradient.
//
// Hessian: the exact second derivative is not available (has_exact_hessian() is false). The
// Projected kind is a PSD surrogate, a clamped cotangent Laplacian per face acting on x, y, z
// alike:
//   H_T = w N (S_T / sqrt 3) (K_T (x) I_3),   K_T = sum over the face's edges e = (i, j) of
//         (max(cot g_e, 0) / 2) (e_i - e_j)(e_i - e_j)^T,  g_e the angle opposite e,
// a weighted graph Laplacian with non-negative weights, so PSD for any face (zero for w <= 0).
// Its scale: on an equilateral face each corner's diagonal is N S_T / 3 = N m_a, half the Lloyd
// Hessian 2 N m_a of that corner's Voronoi part (the stiffness against moving a vertex off a
// fixed cell's centroid; docs/METHOD.md section 2: the gradient is 2 m (x - c) plus edge terms). The half is
// measured: the true curvature v.H v of random displacements on a jittered flat patch is
// 0.78-0.88 of this surrogate's in the plane and 1.1 out of it (tests/engine/
// energy_term_ecvt_test.cpp), where the full Lloyd scale overestimates both about twice (the
// cells move with the vertices). The cotangent Laplacian is docs/METHOD.md section 9's preconditioner.
#pragma once
#include "energy/objective.hpp"
#include "energy/terms/term.hpp"

namespace plateau::engine::energy {

class EcvtTerm final : public Term {
 public:
  explicit EcvtTerm(const Model& model);
  std::string name() const override { return "ecvt"; }
  int num_vertices() const override { return n_; }
  double value_gradient(const Eigen::VectorXd& x, double weight, Eigen::VectorXd* grad) override;
  int num_elements() const override { return static_cast<int>(faces_.size()); }
  Stencil element(int e) const override { return faces_[e]; }
  bool has_exact_hessian() const override { return false; }
  /// Projected: the surrogate above. Exact: throws std::logic_error.
  void element_hessian(const Eigen::VectorXd& x, int e, double weight, HessianKind kind,
                       double* h) const override;

 private:
  int n_ = 0;
  std::vector<Face> faces_;
  Assembler assembler_;
  Eigen::VectorXd g_;
};

}  // namespace plateau::engine::energy
