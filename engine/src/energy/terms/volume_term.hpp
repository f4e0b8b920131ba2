// Enclosed volume Vol = (1/6) sum_T a . (b x c) (docs/METHOD.md section 3; F_Vol = 3 Vol), with each
// open boundary loop closed by cone faces (anchor g, to, from) to its fixed anchor
// (Model::loop_anchor), as energy::Assembler does: the same value and gradient.
//
// Gradient: dVol/da = (1/6) b x c, cyclically; a cone face adds (1/6) from x g to `to` and
// (1/6) g x to to `from`. Exact Hessian, per face (trilinear, so constant in each corner):
//   d2/da db = -(1/6)[c]x,  d2/db dc = -(1/6)[a]x,  d2/dc da = -(1/6)[b]x,  transposes below,
// zero diagonal blocks; per cone face d2/dto dfrom = -(1/6)[g]x. It is indefinite (eigenvalues in
// +- pairs); the Projected kind clamps each element's negative part (project_psd).
#pragma once
#include "energy/terms/term.hpp"
#include "plateau/engine/model.hpp"

namespace plateau::engine::energy {

class VolumeTerm final : public Term {
 public:
  explicit VolumeTerm(const Model& model);
  std::string name() const override { return "volume"; }
  int num_vertices() const override { return gather_.num_vertices(); }
  double value_gradient(const Eigen::VectorXd& x, double weight, Eigen::VectorXd* grad) override;
  /// Faces first (element e < num_faces), then one cone face per boundary half-edge.
  int num_elements() const override {
    return gather_.num_faces() + static_cast<int>(boundary_.size());
  }
  Stencil element(int e) const override;
  void element_hessian(const Eigen::VectorXd& x, int e, double weight, HessianKind kind,
                       double* h) const override;

 private:
  FaceGather gather_;
  std::vector<BoundaryHalfedge> boundary_;
  std::vector<Vec3> anchors_;  // per boundary loop
};

/// Exact Hessian blocks of the trilinear form (1/6) a . (b x c) (row-major 9x9).
void volume_triangle_hessian(const Vec3& a, const Vec3& b, const Vec3& c, double* h);

}  // namespace plateau::engine::energy
