// Volume term (engine/src/energy/terms/volume_term.hpp): the Assembler's value and gradient,
// central finite differences of gradient and exact Hessian, PSD of the projection.
#include "energy/objective.hpp"
#include "energy/terms/volume_term.hpp"
#include "support/term_checks.hpp"
#include "support/test_meshes.hpp"

#include <Eigen/Dense>
#include <doctest/doctest.h>

using namespace plateau;
using namespace plateau::engine;
using namespace plateau::engine::energy;
using namespace plateau::test;

namespace {

void check_term(const Model& model, const char* what) {
  CAPTURE(what);
  VolumeTerm term(model);
  const Eigen::VectorXd& x = model.mesh.x;
  Assembler assembler(model);
  Eigen::VectorXd gv(x.size());
  const double vol = assembler.evaluate(x, {nullptr, &gv, nullptr, false}).volume;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(x.size());
  CHECK(term.value_gradient(x, 1.0, &g) == doctest::Approx(vol).epsilon(1e-12));
  CHECK((g - gv).cwiseAbs().maxCoeff() <= 1e-13 * gv.cwiseAbs().maxCoeff());
  CHECK(gradient_fd_error(term, x, 1e-6) <= 1e-7);
  CHECK(hessian_vector_fd_error(term, x, 1e-5, 4, 5) <= 1e-6);
  CHECK(projected_min_eigen_ratio(term, x, 1.0) >= -1e-12);
  CHECK(projected_min_eigen_ratio(term, x, -2.5) >= -1e-12);
}

}  // namespace

TEST_CASE("volume term: acute and obtuse triangles (open, closed by a cone) match finite differences") {
  check_term(triangle_model(50.0), "acute");
  check_term(triangle_model(140.0), "obtuse");
}

TEST_CASE("volume term: random open and closed meshes match finite differences") {
  check_term(free_model(jittered_grid(5, 0.4, 0.3, 9)), "open jittered grid with cones");
  Mesh sphere = icosphere(1, 1.3);
  sphere.x = jitter(sphere.x, 0.05, 2);
  check_term(free_model(sphere), "closed jittered icosphere");
}

TEST_CASE("volume term: the exact Hessian is indefinite; its projection is PSD and differs") {
  Mesh sphere = icosphere(1, 1.0);
  const Model model = free_model(sphere);
  CHECK(VolumeTerm(model).value(model.mesh.x) > 0.0);
  VolumeTerm term(model);
  double h[81];
  term.element_hessian(model.mesh.x, 3, 1.0, HessianKind::Exact, h);
  const Eigen::Map<Eigen::Matrix<double, 9, 9, Eigen::RowMajor>> H(h);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> es(H);
  // Zero diagonal blocks, so zero trace: a non-zero Hessian has eigenvalues of both signs.
  CHECK(std::abs(H.trace()) <= 1e-15);
  CHECK(es.eigenvalues().minCoeff() < -1e-3);
  CHECK(es.eigenvalues().maxCoeff() > 1e-3);
  double p[81];
  term.element_hessian(model.mesh.x, 3, 1.0, HessianKind::Projected, p);
  const Eigen::Map<Eigen::Matrix<double, 9, 9, Eigen::RowMajor>> P(p);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> ep(P);
  CHECK(ep.eigenvalues().minCoeff() >= -1e-14);
  CHECK(ep.eigenvalues().maxCoeff() == doctest::Approx(es.eigenvalues().maxCoeff()));
}
