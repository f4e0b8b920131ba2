// Even spacing of sliding boundary vertices (the solver's boundary term; docs/METHOD.md section 7,
// fixed boundaries: boundary vertices slide along the curve). F_ECVT alone lets vertices that
// slide along a curve bunch up (a less even inscribed polygon spans less area), leaving slivers.
// The 1D centroidal energy of the boundary polygon,
//   F = w sum_e L_e^3 / 12,
// is minimal at even spacing along the curve; the edges are the boundary edges whose two ends
// slide (VertexKind::OnCurve), or one slides and the other is pinned (so the vertex next to a
// frame's corner or a cable's end keeps its spacing). The weight w defaults to
// kBoundarySpacingFactor N h with h the mean length of those edges, which makes a boundary
// vertex's 1D cell energy w h^3 / 12 comparable with a 2D cell's N sigma m^2 ~ 0.12 N h^4.
// Gradient: dL^3/12 / da = L (a - b) / 4. Exact Hessian per edge, d = a - b:
//   d2/da2 = d2/db2 = (w / 4)(L I + d d^T / L),  d2/da db = -(the same),
// PSD for w >= 0; the Projected kind clamps what a negative weight makes negative.
#pragma once
#include "energy/terms/term.hpp"
#include "plateau/engine/model.hpp"

namespace plateau::engine::energy {

/// The factor of the default weight (the solver's boundary term uses the same).
constexpr double kBoundarySpacingFactor = 2.0;

/// The spacing energy of one contact line (a boundary loop of vertices on a support), the
/// edges (a, b) of the loop: w (sum_e L_e^3 - S^3 / n^2) / 12, S the loop's length and n its
/// edges. It is >= 0 (power means) and zero exactly at even spacing whatever the line's shape
/// and length, so unlike w sum L^3 / 12 it puts no line tension on a line that is free to move.
/// Gradient d/da = (w / 4)(L_e - S^2 / (n^2 L_e))(a - b), added to *grad when given.
double contact_spacing_energy(const Eigen::VectorXd& x, const std::vector<std::array<int, 2>>& loop,
                              double w, Eigen::VectorXd* grad);

class BoundarySpacingTerm final : public Term {
 public:
  /// spacing_weight < 0: derive w from this mesh as above; a run passes the weight of its first
  /// round on until the connectivity changes, so that a fresh term on the same state measures the
  /// same energy.
  explicit BoundarySpacingTerm(const Model& model, double spacing_weight = -1.0);
  std::string name() const override { return "boundary_spacing"; }
  int num_vertices() const override { return n_; }
  double value_gradient(const Eigen::VectorXd& x, double weight, Eigen::VectorXd* grad) override;
  int num_elements() const override { return static_cast<int>(edges_.size()); }
  Stencil element(int e) const override { return {edges_[e][0], edges_[e][1], -1}; }
  void element_hessian(const Eigen::VectorXd& x, int e, double weight, HessianKind kind,
                       double* h) const override;
  /// w (zero when no boundary edge slides).
  double spacing_weight() const { return w_; }

 private:
  int n_ = 0;
  double w_ = 0.0;
  std::vector<std::array<int, 2>> edges_;
};

}  // namespace plateau::engine::energy
