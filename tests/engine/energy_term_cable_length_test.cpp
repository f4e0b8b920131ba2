// Cable length term (engine/src/energy/terms/cable_length_term.hpp): CableLengths' value and
// gradient, central finite differences of gradient and exact Hessian, PSD projection.
#include "energy/constraints.hpp"
#include "energy/terms/cable_length_term.hpp"
#include "plateau/engine/errors.hpp"
#include "support/term_checks.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

using namespace plateau;
using namespace plateau::engine;
using namespace plateau::engine::energy;
using namespace plateau::test;

namespace {

// Every boundary vertex is on cable 0.
Model cable_model(Mesh mesh) {
  Model model = free_model(std::move(mesh));
  const Topology topo = build_topology(model.mesh);
  for (const BoundaryHalfedge& h : topo.boundary) {
    model.constraints[h.from].kind = VertexKind::Cable;
    model.constraints[h.from].cable = 0;
  }
  model.cables.resize(1);
  return model;
}

void check_term(const Model& model, const char* what) {
  CAPTURE(what);
  CableLengthTerm term(model, 0);
  const Eigen::VectorXd& x = model.mesh.x;
  const CableLengths all(model);
  Eigen::VectorXd lengths;
  Eigen::MatrixXd grads;
  all.evaluate(x, lengths, &grads);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(x.size());
  CHECK(term.value_gradient(x, 1.0, &g) == doctest::Approx(lengths[0]).epsilon(1e-13));
  CHECK((g - grads.col(0)).cwiseAbs().maxCoeff() <= 1e-13);
  CHECK(gradient_fd_error(term, x, 1e-6) <= 1e-7);
  CHECK(hessian_vector_fd_error(term, x, 1e-5, 4, 2) <= 1e-6);
  CHECK(projected_min_eigen_ratio(term, x, 1.0) >= -1e-12);
  CHECK(projected_min_eigen_ratio(term, x, -0.5) >= -1e-12);
}

}  // namespace

TEST_CASE("cable length term: acute and obtuse triangles match finite differences") {
  check_term(cable_model(triangle_model(60.0).mesh), "acute");
  check_term(cable_model(triangle_model(130.0).mesh), "obtuse");
}

TEST_CASE("cable length term: a random mesh matches finite differences; a missing cable is refused") {
  const Model model = cable_model(jittered_grid(5, 0.4, 0.3, 17));
  check_term(model, "jittered grid");
  CHECK_THROWS_AS(CableLengthTerm(model, 1), InvalidInput);
  // The exact Hessian is PSD already: the projection leaves it as it is.
  CableLengthTerm term(model, 0);
  double h[81], p[81];
  term.element_hessian(model.mesh.x, 2, 1.0, HessianKind::Exact, h);
  term.element_hessian(model.mesh.x, 2, 1.0, HessianKind::Projected, p);
  double diff = 0.0;
  for (int i = 0; i < 81; ++i) diff = std::max(diff, std::abs(h[i] - p[i]));
  CHECK(diff <= 1e-12);
}
