// The volume of one body of a bubble cluster (docs/METHOD.md section 3, per body): Vol_b = sum over
// the body's faces of sign (1/6) a . (b x c) (sign +1 where the body is the face's inside, -1
// where it is its outside), plus count (1/6) o . (b x a) for each open edge a -> b of the body's
// face chain, closed by a cone to the body's fixed anchor o (energy::BodyVolumes, whose value and
// gradient this reproduces). Exact Hessian: the trilinear blocks of volume_term.hpp times the sign
// (faces) or the count (cones); indefinite, and the Projected kind clamps per element.
#pragma once
#include "energy/constraints.hpp"
#include "energy/terms/term.hpp"

namespace plateau::engine::energy {

class BodyVolumeTerm final : public Term {
 public:
  /// Throws InvalidInput when `body` is not a body of the model.
  BodyVolumeTerm(const Model& model, int body);
  std::string name() const override { return "body_volume " + std::to_string(body_); }
  int num_vertices() const override { return n_; }
  double value_gradient(const Eigen::VectorXd& x, double weight, Eigen::VectorXd* grad) override;
  /// The body's faces first, then its open edges' cone faces.
  int num_elements() const override { return static_cast<int>(faces_.size() + open_.size()); }
  Stencil element(int e) const override;
  void element_hessian(const Eigen::VectorXd& x, int e, double weight, HessianKind kind,
                       double* h) const override;

 private:
  int n_ = 0;
  int body_ = 0;
  Vec3 anchor_ = Vec3::Zero();
  std::vector<Face> faces_;  // oriented by the sign: reversed where the body is outside

  std::vector<BodyVolumes::OpenEdge> open_;
};

}  // namespace plateau::engine::energy
