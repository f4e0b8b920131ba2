// Bubble clusters: sheets meeting along Plateau borders, each body holding its volume,
// against the standard double bubble (docs/METHOD.md section 8).
#include "plateau/engine/solver.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/quality.hpp"

#include <doctest/doctest.h>

#include <Eigen/Dense>

#include <cmath>
#include <map>
#include <vector>

using namespace plateau::engine;

namespace {

constexpr double kPi = 3.14159265358979323846;

// The standard double bubble of outer radii r1 >= r2 (docs/METHOD.md section 8): the outer caps meet
// at 120 deg through the outside, so their outward normals at the junction make 60 deg and the
// centres are d = sqrt(r1^2 + r2^2 - r1 r2) apart; the junction circle lies in the radical plane
// x0 = (d^2 + r1^2 - r2^2) / (2d) from centre 1, radius a = sqrt(r1^2 - x0^2); the wall is the
// cap of radius r3 = r1 r2 / (r1 - r2) (1/r3 = 1/r2 - 1/r1; flat when r1 = r2) spanning that
// circle and bulging into the larger bubble. Volumes and area from the cap formulas: a cap of
// height h on a sphere of radius r has area 2 pi r h and volume pi h^2 (3r - h) / 3.
struct DoubleBubble {
  double v1, v2, area;
};
DoubleBubble standard_double_bubble(double r1, double r2) {
  const double d = std::sqrt(r1 * r1 + r2 * r2 - r1 * r2);
  const double x0 = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
  const double a2 = r1 * r1 - x0 * x0;
  const double h1 = r1 + x0, h2 = r2 + d - x0;
  const auto cap_volume = [](double r, double h) { return kPi * h * h * (3.0 * r - h) / 3.0; };
  double wall_area = kPi * a2, wall_volume = 0.0;
  if (r1 - r2 > 1e-12 * r1) {
    const double r3 = r1 * r2 / (r1 - r2);
    const double s = r3 - std::sqrt(r3 * r3 - a2);
    wall_area = 2.0 * kPi * r3 * s;
    wall_volume = cap_volume(r3, s);
  }
  return {cap_volume(r1, h1) - wall_volume, cap_volume(r2, h2) + wall_volume,
          2.0 * kPi * r1 * h1 + 2.0 * kPi * r2 * h2 + wall_area};
}

// The radii whose double bubble has volumes v1 >= v2 (Newton with a difference Jacobian).
DoubleBubble double_bubble_for(double v1, double v2) {
  Eigen::Vector2d r(std::cbrt(3.0 * v1 / (4.0 * kPi)), std::cbrt(3.0 * v2 / (4.0 * kPi)));
  for (int it = 0; it < 50; ++it) {
    const DoubleBubble b = standard_double_bubble(r[0], r[1]);
    const Eigen::Vector2d f(b.v1 - v1, b.v2 - v2);
    if (f.norm() < 1e-14) break;
    Eigen::Matrix2d j;
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector2d rp = r;
      rp[k] += 1e-7;
      const DoubleBubble bp = standard_double_bubble(rp[0], rp[1]);
      j(0, k) = (bp.v1 - b.v1) / 1e-7;
      j(1, k) = (bp.v2 - b.v2) / 1e-7;
    }
    r -= j.inverse() * f;
  }
  return standard_double_bubble(r[0], r[1]);
}

// Surface A |x|^2 + d.x + e = 0 through the points (a sphere, or a plane when A = 0): the
// smallest singular vector of the scaled design matrix.
struct Quadric {
  double a;
  Vec3 d;
  double e;
  Vec3 normal(const Vec3& x) const { return (2.0 * a * x + d).normalized(); }
};
Quadric fit_quadric(const std::vector<Vec3>& pts) {
  Eigen::MatrixXd m(pts.size(), 5);
  for (std::size_t i = 0; i < pts.size(); ++i)
    m.row(i) << pts[i].squaredNorm(), pts[i].x(), pts[i].y(), pts[i].z(), 1.0;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(m, Eigen::ComputeFullV);
  const Eigen::VectorXd c = svd.matrixV().col(4);
  return {c[0], Vec3(c[1], c[2], c[3]), c[4]};
}

struct ClusterAngles {
  double min_deg = 1e9, max_deg = 0.0;
};

// Angles between the fitted sheets at every border vertex: each sheet's tangent across the
// border (its fitted normal crossed with the border direction, pointing into the sheet).
ClusterAngles fitted_border_angles(const Model& model) {
  const Mesh& mesh = model.mesh;
  std::map<std::pair<int, int>, std::vector<int>> sheet_faces;
  for (int f = 0; f < mesh.num_faces(); ++f)
    sheet_faces[{model.face_bodies[f].inside, model.face_bodies[f].outside}].push_back(f);
  std::map<std::pair<int, int>, Quadric> fits;
  std::vector<std::map<std::pair<int, int>, Vec3>> inward(mesh.num_vertices());
  for (const auto& [key, faces] : sheet_faces) {
    std::vector<char> used(mesh.num_vertices(), 0);
    std::vector<Vec3> pts;
    for (int f : faces)
      for (int v : mesh.faces[f])
        if (!used[v]) {
          used[v] = 1;
          pts.push_back(mesh.point(v));
        }
    fits[key] = fit_quadric(pts);
    // Each sheet (a cap or the wall's disk) lies on the side of its border where its vertex
    // centroid is: that orients its tangent at the border.
    Vec3 centroid = Vec3::Zero();
    for (const Vec3& p : pts) centroid += p / static_cast<double>(pts.size());
    for (int f : faces)
      for (int v : mesh.faces[f]) inward[v][key] = centroid - mesh.point(v);
  }
  const Topology topo = build_topology(mesh);
  std::vector<std::vector<int>> nb(mesh.num_vertices());
  for (int e = 0; e < topo.num_edges(); ++e)
    if (topo.edge_valence(e) == 3) {
      nb[topo.edges[e][0]].push_back(topo.edges[e][1]);
      nb[topo.edges[e][1]].push_back(topo.edges[e][0]);
    }
  ClusterAngles out;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    if (nb[v].size() != 2 || inward[v].size() != 3) continue;
    const Vec3 x = mesh.point(v);
    const Vec3 t = (mesh.point(nb[v][1]) - mesh.point(nb[v][0])).normalized();
    std::vector<Vec3> tau;
    for (const auto& [key, dir] : inward[v]) {
      Vec3 u = fits[key].normal(x).cross(t).normalized();
      if (u.dot(dir) < 0.0) u = -u;
      tau.push_back(u);
    }
    for (int i = 0; i < 3; ++i) {
      const double ang = std::acos(std::clamp(tau[i].dot(tau[(i + 1) % 3]), -1.0, 1.0)) * 180.0 / kPi;
      out.min_deg = std::min(out.min_deg, ang);
      out.max_deg = std::max(out.max_deg, ang);
    }
  }
  return out;
}

// Starts from the two spheres of the bodies' volumes about centres `gap` apart (the standard
// double bubble has its centres 0.66 apart for volumes 1 and 1, 0.58 for 1 and 0.5), off the
// coordinate axes.
void check_double_bubble(double v1, double v2, double gap) {
  Problem problem;
  const Vec3 axis = Vec3(1.0, 0.3, -0.2).normalized();
  const Vec3 middle(0.1, -0.2, 0.3);
  problem.bodies.push_back({middle - 0.5 * gap * axis, 0.0, {BodyControl::Kind::Volume, v1}});
  problem.bodies.push_back({middle + 0.5 * gap * axis, 0.0, {BodyControl::Kind::Volume, v2}});
  problem.vertices = 1500;
  Solver solver(build_initial_model(problem), problem);
  const SolveResult r = solver.run();
  REQUIRE(r.converged());
  REQUIRE(r.bodies.size() == 2);
  const DoubleBubble expected = double_bubble_for(std::max(v1, v2), std::min(v1, v2));
  const ClusterAngles fitted = fitted_border_angles(r.model);
  REQUIRE(r.border_angles.has_value());
  MESSAGE("volumes " << v1 << ", " << v2 << ": N " << r.status.vertices << " area "
                     << r.status.area << " expected " << expected.area << " rel "
                     << r.status.area / expected.area - 1.0 << " volumes " << r.bodies[0].volume
                     << ", " << r.bodies[1].volume << " pressures " << r.bodies[0].pressure
                     << ", " << r.bodies[1].pressure << " border angles (local fit) "
                     << r.border_angles->mean_deg << " [" << r.border_angles->min_deg << ", "
                     << r.border_angles->max_deg << "] (sheet fits) [" << fitted.min_deg << ", "
                     << fitted.max_deg << "] iterations " << r.status.iteration << " seconds "
                     << r.status.seconds);
  CHECK(r.bodies[0].volume == doctest::Approx(v1).epsilon(1e-6));
  CHECK(r.bodies[1].volume == doctest::Approx(v2).epsilon(1e-6));
  CHECK(std::abs(r.status.area / expected.area - 1.0) < 3e-3);
  CHECK(fitted.min_deg > 119.0);
  CHECK(fitted.max_deg < 121.0);
  CHECK(std::abs(r.border_angles->mean_deg - 120.0) < 1.0);
}

}  // namespace

TEST_CASE("solver: double bubble with equal volumes meets at 120 degrees with the standard area") {
  // Equal volumes 1: r1 = r2, a flat wall (area from standard_double_bubble above).
  check_double_bubble(1.0, 1.0, 0.8);
}

TEST_CASE("solver: double bubble with volumes 1 and 0.5 meets at 120 degrees with the standard area") {
  check_double_bubble(1.0, 0.5, 0.75);
}

TEST_CASE("solver: three bubbles of volume 1 on a table meet it at 90 and each other at 120 degrees") {
  // examples/cluster_on_table.json: three unit volumes about the corners of a triangle on the
  // plane z = 0. Mirrored in the table this is a symmetric cluster of six bubbles, so every sheet
  // meets the table at 90 degrees and every Plateau border (also the central vertical one and the
  // junction where four borders meet at the top) carries three sheets at 120 degrees.
  Problem problem;
  const double s = 1.0 / std::sqrt(3.0);
  problem.bodies.push_back({Vec3(s, 0.0, 0.0), 0.0, {BodyControl::Kind::Volume, 1.0}});
  problem.bodies.push_back({Vec3(-0.5 * s, 0.5, 0.0), 0.0, {BodyControl::Kind::Volume, 1.0}});
  problem.bodies.push_back({Vec3(-0.5 * s, -0.5, 0.0), 0.0, {BodyControl::Kind::Volume, 1.0}});
  problem.support = Surface::plane(Vec3::Zero(), Vec3(0.0, 0.0, 1.0));
  problem.vertices = 800;
  problem.seed = 1;
  Solver solver(build_initial_model(problem), problem);
  const SolveResult r = solver.run();
  REQUIRE(r.converged());
  REQUIRE(r.contacts.size() == 1);
  REQUIRE(r.border_angles.has_value());
  const AngleStats q = angle_stats(r.model.mesh);
  MESSAGE("N " << r.status.vertices << " area " << r.status.area << " contact angles ["
               << r.contacts[0].min_deg << ", " << r.contacts[0].max_deg << "] border angles ["
               << r.border_angles->min_deg << ", " << r.border_angles->max_deg
               << "] smallest angle " << q.min_angle_deg << " iterations " << r.status.iteration
               << " seconds " << r.status.seconds << " (" << r.message << ")");
  for (const BodyResult& b : r.bodies) CHECK(b.volume == doctest::Approx(1.0).epsilon(1e-6));
  CHECK(r.contacts[0].min_deg > 88.0);
  CHECK(r.contacts[0].max_deg < 92.0);
  CHECK(r.border_angles->min_deg > 118.5);
  CHECK(r.border_angles->max_deg < 121.5);
  // The goal is 35 degrees; reached is 30: the borders and contact lines keep the vertex count
  // they start with (no density control on clusters yet), so the vertical borders' edges at the
  // feet grow to 1.5 h and the contact triangles beside them thin out.
  CHECK(q.min_angle_deg >= 30.0);
}

namespace {

// Centre and radius of the sphere A |x|^2 + d.x + e = 0 (A != 0): |x + d / 2A|^2 = |d|^2 / 4A^2 - e/A.
double sphere_radius(const Quadric& q) {
  return std::sqrt(q.d.squaredNorm() / (4.0 * q.a * q.a) - q.e / q.a);
}

// The vertices of the faces with the given (inside, outside) bodies (-1: the outside world).
std::vector<Vec3> sheet_points(const Model& model, int inside, int outside) {
  std::vector<char> used(model.mesh.num_vertices(), 0);
  std::vector<Vec3> pts;
  for (int f = 0; f < model.mesh.num_faces(); ++f) {
    const FaceBodies& fb = model.face_bodies[f];
    if (!((fb.inside == inside && fb.outside == outside) ||
          (fb.inside == outside && fb.outside == inside)))
      continue;
    for (int v : model.mesh.faces[f])
      if (!used[v]) {
        used[v] = 1;
        pts.push_back(model.mesh.point(v));
      }
  }
  return pts;
}

}  // namespace

TEST_CASE("solver: double bubble of volumes 1 and 0.4: pressures against fitted radii") {
  // The standard double bubble for volumes 1 and 0.4 (double_bubble_for above, solved by Newton
  // on the cap formulas): R1 = 0.640090, R2 = 0.501066, the wall r3 = R1 R2 / (R1 - R2) = 2.307002
  // (1/r3 = 1/R2 - 1/R1), pressures p = 2/R: p1 = 3.124562, p2 = 3.991488, area 7.081737.
  const DoubleBubble expected = double_bubble_for(1.0, 0.4);
  CHECK(expected.v1 == doctest::Approx(1.0).epsilon(1e-12));
  CHECK(expected.v2 == doctest::Approx(0.4).epsilon(1e-12));
  CHECK(expected.area == doctest::Approx(7.081737).epsilon(1e-6));
  Problem problem;
  problem.bodies.push_back({Vec3(-0.35, 0.0, 0.0), 0.0, {BodyControl::Kind::Volume, 1.0}});
  problem.bodies.push_back({Vec3(0.42, 0.0, 0.0), 0.0, {BodyControl::Kind::Volume, 0.4}});
  problem.vertices = 1500;
  problem.seed = 1;
  Solver solver(build_initial_model(problem), problem);
  const SolveResult r = solver.run();
  REQUIRE(r.converged());
  REQUIRE(r.bodies.size() == 2);
  const double r1 = sphere_radius(fit_quadric(sheet_points(r.model, 0, -1)));
  const double r2 = sphere_radius(fit_quadric(sheet_points(r.model, 1, -1)));
  const double r3 = sphere_radius(fit_quadric(sheet_points(r.model, 0, 1)));
  const double p1 = r.bodies[0].pressure, p2 = r.bodies[1].pressure;
  MESSAGE("N " << r.status.vertices << " area " << r.status.area << " (rel "
               << r.status.area / expected.area - 1.0 << ") fitted R1 " << r1 << " R2 " << r2
               << " r3 " << r3 << " pressures " << p1 << ", " << p2 << " (2/p: " << 2.0 / p1
               << ", " << 2.0 / p2 << ") iterations " << r.status.iteration << " seconds "
               << r.status.seconds << " (" << r.message << ")");
  CHECK(r.bodies[0].volume == doctest::Approx(1.0).epsilon(1e-6));
  CHECK(r.bodies[1].volume == doctest::Approx(0.4).epsilon(1e-6));
  CHECK(std::abs(2.0 / p1 / r1 - 1.0) < 5e-3);
  CHECK(std::abs(2.0 / p2 / r2 - 1.0) < 5e-3);
  CHECK(std::abs((1.0 / r2 - 1.0 / r1) * r3 - 1.0) < 1e-2);
  CHECK(std::abs(r1 / 0.640090 - 1.0) < 5e-3);
  CHECK(std::abs(r2 / 0.501066 - 1.0) < 5e-3);
  CHECK(std::abs(r3 / 2.307002 - 1.0) < 2e-2);
  CHECK(std::abs(p1 / 3.124562 - 1.0) < 5e-3);
  CHECK(std::abs(p2 / 3.991488 - 1.0) < 5e-3);
  CHECK(std::abs(r.status.area / expected.area - 1.0) < 3e-3);
}

TEST_CASE("solver: a cluster body under fixed pressure is refused, naming the body") {
  // A free bubble (and a bubble on a table) under fixed pressure is a maximum of A - p Vol along
  // its radial mode: refused before the run, never reported converged.
  for (bool on_table : {false, true}) {
    Problem problem;
    problem.bodies.push_back({Vec3(-0.35, 0.0, 0.0), 0.0, {BodyControl::Kind::Volume, 1.0}});
    problem.bodies.push_back({Vec3(0.45, 0.0, 0.0), 0.55, {BodyControl::Kind::Pressure, 3.6}});
    if (on_table) problem.support = Surface::plane(Vec3::Zero(), Vec3(0.0, 0.0, 1.0));
    problem.vertices = 400;
    CAPTURE(on_table);
    const Model model = build_initial_model(problem);
    try {
      Solver solver(model, problem);
      FAIL("a pressure-controlled body was accepted");
    } catch (const InvalidInput& e) {
      CHECK(e.field() == "/bodies/1/pressure");
      CHECK(std::string(e.what()).find("no stable equilibrium") != std::string::npos);
    }
  }
}

TEST_CASE("solver: the symmetric triple bubble is solved, and matches three half bubbles on a table") {
  // Three unit volumes about the corners of a triangle, free. By the mirror symmetry in the plane
  // of the centres, each half is three bubbles of volume 0.5 on a table meeting it at 90 degrees,
  // so the area is twice that cluster's (the table adds none): solved here at about half the
  // vertices, the two must agree to the discretisation error (3e-3).
  const double s = 0.45;
  const auto corners = [&]() {
    return std::vector<Vec3>{Vec3(s, 0.0, 0.0), Vec3(-0.5 * s, 0.5 * std::sqrt(3.0) * s, 0.0),
                             Vec3(-0.5 * s, -0.5 * std::sqrt(3.0) * s, 0.0)};
  };
  Problem triple;
  for (const Vec3& c : corners()) triple.bodies.push_back({c, 0.0, {BodyControl::Kind::Volume, 1.0}});
  triple.vertices = 1000;
  triple.seed = 1;
  Solver solver(build_initial_model(triple), triple);
  const SolveResult r = solver.run();
  REQUIRE(r.converged());
  REQUIRE(r.border_angles.has_value());
  Problem half;
  for (const Vec3& c : corners()) half.bodies.push_back({c, 0.0, {BodyControl::Kind::Volume, 0.5}});
  half.support = Surface::plane(Vec3::Zero(), Vec3(0.0, 0.0, 1.0));
  half.vertices = 500;
  half.seed = 1;
  Solver half_solver(build_initial_model(half), half);
  const SolveResult h = half_solver.run();
  REQUIRE(h.converged());
  const AngleStats q = angle_stats(r.model.mesh);
  MESSAGE("triple: N " << r.status.vertices << " area " << r.status.area << " (twice the half: "
                       << 2.0 * h.status.area << ", rel "
                       << r.status.area / (2.0 * h.status.area) - 1.0 << ") pressures "
                       << r.bodies[0].pressure << ", " << r.bodies[1].pressure << ", "
                       << r.bodies[2].pressure << " border angles [" << r.border_angles->min_deg
                       << ", " << r.border_angles->max_deg << "] smallest angle "
                       << q.min_angle_deg << " iterations " << r.status.iteration << " seconds "
                       << r.status.seconds << " (" << r.message << ")");
  for (const BodyResult& b : r.bodies) {
    CHECK(b.volume == doctest::Approx(1.0).epsilon(1e-6));
    CHECK(b.pressure == doctest::Approx(r.bodies[0].pressure).epsilon(5e-3));
  }
  CHECK(std::abs(r.status.area / (2.0 * h.status.area) - 1.0) < 3e-3);
  // The sheets are spheres and planes here, so their fits give the border angles; the report's
  // local two-ring fits scatter more about the two points where four borders meet.
  const ClusterAngles fitted = fitted_border_angles(r.model);
  MESSAGE("border angles from sheet fits [" << fitted.min_deg << ", " << fitted.max_deg << "]");
  CHECK(fitted.min_deg > 118.5);
  CHECK(fitted.max_deg < 121.5);
  CHECK(std::abs(r.border_angles->mean_deg - 120.0) < 1.0);
  CHECK(q.min_angle_deg >= 30.0);
  REQUIRE(r.polish.has_value());
  CHECK(r.polish->converged);
}
