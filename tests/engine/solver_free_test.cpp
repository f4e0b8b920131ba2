// Free boundaries: contact lines sliding on a support surface and cables of fixed
// length, solved end to end from the problem and checked against analytic answers.
#include "plateau/engine/solver.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/quality.hpp"

#include <doctest/doctest.h>

#include <Eigen/Dense>

#include <cmath>
#include <vector>

using namespace plateau::engine;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Least-squares sphere through the points: |x|^2 + d.x + e = 0 linearised.
struct Sphere {
  Vec3 center;
  double radius;
  double max_residual;
};
Sphere fit_sphere(const std::vector<Vec3>& pts) {
  Eigen::MatrixXd a(pts.size(), 4);
  Eigen::VectorXd b(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    a.row(i) << pts[i].x(), pts[i].y(), pts[i].z(), 1.0;
    b[i] = -pts[i].squaredNorm();
  }
  const Eigen::Vector4d s = a.colPivHouseholderQr().solve(b);
  Sphere out;
  out.center = -0.5 * s.head<3>();
  out.radius = std::sqrt(out.center.squaredNorm() - s[3]);
  out.max_residual = 0.0;
  for (const Vec3& p : pts)
    out.max_residual = std::max(out.max_residual, std::abs((p - out.center).norm() - out.radius));
  return out;
}

std::vector<Vec3> points_of(const Mesh& mesh) {
  std::vector<Vec3> pts;
  for (int v = 0; v < mesh.num_vertices(); ++v) pts.push_back(mesh.point(v));
  return pts;
}

// A bubble of volume 2 pi / 3 resting on the plane through `point` with unit normal `normal`,
// starting from a contact circle of radius 1.3 (not the answer's 1) about `point`.
Problem bubble_on_plane(const Vec3& point, const Vec3& normal) {
  Problem problem;
  problem.surface_boundaries.push_back({Surface::plane(point, normal), point, 1.3});
  problem.control = {Control::Kind::Volume, 2.0 * kPi / 3.0};
  problem.vertices = 800;
  return problem;
}

}  // namespace

TEST_CASE("solver: a bubble on a plane with volume 2 pi / 3 becomes a hemisphere of radius 1") {
  // The free contact line meets a non-wetting support at 90 deg, so the bubble is half of the
  // sphere with (2/3) pi R^3 = 2 pi / 3: R = 1, area 2 pi R^2 = 2 pi. Two placements: the plane
  // z = 0, and a tilted plane off the origin (nothing may depend on axes).
  const Vec3 tilted = Vec3(1.0, 1.0, 2.0).normalized();
  for (const auto& [point, normal] : std::vector<std::pair<Vec3, Vec3>>{
           {Vec3::Zero(), Vec3::UnitZ()}, {Vec3(0.3, -0.2, 0.5), tilted}}) {
    const Problem problem = bubble_on_plane(point, normal);
    Solver solver(build_initial_model(problem), problem);
    const SolveResult r = solver.run();
    REQUIRE(r.converged());
    REQUIRE(r.contacts.size() == 1);
    const ContactResult& c = r.contacts[0];
    const Sphere fit = fit_sphere(points_of(r.model.mesh));
    // The fitted sphere's centre sits on the plane when the contact angle is 90 deg:
    // cos(angle) = -(signed height of the centre) / R.
    const double fit_angle =
        std::acos(std::clamp(-(fit.center - point).dot(normal) / fit.radius, -1.0, 1.0)) * 180.0 / kPi;
    // The bubble may slide along the plane (nothing holds it in place): contact radii are taken
    // about the fitted centre's foot on the plane.
    const Vec3 foot = fit.center - (fit.center - point).dot(normal) * normal;
    double contact_radius_min = 1e9, contact_radius_max = 0.0;
    for (int v = 0; v < r.model.mesh.num_vertices(); ++v) {
      if (r.model.constraints[v].kind != VertexKind::OnSurface) continue;
      CHECK(std::abs((r.model.mesh.point(v) - point).dot(normal)) < 1e-12);  // on the support
      const Vec3 d = r.model.mesh.point(v) - foot;
      contact_radius_min = std::min(contact_radius_min, d.norm());
      contact_radius_max = std::max(contact_radius_max, d.norm());
    }
    MESSAGE("N " << r.status.vertices << " area " << r.status.area << " rel "
                 << r.status.area / (2.0 * kPi) - 1.0 << " volume " << r.status.volume
                 << " contact angle mean " << c.mean_deg << " [" << c.min_deg << ", " << c.max_deg
                 << "] fit R " << fit.radius << " fit angle " << fit_angle << " contact radius ["
                 << contact_radius_min << ", " << contact_radius_max << "] iterations "
                 << r.status.iteration << " pressure " << r.pressure_measured);
    CHECK(std::abs(r.status.area / (2.0 * kPi) - 1.0) < 3e-3);
    CHECK(r.status.volume == doctest::Approx(2.0 * kPi / 3.0).epsilon(1e-9));
    CHECK(std::abs(c.mean_deg - 90.0) < 1.0);
    CHECK(c.min_deg > 88.5);
    CHECK(c.max_deg < 91.5);
    CHECK(std::abs(fit_angle - 90.0) < 1.0);
    CHECK(fit.radius == doctest::Approx(1.0).epsilon(0.01));
    CHECK(contact_radius_min > 0.99);
    CHECK(contact_radius_max < 1.01);
    // p = 2H = 2 / R on the discrete surface.
    CHECK(r.pressure_measured == doctest::Approx(2.0).epsilon(0.02));
  }
}

namespace {

// Radius of the circular arc of length L over a chord c: 2 R sin(L / (2R)) = c, by bisection
// (the left side rises with R from c * 0 ... to L as R grows; L > c).
double arc_radius(double length, double chord) {
  double lo = length / (2.0 * kPi), hi = 1e6;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (2.0 * mid * std::sin(length / (2.0 * mid)) < chord ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// Circle through points in the plane z = 0 (algebraic least squares).
struct Circle {
  double cx, cy, radius, max_residual;
};
Circle fit_circle(const std::vector<Vec3>& pts) {
  Eigen::MatrixXd a(pts.size(), 3);
  Eigen::VectorXd b(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    a.row(i) << pts[i].x(), pts[i].y(), 1.0;
    b[i] = -(pts[i].x() * pts[i].x() + pts[i].y() * pts[i].y());
  }
  const Eigen::Vector3d s = a.colPivHouseholderQr().solve(b);
  Circle c{-0.5 * s[0], -0.5 * s[1], 0.0, 0.0};
  c.radius = std::sqrt(c.cx * c.cx + c.cy * c.cy - s[2]);
  for (const Vec3& p : pts)
    c.max_residual = std::max(c.max_residual, std::abs(std::hypot(p.x() - c.cx, p.y() - c.cy) - c.radius));
  return c;
}

}  // namespace

TEST_CASE("solver: a cable replacing one side of a square frame holds its length and forms a circular arc") {
  // A flat film pulls a slack cable with uniform force per length (tension 1 per unit length of
  // the film's edge), so the cable is an arc whose radius is its tension: R = T. The arc of
  // length L over the unit chord has 2 R sin(L / 2R) = 1.
  for (double length : {1.2, 1.1}) {
    Problem problem;
    problem.boundaries.push_back(Curve::polyline(
        {Vec3(1, 1, 0), Vec3(0, 1, 0), Vec3(0, 0, 0), Vec3(1, 0, 0)}, /*closed=*/false));
    problem.cables.push_back({Vec3(1, 0, 0), Vec3(1, 1, 0), length});
    problem.control = {Control::Kind::T, 0.0};
    problem.vertices = 800;
    Solver solver(build_initial_model(problem), problem);
    const SolveResult r = solver.run();
    REQUIRE(r.converged());
    REQUIRE(r.cables.size() == 1);
    std::vector<Vec3> cable;
    double zmax = 0.0;
    for (int v = 0; v < r.model.mesh.num_vertices(); ++v) {
      zmax = std::max(zmax, std::abs(r.model.mesh.point(v).z()));
      if (r.model.constraints[v].kind == VertexKind::Cable) cable.push_back(r.model.mesh.point(v));
    }
    cable.push_back(Vec3(1, 0, 0));
    cable.push_back(Vec3(1, 1, 0));
    const Circle fit = fit_circle(cable);
    const double expected = arc_radius(length, 1.0);
    MESSAGE("L " << length << ": cable " << r.cables[0].length << " (rel "
                 << r.cables[0].length / length - 1.0 << ") fit R " << fit.radius << " expected "
                 << expected << " residual " << fit.max_residual << " tension "
                 << r.cables[0].tension << " vertices on the cable " << cable.size() << " area "
                 << r.status.area << " min angle " << angle_stats(r.model.mesh).min_angle_deg);
    CHECK(std::abs(r.cables[0].length / length - 1.0) < 1e-6);
    CHECK(r.cables[0].target == length);
    CHECK(fit.radius == doctest::Approx(expected).epsilon(0.01));
    CHECK(fit.max_residual < 0.01 * expected);
    CHECK(fit.cx > 1.0);  // the arc bows into the frame: its centre lies outside, beyond x = 1
    CHECK(r.cables[0].tension == doctest::Approx(expected).epsilon(0.03));
    CHECK(zmax < 1e-9);  // a flat frame keeps a flat film
  }
}

TEST_CASE("model: constraints naming a missing support or cable, and stray face sides, are refused") {
  Problem problem = bubble_on_plane(Vec3::Zero(), Vec3::UnitZ());
  problem.vertices = 200;
  const Model good = build_initial_model(problem);
  CHECK_NOTHROW(check_model(good));
  Model no_surface = good;
  no_surface.surfaces.clear();
  CHECK_THROWS_AS(check_model(no_surface), InvalidInput);
  Model bad_cable = good;
  bad_cable.constraints[0] = {VertexKind::Cable, -1, -1, 3};
  CHECK_THROWS_AS(check_model(bad_cable), InvalidInput);
  Model sides = good;
  sides.face_bodies.assign(sides.mesh.faces.size() - 1, FaceBodies{});
  CHECK_THROWS_AS(check_model(sides), InvalidInput);
  sides.face_bodies.assign(sides.mesh.faces.size(), FaceBodies{0, -1});  // no bodies in the model
  CHECK_THROWS_AS(check_model(sides), InvalidInput);
}
