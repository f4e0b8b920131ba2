// Contact lines in combination: a liquid bridge between two plates, a ring over a table, and a
// lone contact line placed by its defaults, solved end to end against analytic answers.
#include "plateau/engine/solver.hpp"

#include "initial/builders.hpp"
#include "remesh/contact_closure.hpp"
#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/process.hpp"
#include "plateau/engine/quality.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

using namespace plateau::engine;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Distance of each contact vertex from the z axis through the contact line's centroid, min and max.
std::pair<double, double> contact_radii(const Model& model, int surface) {
  Vec3 c = Vec3::Zero();
  int n = 0;
  for (int v = 0; v < model.mesh.num_vertices(); ++v)
    if (model.constraints[v].kind == VertexKind::OnSurface && model.constraints[v].surface == surface) {
      c += model.mesh.point(v);
      ++n;
    }
  c /= n;
  double lo = 1e300, hi = 0.0;
  for (int v = 0; v < model.mesh.num_vertices(); ++v)
    if (model.constraints[v].kind == VertexKind::OnSurface && model.constraints[v].surface == surface) {
      const Vec3 d = model.mesh.point(v) - c;
      const double r = std::hypot(d.x(), d.y());
      lo = std::min(lo, r);
      hi = std::max(hi, r);
    }
  return {lo, hi};
}

// The liquid bridge between the plates z = -h/2 (normal +z) and z = +h/2 (normal -z), the
// normals pointing into the gap, holding volume V; contact circles by their defaults.
Problem bridge(double h, double volume, int vertices) {
  Problem p;
  p.surface_boundaries.push_back({Surface::plane(Vec3(0, 0, -0.5 * h), Vec3::UnitZ()), {}, {}});
  p.surface_boundaries.push_back({Surface::plane(Vec3(0, 0, 0.5 * h), -Vec3::UnitZ()), {}, {}});
  p.control = {Control::Kind::Volume, volume};
  p.vertices = vertices;
  return p;
}

}  // namespace

TEST_CASE("contact: a liquid bridge between two plates is the cylinder of its volume") {
  // Free contact lines on non-wetting plates meet them at 90 deg; the CMC surface of revolution
  // spanning the gap h at 90 deg on both plates with volume V is the cylinder pi r^2 h = V:
  // h = 1, V = 2: r = sqrt(2 / pi) = 0.797885, area 2 pi r h = 5.013257.
  const Problem problem = bridge(1.0, 2.0, 700);
  const Model start = build_initial_model(problem);
  const Topology topo = build_topology(start.mesh);
  REQUIRE(topo.boundary_loops.size() == 2);
  REQUIRE(start.surfaces.size() == 2);
  Solver solver(start, problem);
  const SolveResult r = solver.run();
  REQUIRE(r.converged());
  const double radius = std::sqrt(2.0 / kPi), area = 2.0 * kPi * radius;
  REQUIRE(r.contacts.size() == 2);
  const auto [r0_lo, r0_hi] = contact_radii(r.model, 0);
  const auto [r1_lo, r1_hi] = contact_radii(r.model, 1);
  MESSAGE("bridge: N " << r.status.vertices << " area " << r.status.area << " rel "
                       << r.status.area / area - 1.0 << " volume " << r.status.volume
                       << " contact 0: " << r.contacts[0].mean_deg << " [" << r.contacts[0].min_deg
                       << ", " << r.contacts[0].max_deg << "] radius " << r.contacts[0].radius
                       << " contact 1: " << r.contacts[1].mean_deg << " [" << r.contacts[1].min_deg
                       << ", " << r.contacts[1].max_deg << "] radius " << r.contacts[1].radius
                       << " iterations " << r.status.iteration << " pressure " << r.pressure_measured);
  CHECK(std::abs(r.status.area / area - 1.0) < 3e-3);
  CHECK(std::abs(r.status.volume - 2.0) < 1e-9);
  CHECK(std::abs(enclosed_volume(r.model) - 2.0) < 1e-9);
  for (const ContactResult& c : r.contacts) {
    CHECK(std::abs(c.mean_deg - 90.0) < 1.0);
    CHECK(c.radius == doctest::Approx(radius).epsilon(0.005));
  }
  CHECK(r.contacts[0].surface == 0);
  CHECK(r.contacts[1].surface == 1);
  // Every contact vertex within 2 % of the radius (about a tenth of the edge length here, 0.2).
  CHECK(r0_lo > 0.98 * radius);
  CHECK(r0_hi < 1.02 * radius);
  CHECK(r1_lo > 0.98 * radius);
  CHECK(r1_hi < 1.02 * radius);
  // The contact lines stay on their plates.
  for (int v = 0; v < r.model.mesh.num_vertices(); ++v) {
    const VertexConstraint& c = r.model.constraints[v];
    if (c.kind == VertexKind::OnSurface)
      CHECK(std::abs(std::abs(r.model.mesh.point(v).z()) - 0.5) < 1e-12);
  }
  // A cylinder's p = 2H = 1 / r.
  CHECK(r.pressure_measured == doctest::Approx(1.0 / radius).epsilon(0.03));
}

TEST_CASE("contact: a ring over a table spans half a catenoid") {
  // The ring of radius cosh 0.6 at z = 0.6 over the table z = 0, t = 0: the minimal surface
  // meeting the table at 90 deg is the half catenoid r = cosh z, whose neck (radius 1) is the
  // contact circle; area pi (1.2 + sinh 1.2) / 2 = 4.256012.
  Problem problem;
  problem.boundaries.push_back(Curve::circle(Vec3(0, 0, 0.6), Vec3::UnitZ(), std::cosh(0.6)));
  problem.surface_boundaries.push_back({Surface::plane(Vec3::Zero(), Vec3::UnitZ()), {}, {}});
  problem.control = {Control::Kind::T, 0.0};
  problem.vertices = 900;
  Solver solver(build_initial_model(problem), problem);
  const SolveResult r = solver.run();
  REQUIRE(r.converged());
  const double area = kPi * (1.2 + std::sinh(1.2)) / 2.0;
  REQUIRE(r.contacts.size() == 1);
  const ContactResult& c = r.contacts[0];
  const auto [lo, hi] = contact_radii(r.model, 0);
  MESSAGE("half catenoid: N " << r.status.vertices << " area " << r.status.area << " rel "
                              << r.status.area / area - 1.0 << " contact " << c.mean_deg << " ["
                              << c.min_deg << ", " << c.max_deg << "] radius " << c.radius << " ["
                              << lo << ", " << hi << "] iterations " << r.status.iteration << " " << r.message);
  CHECK(std::abs(r.status.area / area - 1.0) < 3e-3);
  CHECK(std::abs(c.radius - 1.0) < 5e-3);
  // Every contact vertex within 1.5 % (a tenth of the edge length, 0.15).
  CHECK(lo > 0.985);
  CHECK(hi < 1.015);
  // The polish makes it the discrete minimal surface (the ECVT optimum's neck sits wide).
  REQUIRE(r.polish);
  CHECK(r.polish->converged);
  CHECK(std::abs(c.mean_deg - 90.0) < 1.0);
}

TEST_CASE("contact: an on_surface boundary with only a volume starts from the hemisphere's circle") {
  // No center, no radius: the circle under the origin's projection onto the plane, with the
  // radius of the hemisphere of the volume, (3 V / 2 pi)^(1/3); V = 1.5: r = 0.894700, area
  // 2 pi r^2 = 5.029578 once solved.
  Problem problem;
  const Vec3 normal = Vec3(0.2, -0.1, 1.0).normalized();
  const Vec3 point(0.4, 0.3, -0.7);
  problem.surface_boundaries.push_back({Surface::plane(point, normal), {}, {}});
  problem.control = {Control::Kind::Volume, 1.5};
  problem.vertices = 700;
  const double radius = std::cbrt(3.0 * 1.5 / (2.0 * kPi));
  const Model start = build_initial_model(problem);
  const Vec3 foot = -(-point).dot(normal) * normal;  // the origin's projection onto the plane
  {
    const Topology topo = build_topology(start.mesh);
    REQUIRE(topo.boundary_loops.size() == 1);
    double lo = 1e300, hi = 0.0;
    for (int v : topo.boundary_loops[0]) {
      const double d = (start.mesh.point(v) - foot).norm();
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
    CHECK(lo == doctest::Approx(radius).epsilon(1e-9));
    CHECK(hi == doctest::Approx(radius).epsilon(1e-9));
  }
  Solver solver(start, problem);
  const SolveResult r = solver.run();
  REQUIRE(r.converged());
  const double area = 2.0 * kPi * radius * radius;
  MESSAGE("default hemisphere: area " << r.status.area << " rel " << r.status.area / area - 1.0
                                      << " volume " << r.status.volume << " contact "
                                      << r.contacts.at(0).mean_deg);
  CHECK(std::abs(r.status.area / area - 1.0) < 3e-3);
  CHECK(std::abs(r.status.volume - 1.5) < 1e-9);
}

TEST_CASE("contact: defaults and refusals of contact lines in combination") {
  const auto field = [](const Problem& p) {
    try {
      build_initial_model(p);
    } catch (const InvalidInput& e) {
      return e.field();
    }
    return std::string("(none)");
  };
  // Two plates: the defaults place both circles on the axis, with the cylinder of the volume.
  {
    const Problem p = bridge(2.0, 3.0, 300);
    const std::vector<detail::ContactStart> s = detail::resolve_contact_circles(p);
    REQUIRE(s.size() == 2);
    CHECK((s[0].center - Vec3(0, 0, -1)).norm() < 1e-15);
    CHECK((s[1].center - Vec3(0, 0, 1)).norm() < 1e-15);
    CHECK(s[0].radius == doctest::Approx(std::sqrt(3.0 / (2.0 * kPi))));
  }
  // A plate whose normal points away from the other one: the film cannot rest on it.
  {
    Problem p = bridge(1.0, 2.0, 300);
    p.surface_boundaries[1].surface = Surface::plane(Vec3(0, 0, 0.5), Vec3::UnitZ());
    CHECK(field(p) == "/boundaries/1/surface");
  }
  // A ring under the table.
  {
    Problem p;
    p.boundaries.push_back(Curve::circle(Vec3(0, 0, -0.6), Vec3::UnitZ(), 1.0));
    p.surface_boundaries.push_back({Surface::plane(Vec3::Zero(), Vec3::UnitZ()), {}, {}});
    CHECK(field(p) == "/surface_boundaries/0/surface");
    // Paired with a ring, the contact circle takes the ring's radius under its centre.
    const std::vector<detail::ContactStart> s = detail::resolve_contact_circles(p);
    CHECK((s[0].center - Vec3::Zero()).norm() < 1e-15);
    CHECK(s[0].radius == 1.0);
    p.surface_boundaries[0].radius = -1.0;
    CHECK(field(p) == "/surface_boundaries/0/radius");
  }
  // Three loops have no automatic initial surface.
  {
    Problem p = bridge(1.0, 2.0, 300);
    p.boundaries.push_back(Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 1.0));
    CHECK(field(p) == "/boundaries");
  }
  // Curved supports keep the default circle below 0.8 of their radius.
  {
    Problem p;
    p.surface_boundaries.push_back({Surface::sphere(Vec3(0, 0, -1), 1.0), {}, {}});
    p.control = {Control::Kind::Volume, 10.0};
    CHECK(detail::resolve_contact_circles(p)[0].radius == doctest::Approx(0.8));
    CHECK((detail::resolve_contact_circles(p)[0].center - Vec3::Zero()).norm() < 1e-15);
  }
}

TEST_CASE("contact: a bridge whose plates move apart stays the cylinder of its volume") {
  // The plates move apart from h = 1 to h = 1.6 in steps of 0.2 with V = 2 held, each step
  // warm-started from the last: while h < (2 pi)^(1/3) = 1.845 (h < pi r, the stability limit of
  // a bridge with free contact lines) each step is the cylinder pi r^2 h = V.
  Problem problem = bridge(1.0, 2.0, 500);
  BoundaryProcess process;
  process.supports_to = {Surface::plane(Vec3(0, 0, -0.8), Vec3::UnitZ()),
                         Surface::plane(Vec3(0, 0, 0.8), -Vec3::UnitZ())};
  process.steps = 3;
  problem.process = process;
  std::vector<Model> last(4);
  const ProcessResult pr = solve_process(
      build_initial_model(problem), problem, SolverOptions{},
      [&](int step, const Model& m, const IterationStatus&) { last[step] = m; });
  REQUIRE(pr.steps_done == 3);
  REQUIRE(pr.result.converged());
  last[3] = pr.result.model;  // the last step is polished
  for (int k = 0; k <= 3; ++k) {
    const double h = 1.0 + 0.2 * k, radius = std::sqrt(2.0 / (kPi * h));
    const Model& m = last[k];
    REQUIRE(m.mesh.num_vertices() > 0);
    Vec3 c = Vec3::Zero();
    for (int v = 0; v < m.mesh.num_vertices(); ++v) c += m.mesh.point(v);
    c /= m.mesh.num_vertices();
    double lo = 1e300, hi = 0.0, sum = 0.0, top = -1e300, bottom = 1e300;
    for (int v = 0; v < m.mesh.num_vertices(); ++v) {
      const Vec3 p = m.mesh.point(v);
      const double r = std::hypot(p.x() - c.x(), p.y() - c.y());
      lo = std::min(lo, r);
      hi = std::max(hi, r);
      sum += r;
      top = std::max(top, p.z());
      bottom = std::min(bottom, p.z());
    }
    const double mean = sum / m.mesh.num_vertices();
    CAPTURE(k);
    MESSAGE("h " << h << " mean radius " << mean << " [" << lo << ", " << hi << "] expected " << radius
                 << " area " << pr.per_step[k].area << " iterations " << pr.per_step[k].iteration);
    CHECK(std::abs(mean / radius - 1.0) < 0.01);
    // Single vertices of the unpolished intermediate steps stray by up to about a fifth of an
    // edge (0.15 here).
    CHECK(lo > 0.96 * radius);
    CHECK(hi < 1.04 * radius);
    CHECK(top == doctest::Approx(0.5 * h).epsilon(1e-12));  // the contact lines moved with the plates
    CHECK(bottom == doctest::Approx(-0.5 * h).epsilon(1e-12));
    CHECK(std::abs(pr.per_step[k].volume - 2.0) < 1e-9);
    CHECK(pr.per_step[k].area == doctest::Approx(2.0 * kPi * radius * h).epsilon(3e-3));
  }
}

TEST_CASE("contact: a contact line that has shrunk to nothing is closed over, the volume kept") {
  // The bridge's initial tube between the plates z = +-0.5: with a target edge length longer
  // than a third of a contact line, both lines count as vanished; each is closed by a fan from
  // a new vertex on its plate, and the enclosed volume (closed by the plates) does not change.
  const Problem problem = bridge(1.0, 2.0, 300);
  Model model = build_initial_model(problem);
  const double before = enclosed_volume(model);
  const Topology t0 = build_topology(model.mesh);
  REQUIRE(t0.boundary_loops.size() == 2);
  double length = 0.0;
  for (const BoundaryHalfedge& e : t0.boundary)
    if (e.loop == 0) length += (model.mesh.point(e.to) - model.mesh.point(e.from)).norm();
  // Below the threshold: nothing happens.
  CHECK(remesh::close_vanished_contacts(model, 0.3 * length).closed == 0);
  const int n0 = model.mesh.num_vertices(), f0 = model.mesh.num_faces();
  const remesh::ContactClosureReport report = remesh::close_vanished_contacts(model, length);
  CHECK(report.closed == 2);
  REQUIRE(report.descriptions.size() == 2);
  CHECK(report.descriptions[0].find("vanished") != std::string::npos);
  CHECK_NOTHROW(check_model(model));
  const Topology t1 = build_topology(model.mesh);
  CHECK(t1.boundary_loops.empty());
  CHECK(model.mesh.num_vertices() == n0 + 2);
  CHECK(model.mesh.num_faces() == f0 + static_cast<int>(t0.boundary.size()));
  // A tube (Euler characteristic 0) closed at both ends is a sphere (2).
  CHECK(model.mesh.num_vertices() - t1.num_edges() + model.mesh.num_faces() == 2);
  CHECK(t1.non_manifold_edges == 0);
  for (const VertexConstraint& c : model.constraints) CHECK(c.kind == VertexKind::Free);
  CHECK(std::abs(enclosed_volume(model) - before) < 1e-12 * before);
  CHECK(is_orientable(model.mesh));
}
