// The Laplacian metric that preconditions L-BFGS (optim/preconditioner.hpp), and L-BFGS with it.
#include "optim/lbfgs.hpp"
#include "optim/preconditioner.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <random>

using namespace plateau::engine;
using namespace plateau::engine::optim;

namespace {

Eigen::VectorXd random_vector(Eigen::Index n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd v(n);
  for (Eigen::Index i = 0; i < n; ++i) v[i] = u(rng);
  return v;
}

// The metric's quadratic form as a matrix-free product: P s from the polarisation of norm2.
double form(const LaplacianMetric& m, const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return 0.25 * (m.norm2(a + b) - m.norm2(a - b));
}

// A quadratic f = 1/2 x' A x - b' x whose Hessian A is the metric itself: preconditioned L-BFGS
// must reach the minimum in very few steps, plain L-BFGS needs many more on a fine mesh.
class MetricQuadratic final : public ProjectedProblem {
 public:
  MetricQuadratic(const LaplacianMetric& a, Eigen::VectorXd b, bool precondition)
      : a_(a), b_(std::move(b)), precondition_(precondition) {}
  double evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    // f = 1/2 |x - x*|_A^2 - 1/2 |x*|_A^2 with x* = A^-1 b, and g = A (x - x*).
    const Eigen::VectorXd e = x - star();
    g = apply(e);
    return 0.5 * a_.norm2(e) - 0.5 * a_.norm2(star_);
  }
  void project_gradient(const Eigen::VectorXd&, Eigen::VectorXd&) override {}
  bool retract(Eigen::VectorXd& x) override { return x.allFinite(); }
  double max_step(const Eigen::VectorXd&) override { return 1.0; }
  bool precondition(const Eigen::VectorXd&, Eigen::VectorXd& v) override {
    if (!precondition_) return false;
    a_.solve(v);
    return true;
  }
  double metric_norm2(const Eigen::Ref<const Eigen::VectorXd>& s) override {
    return precondition_ ? a_.norm2(s) : s.squaredNorm();
  }
  const Eigen::VectorXd& star() {
    if (star_.size() == 0) {
      star_ = b_;
      a_.solve(star_);
    }
    return star_;
  }

 private:
  // A e for a flat 3N vector, column by column through the quadratic form (test-only cost).
  Eigen::VectorXd apply(const Eigen::VectorXd& e) const {
    Eigen::VectorXd out(e.size());
    Eigen::VectorXd unit = Eigen::VectorXd::Zero(e.size());
    for (Eigen::Index i = 0; i < e.size(); ++i) {
      unit[i] = 1.0;
      out[i] = form(a_, unit, e);
      unit[i] = 0.0;
    }
    return out;
  }
  const LaplacianMetric& a_;
  Eigen::VectorXd b_, star_;
  bool precondition_;
};

}  // namespace

TEST_CASE("preconditioner: the metric is symmetric positive definite and solve inverts it") {
  const Mesh mesh = plateau::test::jittered_grid(12, 0.35, 0.1, 3);
  std::vector<char> held(mesh.num_vertices(), 0);
  // Hold the left column, put the bottom row on a "curve" (decoupled rows).
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const Vec3 p = mesh.point(v);
    if (p.x() < 0.01) held[v] = 1;
    else if (p.y() < 0.01) held[v] = 2;
  }
  const LaplacianMetric metric(mesh, mesh.x, held);
  REQUIRE(metric.ok());
  const Eigen::Index n3 = mesh.x.size();
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    CAPTURE(seed);
    const Eigen::VectorXd a = random_vector(n3, seed), b = random_vector(n3, seed + 100);
    CHECK(metric.norm2(a) > 0.0);
    CHECK(form(metric, a, b) == doctest::Approx(form(metric, b, a)).epsilon(1e-12));
    // <P^-1 a, P b> = <a, b>: solve is the inverse of the form's operator.
    Eigen::VectorXd pa = a;
    metric.solve(pa);
    CHECK(form(metric, pa, b) == doctest::Approx(a.dot(b)).epsilon(1e-9));
  }
  // Held vertices do not move under P^-1 beyond their own identity row.
  Eigen::VectorXd v = Eigen::VectorXd::Zero(n3);
  for (int k = 0; k < mesh.num_vertices(); ++k)
    if (!held[k]) v.segment<3>(3 * k) = Vec3(1, 2, 3);
  metric.solve(v);
  for (int k = 0; k < mesh.num_vertices(); ++k)
    if (held[k] == 1) CHECK(v.segment<3>(3 * k).norm() == 0.0);
}

TEST_CASE("preconditioner: a closed surface's metric is definite (the mass term)") {
  const Mesh mesh = plateau::test::icosphere(2, 1.0);
  const LaplacianMetric metric(mesh, mesh.x, std::vector<char>(mesh.num_vertices(), 0));
  REQUIRE(metric.ok());
  // The constant field is the Laplacian's null mode; the mass term keeps it positive.
  Eigen::VectorXd c(mesh.x.size());
  for (int v = 0; v < mesh.num_vertices(); ++v) c.segment<3>(3 * v) = Vec3(1, 0, 0);
  CHECK(metric.norm2(c) > 0.0);
  Eigen::VectorXd s = c;
  metric.solve(s);
  CHECK(s.allFinite());
}

TEST_CASE("preconditioner: L-BFGS with the metric solves a quadratic in the metric at once") {
  // f = 1/2 x' P x - b' x: the first preconditioned step -P^-1 g from x = 0 is x* itself;
  // gamma I needs many steps (P's condition number grows like the vertex count).
  const Mesh mesh = plateau::test::jittered_grid(8, 0.3, 0.0, 5);
  std::vector<char> held(mesh.num_vertices(), 0);
  for (int v = 0; v < mesh.num_vertices(); ++v)
    if (mesh.point(v).x() < 0.01) held[v] = 1;
  const LaplacianMetric metric(mesh, mesh.x, held);
  REQUIRE(metric.ok());
  Eigen::VectorXd b = random_vector(mesh.x.size(), 9);
  for (int v = 0; v < mesh.num_vertices(); ++v)
    if (held[v]) b.segment<3>(3 * v).setZero();
  int iterations[2] = {0, 0};
  for (int pre = 0; pre < 2; ++pre) {
    MetricQuadratic problem(metric, b, pre == 1);
    Eigen::VectorXd x = Eigen::VectorXd::Zero(mesh.x.size());
    LbfgsOptions options;
    options.max_iterations = 500;
    Lbfgs lbfgs(options);
    const double gtol = 1e-8 * b.norm();
    LbfgsCallbacks cb;
    cb.converged = [&](const Eigen::VectorXd&, double, const Eigen::VectorXd& g) {
      return g.norm() <= gtol;
    };
    const LbfgsResult r = lbfgs.minimize(problem, x, cb);
    CAPTURE(pre);
    CHECK(r.status == LbfgsStatus::Converged);
    CHECK((x - problem.star()).norm() <= 1e-6 * problem.star().norm());
    iterations[pre] = r.iterations;
  }
  MESSAGE("iterations: gamma I " << iterations[0] << ", metric " << iterations[1]);
  CHECK(iterations[1] <= 3);
  CHECK(iterations[0] > 3 * iterations[1]);
}
