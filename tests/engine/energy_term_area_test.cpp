// True area term (engine/src/energy/terms/area_term.hpp): value, gradient and exact Hessian
// against central finite differences; the projected Hessian is PSD.
#include "energy/objective.hpp"
#include "energy/terms/area_term.hpp"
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
  AreaTerm term(model.mesh);
  const Eigen::VectorXd& x = model.mesh.x;
  Assembler assembler(model);
  Eigen::VectorXd ga(x.size());
  const double area = assembler.evaluate(x, {nullptr, nullptr, &ga, false}).area;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(x.size());
  CHECK(term.value_gradient(x, 1.0, &g) == doctest::Approx(area).epsilon(1e-13));
  CHECK((g - ga).cwiseAbs().maxCoeff() <= 1e-13 * ga.cwiseAbs().maxCoeff());
  CHECK(gradient_fd_error(term, x, 1e-6) <= 1e-7);
  CHECK(hessian_vector_fd_error(term, x, 1e-5, 4, 7) <= 1e-6);
  CHECK(projected_min_eigen_ratio(term, x, 1.0) >= -1e-12);
  CHECK(projected_min_eigen_ratio(term, x, -1.0) >= -1e-12);
}

}  // namespace

TEST_CASE("area term: acute and obtuse triangles match finite differences") {
  check_term(triangle_model(55.0), "acute");
  check_term(triangle_model(135.0), "obtuse");
}

TEST_CASE("area term: random meshes match finite differences, the projection is PSD") {
  check_term(free_model(jittered_grid(5, 0.4, 0.3, 3)), "jittered grid, many obtuse");
  Mesh sphere = icosphere(1, 1.0);
  sphere.x = jitter(sphere.x, 0.05, 11);
  check_term(free_model(sphere), "jittered icosphere");
}

TEST_CASE("area term: the exact Hessian is indefinite and the projection changes it") {
  const Model model = triangle_model(70.0);
  AreaTerm term(model.mesh);
  double h[81], p[81];
  term.element_hessian(model.mesh.x, 0, 1.0, HessianKind::Exact, h);
  term.element_hessian(model.mesh.x, 0, 1.0, HessianKind::Projected, p);
  const Eigen::Map<Eigen::Matrix<double, 9, 9, Eigen::RowMajor>> H(h), P(p);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> es(H);
  CHECK(es.eigenvalues().minCoeff() < -1e-3 * es.eigenvalues().maxCoeff());
  CHECK((H - P).norm() > 1e-3 * H.norm());
  // Rigid motions are in the kernel of both: a translation changes no area.
  Eigen::Matrix<double, 9, 1> t;
  t << 1, 2, 3, 1, 2, 3, 1, 2, 3;
  CHECK((H * t).norm() <= 1e-12 * H.norm() * t.norm());
  CHECK((P * t).norm() <= 1e-12 * P.norm() * t.norm());
}
