#include "optim/lbfgs.hpp"

#include <algorithm>
#include <cmath>

namespace plateau::engine::optim {

LbfgsResult Lbfgs::minimize(ProjectedProblem& problem, Eigen::VectorXd& x,
                            const LbfgsCallbacks& callbacks) {
  const Eigen::Index n = x.size();
  const int mem = options_.memory;
  if (s_.rows() != n || s_.cols() != mem) {
    s_.resize(n, mem);
    y_.resize(n, mem);
    rho_.resize(mem);
    alpha_.resize(mem);
    stored_ = 0;
  }
  if (!options_.keep_history) stored_ = 0;
  int& stored = stored_;
  int& head = head_;
  if (stored == 0) head = 0;
  g_.resize(n);
  g_new_.resize(n);
  d_.resize(n);
  x_new_.resize(n);

  LbfgsResult result;
  if (!problem.retract(x)) {
    result.status = LbfgsStatus::LineSearchFailed;
    return result;
  }
  double f = problem.evaluate(x, g_);
  problem.project_gradient(x, g_);
  result.value = f;
  if (!std::isfinite(f) || !g_.allFinite()) {
    result.status = LbfgsStatus::LineSearchFailed;
    return result;
  }

  bool plain = false;  // this step without the preconditioner (after a preconditioned failure)
  for (int it = 0; it < options_.max_iterations; ++it) {
    if (callbacks.converged && callbacks.converged(x, f, g_)) {
      result.status = LbfgsStatus::Converged;
      return result;
    }
    // Two-loop recursion on the projected gradient.
    q_ = g_;
    for (int i = 0; i < stored; ++i) {
      const int j = (head - 1 - i + mem) % mem;
      alpha_[j] = rho_[j] * s_.col(j).dot(q_);
      q_.noalias() -= alpha_[j] * y_.col(j);
    }
    // The initial inverse Hessian: gamma P^-1 with the problem's metric P, scaled so that it
    // matches the newest pair's curvature (gamma = s'Ps / s'y); gamma I without a metric.
    const bool preconditioned = !plain && problem.precondition(x, q_);
    if (stored > 0) {
      if (preconditioned) {
        q_ *= gamma_;
      } else {
        const int j = (head - 1 + mem) % mem;
        q_ *= s_.col(j).dot(y_.col(j)) / y_.col(j).squaredNorm();
      }
    }
    for (int i = stored - 1; i >= 0; --i) {
      const int j = (head - 1 - i + mem) % mem;
      const double beta = rho_[j] * y_.col(j).dot(q_);
      q_.noalias() += (alpha_[j] - beta) * s_.col(j);
    }
    d_ = -q_;
    problem.project_direction(x, d_);
    double slope = g_.dot(d_);
    if (!(slope < 0.0) || !d_.allFinite()) {  // not a descent direction: restart with -g
      d_ = -g_;
      slope = -g_.squaredNorm();
      stored = 0;
      if (!(slope < 0.0)) {
        result.status = LbfgsStatus::Converged;
        return result;
      }
    }

    double step = std::min(1.0, problem.max_step(d_));
    if (stored == 0) step = problem.max_step(d_);  // steepest descent has no natural scale
    bool accepted = false;
    double f_new = f;
    for (int k = 0; k < options_.max_backtracks; ++k) {
      x_new_ = x + step * d_;
      if (problem.retract(x_new_)) {
        f_new = problem.evaluate(x_new_, g_new_);
        if (std::isfinite(f_new) && f_new <= f + options_.armijo * step * slope &&
            g_new_.allFinite()) {
          accepted = true;
          break;
        }
      }
      step *= 0.5;
    }
    if (!accepted) {
      if (stored > 0) {  // the quasi-Newton model may be stale: retry once as steepest descent
        stored = 0;
        --it;
        continue;
      }
      if (!plain) {  // the metric may be poor here (near-degenerate triangles): retry with -g
        plain = true;
        --it;
        continue;
      }
      result.status = LbfgsStatus::LineSearchFailed;
      return result;
    }
    problem.project_gradient(x_new_, g_new_);

    // Curvature pair; skipped when it would break positive definiteness.
    const int j = head;
    s_.col(j) = x_new_ - x;
    y_.col(j) = g_new_ - g_;
    const double sy = s_.col(j).dot(y_.col(j));
    if (sy > 1e-12 * s_.col(j).norm() * y_.col(j).norm() && sy > 0.0) {
      rho_[j] = 1.0 / sy;
      const double sps = problem.metric_norm2(s_.col(j));
      if (sps > 0.0 && std::isfinite(sps)) gamma_ = sps / sy;
      head = (head + 1) % mem;
      stored = std::min(stored + 1, mem);
    }
    plain = false;
    x.swap(x_new_);
    g_.swap(g_new_);
    f = f_new;
    result.value = f;
    result.iterations = it + 1;
    if (callbacks.after_step && !callbacks.after_step(x, f, g_)) {
      result.status = LbfgsStatus::Stopped;
      return result;
    }
  }
  result.status = LbfgsStatus::IterationLimit;
  return result;
}

}  // namespace plateau::engine::optim
