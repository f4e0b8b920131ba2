#include "support/term_checks.hpp"

#include "energy/terms/term_sum.hpp"
#include "support/test_meshes.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>

namespace plateau::test {

using engine::energy::HessianKind;
using engine::energy::Term;

namespace {

Eigen::VectorXd gradient(Term& term, const Eigen::VectorXd& x) {
  Eigen::VectorXd g = Eigen::VectorXd::Zero(x.size());
  term.value_gradient(x, 1.0, &g);
  return g;
}

double scale_of(const Eigen::VectorXd& x) {
  const double s = x.cwiseAbs().mean();
  return s > 0.0 ? s : 1.0;
}

}  // namespace

double gradient_fd_error(Term& term, const Eigen::VectorXd& x, double eps) {
  const Eigen::VectorXd g = gradient(term, x);
  const double h = eps * scale_of(x);
  Eigen::VectorXd xp = x;
  double worst = 0.0;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    xp[i] = x[i] + h;
    const double fp = term.value(xp);
    xp[i] = x[i] - h;
    const double fm = term.value(xp);
    xp[i] = x[i];
    worst = std::max(worst, std::abs(g[i] - (fp - fm) / (2.0 * h)));
  }
  const double gmax = g.cwiseAbs().maxCoeff();
  return gmax > 0.0 ? worst / gmax : worst;
}

double hessian_vector_fd_error(Term& term, const Eigen::VectorXd& x, double eps, int trials,
                               std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double h = eps * scale_of(x);
  double worst = 0.0;
  for (int t = 0; t < trials; ++t) {
    Eigen::VectorXd v(x.size());
    for (Eigen::Index i = 0; i < v.size(); ++i) v[i] = u(rng);
    Eigen::VectorXd hv = Eigen::VectorXd::Zero(x.size());
    term.hessian_vector(x, v, 1.0, HessianKind::Exact, hv);
    const Eigen::VectorXd fd = (gradient(term, x + h * v) - gradient(term, x - h * v)) / (2.0 * h);
    const double norm = hv.norm();
    worst = std::max(worst, norm > 0.0 ? (hv - fd).norm() / norm : fd.norm());
  }
  return worst;
}

double projected_min_eigen_ratio(Term& term, const Eigen::VectorXd& x, double w) {
  double worst = 1.0;
  double h[81];
  for (int e = 0; e < term.num_elements(); ++e) {
    term.element_hessian(x, e, w, HessianKind::Projected, h);
    const Eigen::Map<Eigen::Matrix<double, 9, 9, Eigen::RowMajor>> m(h);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> es(m);
    const double top = es.eigenvalues().cwiseAbs().maxCoeff();
    if (top > 0.0) worst = std::min(worst, es.eigenvalues().minCoeff() / top);
    if ((m - m.transpose()).cwiseAbs().maxCoeff() > 1e-13 * std::max(top, 1e-300))
      worst = std::min(worst, -1.0);  // not symmetric
  }
  // The assembled matrix through TermSum's fixed pattern (a non-owning wrapper around `term`).
  struct Ref final : Term {
    explicit Ref(Term& t) : t_(t) {}
    std::string name() const override { return t_.name(); }
    int num_vertices() const override { return t_.num_vertices(); }
    double value_gradient(const Eigen::VectorXd& y, double wt, Eigen::VectorXd* g) override {
      return t_.value_gradient(y, wt, g);
    }
    int num_elements() const override { return t_.num_elements(); }
    engine::energy::Stencil element(int e) const override { return t_.element(e); }
    bool has_exact_hessian() const override { return t_.has_exact_hessian(); }
    void element_hessian(const Eigen::VectorXd& y, int e, double wt, HessianKind k,
                         double* out) const override {
      t_.element_hessian(y, e, wt, k, out);
    }
    Term& t_;
  };
  engine::energy::TermSum sum(term.num_vertices());
  sum.add(std::make_unique<Ref>(term), w);
  const Eigen::MatrixXd dense(sum.hessian(x, HessianKind::Projected));
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(dense);
  const double top = es.eigenvalues().cwiseAbs().maxCoeff();
  if (top > 0.0) worst = std::min(worst, es.eigenvalues().minCoeff() / top);
  if ((dense - dense.transpose()).cwiseAbs().maxCoeff() > 1e-13 * std::max(top, 1e-300))
    worst = std::min(worst, -1.0);  // not symmetric
  return worst;
}

Eigen::VectorXd jitter(const Eigen::VectorXd& x, double amount, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-amount, amount);
  Eigen::VectorXd y = x;
  for (Eigen::Index i = 0; i < y.size(); ++i) y[i] += u(rng);
  return y;
}

engine::Model triangle_model(double degrees) {
  const double a = degrees * 3.14159265358979323846 / 180.0;
  Mesh mesh;
  mesh.x.resize(9);
  // a at (0.1, 0.2, 0.3), edges of lengths 1 and 0.8 at angle `degrees`, tilted out of z = 0.
  mesh.x << 0.1, 0.2, 0.3, 1.1, 0.25, 0.35, 0.1 + 0.8 * std::cos(a), 0.2 + 0.8 * std::sin(a), 0.2;
  mesh.faces = {{0, 1, 2}};
  return free_model(std::move(mesh));
}

}  // namespace plateau::test
