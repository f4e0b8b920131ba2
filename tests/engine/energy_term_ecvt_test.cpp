// ECVT term (engine/src/energy/terms/ecvt_term.hpp): the fused kernel's value and gradient as a
// term, checked by central finite differences; its Hessian surrogate is PSD, has translations in
// its kernel and the Lloyd scale 2 N m_a on an equilateral face.
#include "energy/ecvt_stencil.hpp"
#include "energy/terms/ecvt_term.hpp"
#include "support/term_checks.hpp"
#include "support/test_meshes.hpp"

#include <Eigen/Dense>
#include <doctest/doctest.h>

#include <cmath>
#include <stdexcept>
#include <string>

using namespace plateau;
using namespace plateau::engine;
using namespace plateau::engine::energy;
using namespace plateau::test;

namespace {

void check_term(const Model& model, const char* what) {
  CAPTURE(what);
  EcvtTerm term(model);
  const Eigen::VectorXd& x = model.mesh.x;
  double sum = 0.0;
  for (const Face& t : model.mesh.faces)
    sum += ecvt_triangle(model.mesh.point(t[0]), model.mesh.point(t[1]), model.mesh.point(t[2])).energy;
  CHECK(term.value(x) == doctest::Approx(model.mesh.num_vertices() * sum).epsilon(1e-12));
  CHECK(gradient_fd_error(term, x, 1e-6) <= 1e-7);
  CHECK(projected_min_eigen_ratio(term, x, 1.0) >= -1e-12);
  CHECK(projected_min_eigen_ratio(term, x, -1.0) >= -1e-12);
  CHECK_FALSE(term.has_exact_hessian());
  double h[81];
  CHECK_THROWS_AS(term.element_hessian(x, 0, 1.0, HessianKind::Exact, h), std::logic_error);
}

}  // namespace

TEST_CASE("ecvt term: acute and obtuse triangles match finite differences") {
  check_term(triangle_model(65.0), "acute");
  check_term(triangle_model(120.0), "obtuse");
}

TEST_CASE("ecvt term: random meshes match finite differences, the surrogate is PSD") {
  check_term(free_model(jittered_grid(5, 0.4, 0.3, 4)), "jittered grid, many obtuse");
  Mesh sphere = icosphere(1, 1.0);
  sphere.x = jitter(sphere.x, 0.05, 6);
  check_term(free_model(sphere), "jittered icosphere");
}

TEST_CASE("ecvt term: the surrogate is a clamped cotangent Laplacian at half the Lloyd scale") {
  // Equilateral face of edge 1: S_T = sqrt(3)/4, N = 3; each corner's diagonal N S_T / 3 =
  // sqrt(3)/4, off-diagonals -sqrt(3)/8 (cot 60 / 2 = 1 / (2 sqrt 3) times N S_T / sqrt 3 = 3/4).
  Mesh mesh;
  mesh.x.resize(9);
  mesh.x << 0, 0, 0, 1, 0, 0, 0.5, std::sqrt(3.0) / 2.0, 0;
  mesh.faces = {{0, 1, 2}};
  const Model model = free_model(mesh);
  EcvtTerm term(model);
  double h[81];
  term.element_hessian(model.mesh.x, 0, 1.0, HessianKind::Projected, h);
  for (int k = 0; k < 3; ++k)
    for (int d = 0; d < 3; ++d) {
      CHECK(h[9 * (3 * k + d) + 3 * k + d] == doctest::Approx(std::sqrt(3.0) / 4.0));
      CHECK(h[9 * (3 * k + d) + 3 * ((k + 1) % 3) + d] == doctest::Approx(-std::sqrt(3.0) / 8.0));
    }
  // An obtuse face keeps non-negative weights: its obtuse corner's opposite edge gets none.
  const Model obtuse = triangle_model(130.0);
  EcvtTerm t2(obtuse);
  t2.element_hessian(obtuse.mesh.x, 0, 1.0, HessianKind::Projected, h);
  CHECK(h[9 * 3 + 6] == doctest::Approx(0.0));  // (b, c): opposite the obtuse corner a
  const Eigen::Map<Eigen::Matrix<double, 9, 9, Eigen::RowMajor>> H(h);
  Eigen::Matrix<double, 9, 1> t;
  t << 1, -2, 0.5, 1, -2, 0.5, 1, -2, 0.5;
  CHECK((H * t).norm() <= 1e-12 * H.norm());
}

TEST_CASE("ecvt term: the surrogate's curvature is within a small factor of the true one") {
  // Rayleigh quotients v.H v of the true Hessian (central differences of the exact gradient)
  // and of the surrogate, for random displacements of the interior vertices of a jittered flat
  // hexagonal patch: in the plane (the Lloyd direction) and out of it (the area direction, where
  // F_ECVT ~ sigma A^2 gives 2 sigma A times the Dirichlet form).
  Mesh mesh = hex_patch(6, 0.1);
  mesh.x = jitter(mesh.x, 0.015, 5);
  for (Eigen::Index i = 2; i < mesh.x.size(); i += 3) mesh.x[i] = 0.0;
  const Model model = free_model(mesh);
  const Topology topo = build_topology(model.mesh);
  std::vector<char> boundary(model.mesh.num_vertices(), 0);
  for (const BoundaryHalfedge& h : topo.boundary) boundary[h.from] = boundary[h.to] = 1;
  EcvtTerm term(model);
  const Eigen::VectorXd& x = model.mesh.x;
  const double eps = 1e-6;
  for (int plane = 0; plane < 2; ++plane) {
    double lo = 1e300, hi = 0.0;
    for (int trial = 0; trial < 4; ++trial) {
      Eigen::VectorXd v = jitter(Eigen::VectorXd::Zero(x.size()), 1.0, 100 + trial);
      for (int i = 0; i < model.mesh.num_vertices(); ++i) {
        if (boundary[i]) v.segment<3>(3 * i).setZero();
        if (plane == 0) v[3 * i + 2] = 0.0; else v.segment<2>(3 * i).setZero();
      }
      Eigen::VectorXd gp = Eigen::VectorXd::Zero(x.size()), gm = gp, hv = gp;
      term.value_gradient(x + eps * v, 1.0, &gp);
      term.value_gradient(x - eps * v, 1.0, &gm);
      const double exact = v.dot(gp - gm) / (2.0 * eps);
      term.hessian_vector(x, v, 1.0, HessianKind::Projected, hv);
      const double ratio = exact / v.dot(hv);
      lo = std::min(lo, ratio);
      hi = std::max(hi, ratio);
    }
    MESSAGE(std::string(plane == 0 ? "in-plane" : "normal") << " displacements: true / surrogate curvature "
                                                  << lo << " .. " << hi);
    // Measured 0.78-0.88 (in plane) and 1.1 (normal): within a factor 1.5 either way.
    CHECK(lo >= 1.0 / 1.5);
    CHECK(hi <= 1.5);
  }
}
