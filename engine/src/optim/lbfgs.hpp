// Projected L-BFGS with a backtracking Armijo line search that never accepts a rise.
//
// Constraints act by projection: the problem projects gradients onto the tangent space
// of its constraints and retracts positions onto them, so no energy knows about constraints.
#pragma once
#include <Eigen/Core>

#include <functional>

namespace plateau::engine::optim {

/// The function being minimised and its constraint projections.
class ProjectedProblem {
 public:
  virtual ~ProjectedProblem() = default;
  /// f(x) and its (unprojected) gradient into g; non-finite values mean "reject this x".
  virtual double evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& g) = 0;
  /// Projects g onto the tangent space of the constraints at x.
  virtual void project_gradient(const Eigen::VectorXd& x, Eigen::VectorXd& g) = 0;
  /// Projects a search direction onto the feasible directions at x. Differs from the gradient
  /// projection only where the constraint set has a kink (a tangent cone, not a space).
  virtual void project_direction(const Eigen::VectorXd& x, Eigen::VectorXd& d) {
    project_gradient(x, d);
  }
  /// Moves x back onto the constraint set; false if that failed.
  virtual bool retract(Eigen::VectorXd& x) = 0;
  /// Preconditioning (the shape of L-BFGS's initial inverse Hessian): v <- H0 v up to a scale,
  /// for v in the tangent space at x; the result must be in the tangent space too. Returns false
  /// when the problem has none (then H0 is a multiple of the identity).
  virtual bool precondition(const Eigen::VectorXd& x, Eigen::VectorXd& v) {
    (void)x;
    (void)v;
    return false;
  }
  /// s' H0^-1 s up to the same scale (the metric the preconditioner inverts); s' s without one.
  virtual double metric_norm2(const Eigen::Ref<const Eigen::VectorXd>& s) { return s.squaredNorm(); }
  /// Largest step length allowed for a displacement direction d (keeps steps below a fraction
  /// of the edge length so one step cannot fold the mesh).
  virtual double max_step(const Eigen::VectorXd& d) = 0;
};

struct LbfgsOptions {
  int memory = 8;
  int max_iterations = 1000;
  double armijo = 1e-4;
  int max_backtracks = 40;
  /// Keep the curvature pairs of the previous minimize() call when the dimension is unchanged
  /// (a flip pass that keeps the vertex count leaves the coordinates' meaning intact).
  bool keep_history = false;
};

enum class LbfgsStatus { Converged, IterationLimit, LineSearchFailed, Stopped };

struct LbfgsResult {
  LbfgsStatus status = LbfgsStatus::IterationLimit;
  int iterations = 0;
  double value = 0.0;
};

/// Called after each accepted step with (x, f, projected g); return false to stop. Also decides
/// convergence: `converged(x, f, g)` is asked before every step.
struct LbfgsCallbacks {
  std::function<bool(const Eigen::VectorXd&, double, const Eigen::VectorXd&)> converged;
  std::function<bool(const Eigen::VectorXd&, double, const Eigen::VectorXd&)> after_step;
};

/// Minimises from x (which must satisfy the constraints; it is retracted first) and leaves the
/// best accepted point in x. Buffers live in the object and are reused between calls.
class Lbfgs {
 public:
  explicit Lbfgs(LbfgsOptions options = {}) : options_(options) {}
  LbfgsResult minimize(ProjectedProblem& problem, Eigen::VectorXd& x,
                       const LbfgsCallbacks& callbacks);
  /// Changes the per-call options (iteration budget, history) and keeps the history.
  void set_options(const LbfgsOptions& options) { options_ = options; }
  /// Forgets the curvature pairs.
  void reset() { stored_ = 0; }

 private:
  LbfgsOptions options_;
  Eigen::MatrixXd s_, y_;
  Eigen::VectorXd rho_, alpha_;
  int stored_ = 0, head_ = 0;  // circular history of (s, y) pairs
  double gamma_ = 1.0;         // scale of H0 from the newest pair
  Eigen::VectorXd g_, g_new_, d_, x_new_, q_;
};

}  // namespace plateau::engine::optim
