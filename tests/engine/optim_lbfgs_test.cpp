// Projected L-BFGS on problems with known minima.
#include "optim/lbfgs.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace plateau::engine::optim;

namespace {

// Rosenbrock in n dimensions (minimum 0 at all ones), unconstrained.
class Rosenbrock final : public ProjectedProblem {
 public:
  double evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    double f = 0.0;
    g.setZero(x.size());
    for (Eigen::Index i = 0; i + 1 < x.size(); ++i) {
      const double a = x[i + 1] - x[i] * x[i], b = 1.0 - x[i];
      f += 100.0 * a * a + b * b;
      g[i] += -400.0 * a * x[i] - 2.0 * b;
      g[i + 1] += 200.0 * a;
    }
    return f;
  }
  void project_gradient(const Eigen::VectorXd&, Eigen::VectorXd&) override {}
  bool retract(Eigen::VectorXd& x) override { return x.allFinite(); }
  double max_step(const Eigen::VectorXd& d) override { return 0.5 / d.cwiseAbs().maxCoeff(); }
};

// Minimise sum c_i x_i on the unit sphere: the minimum is x = -c / |c|.
class LinearOnSphere final : public ProjectedProblem {
 public:
  explicit LinearOnSphere(Eigen::VectorXd c) : c_(std::move(c)) {}
  double evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    g = c_;
    return c_.dot(x);
  }
  void project_gradient(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    g -= g.dot(x) / x.squaredNorm() * x;
  }
  bool retract(Eigen::VectorXd& x) override {
    x.normalize();
    return x.allFinite();
  }
  double max_step(const Eigen::VectorXd& d) override { return 0.3 / d.norm(); }

 private:
  Eigen::VectorXd c_;
};

// Returns NaN away from the origin: the line search must back off, never accept it.
class NanCliff final : public ProjectedProblem {
 public:
  double evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    g = 2.0 * (x - Eigen::VectorXd::Constant(x.size(), 3.0));
    if (x.norm() > 1.0) return std::nan("");
    return (x - Eigen::VectorXd::Constant(x.size(), 3.0)).squaredNorm();
  }
  void project_gradient(const Eigen::VectorXd&, Eigen::VectorXd&) override {}
  bool retract(Eigen::VectorXd& x) override { return x.allFinite(); }
  double max_step(const Eigen::VectorXd& d) override { return 10.0 / d.norm(); }
};

}  // namespace

TEST_CASE("lbfgs: minimises Rosenbrock to its known minimum") {
  Rosenbrock problem;
  Eigen::VectorXd x = Eigen::VectorXd::Constant(10, -1.2);
  LbfgsOptions opt;
  opt.max_iterations = 5000;
  Lbfgs solver(opt);
  LbfgsCallbacks cb;
  cb.converged = [](const Eigen::VectorXd&, double, const Eigen::VectorXd& g) {
    return g.norm() < 1e-10;
  };
  const LbfgsResult r = solver.minimize(problem, x, cb);
  CHECK(r.status == LbfgsStatus::Converged);
  CHECK((x - Eigen::VectorXd::Ones(10)).norm() < 1e-8);
}

TEST_CASE("lbfgs: projection and retraction keep iterates on the constraint") {
  Eigen::VectorXd c(5);
  c << 1, -2, 0.5, 3, -1;
  LinearOnSphere problem(c);
  Eigen::VectorXd x = Eigen::VectorXd::Ones(5).normalized();
  Lbfgs solver;
  LbfgsCallbacks cb;
  cb.converged = [](const Eigen::VectorXd&, double, const Eigen::VectorXd& g) {
    return g.norm() < 1e-12;
  };
  int off_constraint = 0;
  cb.after_step = [&](const Eigen::VectorXd& xs, double, const Eigen::VectorXd&) {
    off_constraint += std::abs(xs.norm() - 1.0) > 1e-14;
    return true;
  };
  const LbfgsResult r = solver.minimize(problem, x, cb);
  CHECK(r.status == LbfgsStatus::Converged);
  CHECK(off_constraint == 0);
  CHECK((x + c.normalized()).norm() < 1e-8);
}

TEST_CASE("lbfgs: a non-finite trial value is never accepted") {
  NanCliff problem;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(3);
  Lbfgs solver;
  LbfgsCallbacks cb;
  cb.converged = [](const Eigen::VectorXd&, double, const Eigen::VectorXd& g) {
    return g.norm() < 1e-12;
  };
  cb.after_step = [&](const Eigen::VectorXd& xs, double f, const Eigen::VectorXd&) {
    CHECK(std::isfinite(f));
    CHECK(xs.norm() <= 1.0);
    return true;
  };
  const LbfgsResult r = solver.minimize(problem, x, cb);
  CHECK(x.allFinite());
  CHECK(x.norm() <= 1.0);
  CHECK(std::isfinite(r.value));
}
