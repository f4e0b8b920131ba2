// Finite-difference and PSD checks shared by the energy term tests (engine/src/energy/terms).
#pragma once
#include "energy/terms/term.hpp"
#include "plateau/engine/model.hpp"

#include <cstdint>

namespace plateau::test {

/// Largest |analytic - central difference| of dF/dx over all coordinates, relative to the
/// largest |analytic| entry (step eps times the mean coordinate scale).
double gradient_fd_error(engine::energy::Term& term, const Eigen::VectorXd& x, double eps);

/// For `trials` random directions v: |H v - (g(x + e v) - g(x - e v)) / 2e| / |H v|, the largest,
/// with H the Exact kind and g the term's gradient.
double hessian_vector_fd_error(engine::energy::Term& term, const Eigen::VectorXd& x, double eps,
                               int trials, std::uint64_t seed);

/// Smallest eigenvalue of the assembled dense Projected Hessian (weight w) divided by its largest
/// |eigenvalue| (>= -1e-12 or so for a PSD matrix); also checks every element block alone and
/// returns the worst of both.
double projected_min_eigen_ratio(engine::energy::Term& term, const Eigen::VectorXd& x, double w);

/// Random displacement of every vertex by up to `amount` in each coordinate.
Eigen::VectorXd jitter(const Eigen::VectorXd& x, double amount, std::uint64_t seed);

/// A single triangle as a model (every vertex free): acute or obtuse (an angle of about
/// `degrees` at its first corner; the face is tilted out of z = 0).
engine::Model triangle_model(double degrees);

}  // namespace plateau::test
