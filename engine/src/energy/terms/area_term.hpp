// True area A = sum_T |(b - a) x (c - a)| / 2 (the surface tension energy; docs/METHOD.md sections 6
// and 10: the polish minimises it, and its Hessian along the normals is the Jacobi operator).
//
// Gradient (per face, w = (b - a) x (c - a), n = w / |w|): dA/da = (1/2) n x (c - b), and
// cyclically. Exact per-face 9x9 Hessian, with J_a = [c - b]x, J_b = [a - c]x, J_c = [b - a]x
// (dw = sum_k J_k dp_k):
//   d2A/dp_k dp_l = J_k^T (I - n n^T) J_l / (2 |w|) + (1/2) B_kl,
// where B_ab = B_bc = B_ca = -[n]x and B_ba = B_cb = B_ac = [n]x (the bilinear part of w, dotted
// with n). It is indefinite (the B part has zero trace); the Projected kind clamps each face's
// negative eigenvalues (project_psd).
#pragma once
#include "energy/terms/term.hpp"

namespace plateau::engine::energy {

class AreaTerm final : public Term {
 public:
  explicit AreaTerm(const Mesh& mesh);
  std::string name() const override { return "area"; }
  int num_vertices() const override { return gather_.num_vertices(); }
  double value_gradient(const Eigen::VectorXd& x, double weight, Eigen::VectorXd* grad) override;
  int num_elements() const override { return gather_.num_faces(); }
  Stencil element(int e) const override { return gather_.faces()[e]; }
  void element_hessian(const Eigen::VectorXd& x, int e, double weight, HessianKind kind,
                       double* h) const override;

 private:
  FaceGather gather_;
};

/// The exact 9x9 Hessian of one triangle's area (row-major), zero for a degenerate triangle.
void area_triangle_hessian(const Vec3& a, const Vec3& b, const Vec3& c, double* h);

}  // namespace plateau::engine::energy
