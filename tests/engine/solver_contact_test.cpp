// Contact lines in combination: a liquid bridge between two plates, a ring over a table, and a
// lone contact line placed by its defaults, solved end to end against analytic answers.
#include "plateau/engine/solver.hpp"

#include "initial/builders.hpp"
#include "energy/piece_volumes.hpp"
#include "remesh/contact_closure.hpp"
#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/process.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/engine/stability.hpp"

#include "support/test_meshes.hpp"

#include <Eigen/Dense>
#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

using namespace plateau::engine;
using plateau::test::free_model;
using plateau::test::icosphere;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Distance of each contact vertex from the centre of the circle fitted to them (least squares in
// the xy plane: x^2 + y^2 + D x + E y + F = 0, centre (-D/2, -E/2)), min and max. A film free to
// slide on its plates may drift sideways (a translation costs nothing), so the centre is fitted;
// the vertex centroid would not do: a contact line whose spacing varies smoothly by a few percent
// moves it by 0.02 while every vertex stays within 2e-4 of the circle.
std::pair<double, double> contact_radii(const Model& model, int surface) {
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  std::vector<Vec3> points;
  for (int v = 0; v < model.mesh.num_vertices(); ++v)
    if (model.constraints[v].kind == VertexKind::OnSurface && model.constraints[v].surface == surface)
      points.push_back(model.mesh.point(v));
  for (const Vec3& p : points) {
    const Eigen::Vector3d row(p.x(), p.y(), 1.0);
    ata += row * row.transpose();
    atb -= row * (p.x() * p.x() + p.y() * p.y());
  }
  const Eigen::Vector3d def = ata.ldlt().solve(atb);
  const double cx = -0.5 * def[0], cy = -0.5 * def[1];
  double lo = 1e300, hi = 0.0;
  for (const Vec3& p : points) {
    const double r = std::hypot(p.x() - cx, p.y() - cy);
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

TEST_CASE("contact: the volumes of a film's pieces sum to its volume, with exact gradients") {
  // The bridge's tube (one piece, two contact loops closed on their plates) beside a closed
  // sphere: two pieces; their volumes sum to enclosed_volume(), and each gradient column matches
  // central differences of its volume.
  Model model = build_initial_model(bridge(1.0, 2.0, 200));
  const Mesh ball = icosphere(1, 0.3);
  const int n0 = model.mesh.num_vertices();
  model.mesh.x.conservativeResize(3 * (n0 + ball.num_vertices()));
  for (int v = 0; v < ball.num_vertices(); ++v)
    model.mesh.set_point(n0 + v, ball.point(v) + Vec3(3.0, 0.0, 0.0));
  for (const Face& f : ball.faces) model.mesh.faces.push_back({f[0] + n0, f[1] + n0, f[2] + n0});
  model.constraints.resize(model.mesh.num_vertices());
  REQUIRE_NOTHROW(check_model(model));
  const energy::PieceVolumes pieces(model);
  REQUIRE(pieces.count() == 2);
  CHECK(pieces.vertex_counts()[0] == n0);
  CHECK(pieces.vertex_counts()[1] == ball.num_vertices());
  Eigen::VectorXd v;
  Eigen::MatrixXd g;
  pieces.evaluate(model.mesh.x, v, &g);
  CHECK(v.sum() == doctest::Approx(enclosed_volume(model)).epsilon(1e-12));
  CHECK(v[1] == doctest::Approx(enclosed_volume(free_model(ball))).epsilon(1e-12));
  const double step = 1e-6;
  double worst = 0.0;
  for (int i = 0; i < model.mesh.x.size(); i += 7) {
    Eigen::VectorXd x = model.mesh.x, vp, vm;
    x[i] += step;
    pieces.evaluate(x, vp, nullptr);
    x[i] -= 2.0 * step;
    pieces.evaluate(x, vm, nullptr);
    for (int p = 0; p < 2; ++p) worst = std::max(worst, std::abs((vp[p] - vm[p]) / (2.0 * step) - g(i, p)));
  }
  CHECK(worst < 1e-8);
}

TEST_CASE("contact: a film in two pieces holds each piece's volume") {
  // Two bubbles in one film, volumes V1 > V2, under one volume control V1 + V2. Under a single
  // total the smaller, at the higher pressure 4 / R, would empty into the larger (a total volume
  // over two pieces is unstable); held piece by piece, each becomes the sphere of its own volume:
  // area (36 pi)^(1/3) V^(2/3) each.
  Mesh a = icosphere(2, 1.0), b = icosphere(2, 0.6);
  Mesh both = a;
  const int n0 = a.num_vertices();
  both.x.conservativeResize(3 * (n0 + b.num_vertices()));
  for (int v = 0; v < b.num_vertices(); ++v) both.set_point(n0 + v, b.point(v) + Vec3(3.0, 0.0, 0.0));
  for (const Face& f : b.faces) both.faces.push_back({f[0] + n0, f[1] + n0, f[2] + n0});
  const Model model = free_model(both);
  const double v1 = enclosed_volume(free_model(a)), v2 = enclosed_volume(free_model(b));
  Problem problem;
  problem.control = {Control::Kind::Volume, v1 + v2};
  Solver solver(model, problem);
  const SolveResult r = solver.run();
  CHECK(r.converged());
  const energy::PieceVolumes pieces(r.model);
  REQUIRE(pieces.count() == 2);
  Eigen::VectorXd v;
  pieces.evaluate(r.model.mesh.x, v, nullptr);
  const double big = std::max(v[0], v[1]), small = std::min(v[0], v[1]);
  const double sphere = [](double vol) { return std::cbrt(36.0 * kPi) * std::pow(vol, 2.0 / 3.0); }(v1) +
                        std::cbrt(36.0 * kPi) * std::pow(v2, 2.0 / 3.0);
  MESSAGE("two pieces: volumes " << big << " (" << v1 << ") and " << small << " (" << v2 << "), area "
                                 << r.status.area << " vs " << sphere << ": " << r.message);
  CHECK(std::abs(big - v1) < 1e-9);
  CHECK(std::abs(small - v2) < 1e-9);
  CHECK(std::abs(r.status.volume - (v1 + v2)) < 1e-9);
  CHECK(r.status.area == doctest::Approx(sphere).epsilon(5e-3));
  CHECK(r.message.find("2 pieces, each holding its own volume") != std::string::npos);
}

TEST_CASE("contact: a bridge pulled past its stability limit drains to one drop on one plate") {
  // The bridge between z = -h/2 and z = +h/2 with V = 2 and free contact lines, the gap h going
  // from 1 to 4 in steps of 0.2, each step warm-started, polished and analysed for stability.
  //  - While h <= 1.6 each step is the cylinder pi r^2 h = V, r = sqrt(2 / (pi h)), stable under
  //    fixed volume (index 0). Its nullity is 2: the horizontal translations (a vertical one
  //    would leave the plates).
  //  - Its lowest Neumann mode along the axis, u = cos(pi z / h) (liquid from one end to the
  //    other; volume-neutral), has the eigenvalue (pi / h)^2 - 1 / r^2, negative once h > pi r:
  //    h^2 > pi^2 r^2 = 2 pi / h, h > (2 pi)^(1/3) = 1.845. From h = 2.0 on the bridge has
  //    index >= 1 under fixed volume.
  //  - There is no bridge touching both plates beyond that, so the liquid drains to one plate;
  //    the other plate's contact line shrinks to nothing and is closed over (a topology event).
  //    The end is one drop, the hemisphere of V: (2/3) pi R^3 = 2, R = (3 / pi)^(1/3) =
  //    0.98475, with film area 2 pi R^2 = 2 pi (3 / pi)^(2/3) = 6.0929 (the dome; the plate
  //    under it is no film).
  Problem problem = bridge(1.0, 2.0, 450);
  BoundaryProcess process;
  process.supports_to = {Surface::plane(Vec3(0, 0, -2.0), Vec3::UnitZ()),
                         Surface::plane(Vec3(0, 0, 2.0), -Vec3::UnitZ())};
  process.steps = 15;
  process.at_branch_end = AtBranchEnd::Continue;
  problem.process = process;
  problem.stability = true;
  std::vector<int> loops(16, 0);
  const ProcessResult pr = solve_process(
      build_initial_model(problem), problem, SolverOptions{},
      [&](int step, const Model& m, const IterationStatus&) {
        loops[step] = static_cast<int>(build_topology(m.mesh).boundary_loops.size());
      });
  REQUIRE(pr.steps_done == 15);
  REQUIRE(pr.result.converged());
  int bridges_past_limit = 0;
  for (int k = 0; k <= 15; ++k) {
    const double h = 1.0 + 0.2 * k;
    CAPTURE(k);
    REQUIRE(pr.per_step_stability[k]);
    REQUIRE(pr.per_step_stability[k]->fixed_volume);
    const StabilityCount& fv = *pr.per_step_stability[k]->fixed_volume;
    MESSAGE("h " << h << " area " << pr.per_step[k].area << " loops " << loops[k] << " index "
                 << fv.index << " nullity " << fv.nullity << " lowest " << fv.lowest_nonrigid);
    CHECK(std::abs(pr.per_step[k].volume - 2.0) < 1e-9);
    CHECK(fv.nullity == 2);
    if (h <= 1.6 + 1e-9) {
      const double radius = std::sqrt(2.0 / (kPi * h));
      CHECK(loops[k] == 2);
      CHECK(fv.index == 0);
      CHECK(pr.per_step[k].area == doctest::Approx(2.0 * kPi * radius * h).epsilon(0.01));
    } else if (h >= 2.0 - 1e-9 && loops[k] == 2) {
      ++bridges_past_limit;  // still the bridge (the drain has not started): unstable
      CHECK(fv.index >= 1);
    }
  }
  CHECK(bridges_past_limit >= 1);
  CHECK(loops[15] == 1);
  // The end: one drop on one plate.
  const SolveResult& r = pr.result;
  const double R = std::cbrt(3.0 / kPi), area = 2.0 * kPi * R * R;
  REQUIRE(r.contacts.size() == 1);
  const Topology t = build_topology(r.model.mesh);
  CHECK(t.components == 1);
  CHECK(t.boundary_loops.size() == 1);
  MESSAGE("drop: area " << r.status.area << " (" << r.status.area / area - 1.0 << ") contact radius "
                        << r.contacts[0].radius << " angle " << r.contacts[0].mean_deg << " on support "
                        << r.contacts[0].surface);
  CHECK(std::abs(r.status.area / area - 1.0) < 5e-3);
  CHECK(std::abs(r.status.volume - 2.0) < 1e-9);
  CHECK(std::abs(enclosed_volume(r.model) - 2.0) < 1e-9);
  CHECK(r.contacts[0].radius == doctest::Approx(R).epsilon(0.01));
  CHECK(std::abs(r.contacts[0].mean_deg - 90.0) < 2.0);
  bool vanished = false;
  for (const SolverEvent& ev : r.events)
    if (ev.kind == SolverEvent::Kind::Topology && ev.description.find("vanished") != std::string::npos)
      vanished = true;
  CHECK(vanished);
}
