// Boundary spacing term (engine/src/energy/terms/boundary_spacing_term.hpp): w sum L^3 / 12 over
// sliding boundary edges, with the solver's default weight; finite differences and PSD.
#include "energy/terms/boundary_spacing_term.hpp"
#include "support/term_checks.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <cmath>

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
