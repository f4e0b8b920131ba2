// The Laplacian metric that preconditions L-BFGS (the initial inverse Hessian H0 = gamma P^-1).
//
// P is the cotangent Laplacian of the current connectivity (weights clamped at 0, so that P is an
// M-matrix) plus a small lumped-mass term that makes it definite on closed surfaces, applied to
// x, y and z alike. Held vertices are Dirichlet rows (identity), so P^-1 never moves them. The
// CVT energy's Hessian is, away from its drift modes, close to a multiple of this operator
// (both scale with the cell sizes), so L-BFGS on P-preconditioned gradients needs a number of
// iterations that does not grow with N (docs/METHOD.md section 9).
#pragma once
#include "plateau/engine/mesh.hpp"

#include <Eigen/Core>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <vector>

namespace plateau::engine::optim {

class LaplacianMetric {
 public:
  /// Builds and factors P on `mesh` at positions x. `held[v]`: 0 a free vertex, 1 a held one
  /// (an identity row: P^-1 does not move it), 2 a vertex constrained to a curve or surface
  /// (its diagonal only: its neighbours see it as a Dirichlet vertex, and it moves by its own
  /// stiffness, decoupled from the soft interior modes it would otherwise take over), 3 a contact
  /// vertex (free across its contact line: coupled like a free vertex, its diagonal stiffened).
  /// ok() is false when the factorisation failed (a degenerate mesh): callers fall back to I.
  LaplacianMetric(const Mesh& mesh, const Eigen::VectorXd& x, const std::vector<char>& held);

  bool ok() const { return ok_; }
  /// v <- P^-1 v for a flat 3N vector (one solve with an N x 3 right-hand side).
  void solve(Eigen::VectorXd& v) const;
  /// s' P s for a flat 3N vector.
  double norm2(const Eigen::Ref<const Eigen::VectorXd>& s) const;

 private:
  int n_ = 0;
  bool ok_ = false;
  Eigen::SparseMatrix<double> p_;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt_;
  mutable Eigen::MatrixXd rhs_;
};

}  // namespace plateau::engine::optim
