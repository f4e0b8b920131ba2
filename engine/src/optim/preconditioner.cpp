#include "optim/preconditioner.hpp"

#include <algorithm>
#include <cmath>

namespace plateau::engine::optim {
namespace {

// The mass term's weight relative to the Laplacian: small enough that the metric stays the
// Laplacian's on every mode the mesh resolves (its lowest nonzero eigenvalue is about 1/A in
// these units), large enough to make a closed surface's constant modes definite.
constexpr double kMassWeight = 1e-3;

// The diagonal of a vertex held to a curve or surface, relative to its cotangent diagonal. Such
// a vertex is stiffer along its constraint than an interior vertex is (half a cell, plus the
// boundary's 1D spacing term), and rows as soft as the Laplacian's let it take over the steps.
// Measured on the catenoid (rings sliding, centroid test 5e-3), L-BFGS iterations at 2k / 8k
// vertices: factor 1: 403 / 828, 3: 235 / 246, 6: 146 / 194, 10: 143 / 200, 20: 169 / 197.
constexpr double kConstrainedStiffness = 8.0;
// A contact vertex (on a support, free across its contact line) stays coupled to its neighbours,
// with its diagonal stiffened by this factor. Its boundary condition is natural: decoupled, as a
// curve's vertices are, its neighbours see it as a Dirichlet vertex, every step P^-1 g vanishes
// at the contact line and the line lags behind the film. A liquid bridge pulled past its
// stability limit then thins into a thread and pinches off before its contact line has shrunk
// away, leaving a drop on the other plate (measured at 450 vertices, V = 2, gap 1 to 4 in steps
// of 0.2: a drop of volume 0.003; with factor 30, 0.023). With factor 1.5 the contact line
// shrinks to nothing and is closed over at 400, 450 and 500 vertices (about 2900 L-BFGS
// iterations over the 16 steps); 2 and 3 do it at fewer iterations but left the ring over a
// table (898 vertices) where its polish stops on the angle guard (2) or the contact line
// pinched rather than vanished once in three (3); 1 (the plain Laplacian row) converges slowly,
// up to 14k iterations a step.
constexpr double kContactStiffness = 1.5;

}  // namespace

LaplacianMetric::LaplacianMetric(const Mesh& mesh, const Eigen::VectorXd& x,
                                 const std::vector<char>& held)
    : n_(mesh.num_vertices()) {
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(mesh.faces.size() * 9 + n_);
  std::vector<double> diag(n_, 0.0), mass(n_, 0.0);
  double total_area = 0.0;
  for (const Face& f : mesh.faces) {
    const Vec3 p[3] = {x.segment<3>(3 * f[0]), x.segment<3>(3 * f[1]), x.segment<3>(3 * f[2])};
    const double area2 = (p[1] - p[0]).cross(p[2] - p[0]).norm();
    if (!(area2 > 0.0)) continue;
    total_area += 0.5 * area2;
    for (int k = 0; k < 3; ++k) {
      mass[f[k]] += area2 / 6.0;
      // The edge opposite corner k, weighted by half the cotangent of the angle at k.
      const int i = f[(k + 1) % 3], j = f[(k + 2) % 3];
      const Vec3 u = p[(k + 1) % 3] - p[k], w = p[(k + 2) % 3] - p[k];
      const double w_ij = std::max(0.0, 0.5 * u.dot(w) / area2);
      if (w_ij == 0.0) continue;
      diag[i] += w_ij;
      diag[j] += w_ij;
      const auto coupled = [&](int q) { return held[q] == 0 || held[q] == 3; };
      if (coupled(i) && coupled(j)) {  // a decoupled vertex (2) keeps its diagonal only
        trip.emplace_back(i, j, -w_ij);
        trip.emplace_back(j, i, -w_ij);
      }
    }
  }
  const double eps = total_area > 0.0 ? kMassWeight / total_area : 0.0;
  for (int v = 0; v < n_; ++v) {
    if (held[v] == 1) {
      trip.emplace_back(v, v, 1.0);
    } else {
      // A free vertex with no usable weight (all its angles obtuse or degenerate) still gets a
      // positive pivot.
      const double stiff = held[v] == 2 ? kConstrainedStiffness : held[v] == 3 ? kContactStiffness : 1.0;
      const double d = stiff * diag[v] + eps * mass[v];
      trip.emplace_back(v, v, d > 0.0 ? d : 1.0);
    }
  }
  p_.resize(n_, n_);
  p_.setFromTriplets(trip.begin(), trip.end());
  ldlt_.compute(p_);
  ok_ = ldlt_.info() == Eigen::Success;
  rhs_.resize(n_, 3);
}

void LaplacianMetric::solve(Eigen::VectorXd& v) const {
  Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> m(v.data(), n_, 3);
  rhs_ = m;
  m = ldlt_.solve(rhs_);
}

double LaplacianMetric::norm2(const Eigen::Ref<const Eigen::VectorXd>& s) const {
  Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> m(s.data(), n_, 3);
  rhs_.noalias() = p_ * m;
  return (rhs_.array() * m.array()).sum();
}

}  // namespace plateau::engine::optim
