// TermSum and ReducedHessian (engine/src/energy/terms/term_sum.hpp): weighted sums of value,
// gradient and Hessian; the fixed-pattern assembly equals the element-wise products; the
// reduced Hessian is N^T H N.
#include "energy/terms/area_term.hpp"
#include "energy/terms/ecvt_term.hpp"
#include "energy/terms/term_sum.hpp"
#include "energy/terms/volume_term.hpp"
#include "plateau/engine/errors.hpp"
#include "support/term_checks.hpp"
#include "support/test_meshes.hpp"

#include <Eigen/Dense>
#include <doctest/doctest.h>
#include <omp.h>

#include <memory>
#include <stdexcept>

using namespace plateau;
using namespace plateau::engine;
using namespace plateau::engine::energy;
using namespace plateau::test;

TEST_CASE("term sum: area - 0.7 Vol, value, gradient and both Hessian kinds") {
  Mesh mesh = jittered_grid(5, 0.4, 0.3, 5);
  const Model model = free_model(mesh);
  const Eigen::VectorXd& x = model.mesh.x;
  TermSum sum(model.mesh.num_vertices());
  sum.add(std::make_unique<AreaTerm>(model.mesh), 1.0);
  sum.add(std::make_unique<VolumeTerm>(model), -0.7);
  CHECK(sum.has_exact_hessian());
  AreaTerm area(model.mesh);
  VolumeTerm volume(model);
  Eigen::VectorXd g, ga = Eigen::VectorXd::Zero(x.size()), gv = Eigen::VectorXd::Zero(x.size());
  const double f = sum.value_gradient(x, &g);
  const double a = area.value_gradient(x, 1.0, &ga), v = volume.value_gradient(x, 1.0, &gv);
  CHECK(f == doctest::Approx(a - 0.7 * v).epsilon(1e-14));
  CHECK((g - (ga - 0.7 * gv)).cwiseAbs().maxCoeff() <= 1e-14);

  const Eigen::VectorXd u = jitter(Eigen::VectorXd::Zero(x.size()), 1.0, 4);
  for (HessianKind kind : {HessianKind::Exact, HessianKind::Projected}) {
    Eigen::VectorXd hv;
    sum.hessian_vector(x, u, kind, hv);
    const Eigen::SparseMatrix<double>& H = sum.hessian(x, kind);
    CHECK((H * u - hv).norm() <= 1e-13 * hv.norm());
    CHECK(Eigen::MatrixXd(H).isApprox(Eigen::MatrixXd(H).transpose(), 1e-14));
    // Refilling the same pattern at another state gives that state's Hessian.
    const Eigen::VectorXd y = jitter(x, 0.01, 9);
    sum.hessian_vector(y, u, kind, hv);
    CHECK((sum.hessian(y, kind) * u - hv).norm() <= 1e-13 * hv.norm());
  }
  // The Exact sum is the sum of the exact term Hessian-vector products.
  Eigen::VectorXd hv, h1 = Eigen::VectorXd::Zero(x.size());
  sum.hessian_vector(x, u, HessianKind::Exact, hv);
  area.hessian_vector(x, u, 1.0, HessianKind::Exact, h1);
  volume.hessian_vector(x, u, -0.7, HessianKind::Exact, h1);
  CHECK((hv - h1).norm() <= 1e-14 * hv.norm());
}

TEST_CASE("term sum: the reduced Hessian along fixed directions is N^T H N") {
  Mesh sphere = icosphere(1, 1.0);
  sphere.x = jitter(sphere.x, 0.03, 3);
  const Model model = free_model(sphere);
  const int n = model.mesh.num_vertices();
  TermSum sum(n);
  sum.add(std::make_unique<AreaTerm>(model.mesh), 1.0);
  sum.add(std::make_unique<VolumeTerm>(model), -2.0);
  // Every third vertex held; the others move along random unit directions.
  std::vector<int> unknown(n, -1);
  int k = 0;
  for (int v = 0; v < n; ++v)
    if (v % 3 != 0) unknown[v] = k++;
  const Eigen::VectorXd dirs = jitter(Eigen::VectorXd::Zero(3 * n), 1.0, 10);
  Eigen::MatrixXd N = Eigen::MatrixXd::Zero(3 * n, k);
  for (int v = 0; v < n; ++v)
    if (unknown[v] >= 0) N.block<3, 1>(3 * v, unknown[v]) = dirs.segment<3>(3 * v);
  ReducedHessian reduced(sum, unknown, k);
  for (HessianKind kind : {HessianKind::Exact, HessianKind::Projected}) {
    const Eigen::MatrixXd H(sum.hessian(model.mesh.x, kind));
    const Eigen::MatrixXd K(reduced.assemble(sum, model.mesh.x, dirs, kind));
    const Eigen::MatrixXd ref = N.transpose() * H * N;
    CHECK((K - ref).cwiseAbs().maxCoeff() <= 1e-13 * ref.cwiseAbs().maxCoeff());
  }
}

TEST_CASE("term sum: an exact Hessian is refused with ECVT, mismatched terms are refused") {
  const Model model = free_model(jittered_grid(4, 0.2, 0.1, 2));
  TermSum sum(model.mesh.num_vertices());
  sum.add(std::make_unique<EcvtTerm>(model), 1.0);
  sum.add(std::make_unique<VolumeTerm>(model), 0.3);
  CHECK_FALSE(sum.has_exact_hessian());
  CHECK_THROWS_AS(sum.hessian(model.mesh.x, HessianKind::Exact), std::logic_error);
  const Eigen::SparseMatrix<double>& P = sum.hessian(model.mesh.x, HessianKind::Projected);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es{Eigen::MatrixXd(P)};
  CHECK(es.eigenvalues().minCoeff() >= -1e-12 * es.eigenvalues().maxCoeff());
  const Model other = free_model(jittered_grid(3, 0.2, 0.1, 2));
  CHECK_THROWS_AS(sum.add(std::make_unique<AreaTerm>(other.mesh), 1.0), InvalidInput);
}

TEST_CASE("term sum: the assembly is reproducible, and the Hessian the same for any thread count") {
  // 5120 faces: above the parallel thresholds of the face loop and of the Hessian chunks.
  Mesh sphere = icosphere(4, 1.0);
  sphere.x = jitter(sphere.x, 0.002, 12);
  const Model model = free_model(sphere);
  TermSum sum(model.mesh.num_vertices());
  sum.add(std::make_unique<AreaTerm>(model.mesh), 1.0);
  sum.add(std::make_unique<VolumeTerm>(model), -2.0);
  const int threads = omp_get_max_threads();
  Eigen::VectorXd g1, g2;
  const double f1 = sum.value_gradient(model.mesh.x, &g1);
  const double f2 = sum.value_gradient(model.mesh.x, &g2);
  CHECK(f1 == f2);
  CHECK(g1 == g2);
  omp_set_num_threads(2);
  const Eigen::SparseMatrix<double> h2 = sum.hessian(model.mesh.x, HessianKind::Projected);
  omp_set_num_threads(1);
  const Eigen::SparseMatrix<double> h1 = sum.hessian(model.mesh.x, HessianKind::Projected);
  omp_set_num_threads(threads);
  REQUIRE(h1.nonZeros() == h2.nonZeros());
  bool same = true;
  for (Eigen::Index i = 0; i < h1.nonZeros(); ++i) same = same && h1.valuePtr()[i] == h2.valuePtr()[i];
  CHECK(same);
}
