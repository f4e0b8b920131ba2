// Body volume term (engine/src/energy/terms/body_volume_term.hpp): BodyVolumes' values and
// gradients per body, central finite differences of gradient and exact Hessian, PSD projection.
#include "energy/constraints.hpp"
#include "energy/terms/body_volume_term.hpp"
#include "energy/terms/volume_term.hpp"
#include "plateau/engine/errors.hpp"
#include "support/term_checks.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

using namespace plateau;
using namespace plateau::engine;
using namespace plateau::engine::energy;
using namespace plateau::test;

namespace {

// An open sheet between body 0 (inside) and body 1 (outside): both bodies' chains are open, so
// both are closed by cones; body 1 sees every face reversed.
Model sheet_cluster(Mesh mesh) {
  Model model = free_model(std::move(mesh));
  model.face_bodies.assign(model.mesh.faces.size(), {0, 1});
  model.bodies.resize(2);
  return model;
}

void check_body(const Model& model, int body, const char* what) {
  CAPTURE(what);
  CAPTURE(body);
  BodyVolumeTerm term(model, body);
  const Eigen::VectorXd& x = model.mesh.x;
  const BodyVolumes all(model);
  Eigen::VectorXd volumes;
  Eigen::MatrixXd grads;
  all.evaluate(x, volumes, &grads);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(x.size());
  CHECK(term.value_gradient(x, 1.0, &g) == doctest::Approx(volumes[body]).epsilon(1e-12));
  CHECK((g - grads.col(body)).cwiseAbs().maxCoeff() <= 1e-13 * grads.col(body).cwiseAbs().maxCoeff());
  CHECK(gradient_fd_error(term, x, 1e-6) <= 1e-7);
  CHECK(hessian_vector_fd_error(term, x, 1e-5, 4, 3) <= 1e-6);
  CHECK(projected_min_eigen_ratio(term, x, 1.0) >= -1e-12);
  CHECK(projected_min_eigen_ratio(term, x, -1.0) >= -1e-12);
}

}  // namespace

TEST_CASE("body volume term: acute and obtuse triangles match finite differences") {
  for (double deg : {60.0, 135.0}) {
    const Model model = sheet_cluster(triangle_model(deg).mesh);
    check_body(model, 0, deg < 90.0 ? "acute" : "obtuse");
    check_body(model, 1, deg < 90.0 ? "acute" : "obtuse");
  }
}

TEST_CASE("body volume term: a random open sheet between two bodies matches finite differences") {
  const Model model = sheet_cluster(jittered_grid(5, 0.4, 0.3, 21));
  check_body(model, 0, "jittered sheet");
  check_body(model, 1, "jittered sheet");
  BodyVolumeTerm b0(model, 0), b1(model, 1);
  CHECK(b0.value(model.mesh.x) == doctest::Approx(-b1.value(model.mesh.x)));
}

TEST_CASE("body volume term: a closed body is the enclosed volume; a missing body is refused") {
  Mesh sphere = icosphere(1, 1.0);
  sphere.x = jitter(sphere.x, 0.05, 8);
  Model model = free_model(sphere);
  const Model plain = model;
  model.face_bodies.assign(model.mesh.faces.size(), {0, -1});
  model.bodies.resize(1);
  check_body(model, 0, "closed jittered icosphere");
  CHECK(BodyVolumeTerm(model, 0).value(model.mesh.x) ==
        doctest::Approx(VolumeTerm(plain).value(plain.mesh.x)).epsilon(1e-13));
  CHECK_THROWS_AS(BodyVolumeTerm(model, 1), InvalidInput);
}
