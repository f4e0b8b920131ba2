// Boundary spacing term (engine/src/energy/terms/boundary_spacing_term.hpp): w sum L^3 / 12 over
// sliding boundary edges, with the solver's default weight; finite differences and PSD.
#include "energy/terms/boundary_spacing_term.hpp"
#include "support/term_checks.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

using namespace plateau;
using namespace plateau::engine;
using namespace plateau::engine::energy;
using namespace plateau::test;

namespace {

// Every boundary vertex slides on curve 0, except vertex `pinned`.
Model sliding_model(Mesh mesh, int pinned) {
  Model model = free_model(std::move(mesh));
  const Topology topo = build_topology(model.mesh);
  for (const BoundaryHalfedge& h : topo.boundary) {
    model.constraints[h.from].kind = VertexKind::OnCurve;
    model.constraints[h.from].curve = 0;
  }
  if (pinned >= 0) model.constraints[pinned].kind = VertexKind::Pinned;
  return model;
}

void check_term(const Model& model, const char* what) {
  CAPTURE(what);
  BoundarySpacingTerm term(model);
  const Eigen::VectorXd& x = model.mesh.x;
  CHECK(term.num_elements() > 0);
  CHECK(gradient_fd_error(term, x, 1e-6) <= 1e-7);
  CHECK(hessian_vector_fd_error(term, x, 1e-5, 4, 1) <= 1e-6);
  CHECK(projected_min_eigen_ratio(term, x, 1.0) >= -1e-12);
  CHECK(projected_min_eigen_ratio(term, x, -1.0) >= -1e-12);
}

}  // namespace

TEST_CASE("boundary spacing term: acute and obtuse triangles match finite differences") {
  check_term(sliding_model(triangle_model(60.0).mesh, -1), "acute");
  check_term(sliding_model(triangle_model(130.0).mesh, 0), "obtuse, one corner pinned");
}

TEST_CASE("boundary spacing term: a random mesh; the weight is 2 N h; pinned-pinned edges drop") {
  const Model model = sliding_model(jittered_grid(5, 0.4, 0.3, 12), 0);
  check_term(model, "jittered grid");
  BoundarySpacingTerm term(model);
  const Topology topo = build_topology(model.mesh);
  // Every boundary edge slides at one end at least (one vertex pinned), so all count.
  CHECK(term.num_elements() == static_cast<int>(topo.boundary.size()));
  double length = 0.0, cubes = 0.0;
  for (const BoundaryHalfedge& h : topo.boundary) {
    const double l = (model.mesh.point(h.from) - model.mesh.point(h.to)).norm();
    length += l;
    cubes += l * l * l;
  }
  const double w = 2.0 * model.mesh.num_vertices() * length / topo.boundary.size();
  CHECK(term.spacing_weight() == doctest::Approx(w).epsilon(1e-14));
  CHECK(term.value(model.mesh.x) == doctest::Approx(w * cubes / 12.0).epsilon(1e-13));
  CHECK(BoundarySpacingTerm(model, 3.0).spacing_weight() == 3.0);
  // No sliding vertex: no term.
  const Model fixed = free_model(jittered_grid(4, 0.2, 0.1, 1));
  CHECK(BoundarySpacingTerm(fixed).num_elements() == 0);
  CHECK(BoundarySpacingTerm(fixed).spacing_weight() == 0.0);
}

TEST_CASE("contact spacing energy: central differences, >= 0, zero with no gradient at even spacing") {
  // A loop of 9 edges through jittered points on an ellipse, weight 3.
  const int n = 9;
  Eigen::VectorXd x(3 * n);
  std::vector<std::array<int, 2>> loop;
  for (int k = 0; k < n; ++k) {
    const double s = 2.0 * 3.14159265358979323846 * k / n + 0.2 * std::sin(3.0 * k + 1.0);
    x.segment<3>(3 * k) = Vec3(1.5 * std::cos(s), std::sin(s), 0.1 * std::cos(2.0 * k));
    loop.push_back({k, (k + 1) % n});
  }
  const double w = 3.0;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(3 * n);
  const double f = contact_spacing_energy(x, loop, w, &g);
  CHECK(f > 0.0);
  double worst = 0.0;
  const double eps = 1e-6;
  for (int i = 0; i < 3 * n; ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp[i] += eps;
    xm[i] -= eps;
    const double fd = (contact_spacing_energy(xp, loop, w, nullptr) -
                       contact_spacing_energy(xm, loop, w, nullptr)) / (2.0 * eps);
    worst = std::max(worst, std::abs(fd - g[i]));
  }
  CAPTURE(g.norm());
  CHECK(worst <= 1e-7 * std::max(1.0, g.norm()));
  // Evenly spaced loops of any size: zero energy and zero gradient (no pull on the line).
  for (double radius : {0.5, 2.0}) {
    Eigen::VectorXd y(3 * n);
    for (int k = 0; k < n; ++k) {
      const double s = 2.0 * 3.14159265358979323846 * k / n;
      y.segment<3>(3 * k) = Vec3(radius * std::cos(s), radius * std::sin(s), 0.0);
    }
    Eigen::VectorXd gy = Eigen::VectorXd::Zero(3 * n);
    CHECK(std::abs(contact_spacing_energy(y, loop, w, &gy)) <= 1e-12 * radius * radius * radius);
    CHECK(gy.norm() <= 1e-12);
  }
}
