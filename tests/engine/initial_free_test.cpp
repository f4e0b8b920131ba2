// Initial films for free boundaries: a cap on a support surface with the requested
// volume, and a disk spanning a frame closed by a cable.
#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/model.hpp"
#include "plateau/engine/quality.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace plateau::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;

template <class F>
std::string invalid_field(F&& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e.field();
  }
  return "(no InvalidInput)";
}

// One connected disk: one boundary loop, Euler characteristic V - E + F = 1, manifold.
Topology check_disk(const Model& model) {
  check_model(model);
  const Topology topo = build_topology(model.mesh);
  CHECK(topo.components == 1);
  CHECK(topo.non_manifold_edges == 0);
  CHECK(topo.non_manifold_vertices == 0);
  REQUIRE(topo.boundary_loops.size() == 1);
  CHECK(model.mesh.num_vertices() - topo.num_edges() + model.mesh.num_faces() == 1);
  // Exactly the boundary vertices are constrained.
  std::vector<char> on_boundary(model.mesh.num_vertices(), 0);
  for (int v : topo.boundary_loops[0]) on_boundary[v] = 1;
  int wrong = 0;
  for (int v = 0; v < model.mesh.num_vertices(); ++v)
    wrong += on_boundary[v] != (model.constraints[v].kind != VertexKind::Free);
  CHECK(wrong == 0);
  return topo;
}

Vec3 face_normal(const Mesh& mesh, const Face& f) {
  const Vec3 a = mesh.point(f[0]);
  return (mesh.point(f[1]) - a).cross(mesh.point(f[2]) - a);
}

Problem surface_problem(const Surface& surface, const Vec3& center, double radius, int vertices) {
  Problem p;
  p.surface_boundaries = {SurfaceBoundary{surface, center, radius}};
  p.vertices = vertices;
  p.control = {Control::Kind::Volume, 1.0};
  return p;
}

// The checks every on_surface film passes: a disk whose contact line lies on the support
// (1e-12) with OnSurface constraints, the interior on the film's side, the volume as the solver
// measures it, and every face seen from `inside` (a point within the bubble) facing outward.
void check_surface_film(const Model& model, const Problem& p, const Vec3& inside, double volume,
                        double min_angle = 18.0) {
  const Topology topo = check_disk(model);
  const Surface& s = p.surface_boundaries[0].surface;
  REQUIRE(model.surfaces.size() == 1);
  CHECK(model.curves.empty());
  CHECK(model.cables.empty());
  int off = 0, wrong_kind = 0;
  for (int v : topo.boundary_loops[0]) {
    off += std::abs(s.signed_distance(model.mesh.point(v))) > 1e-12;
    wrong_kind += model.constraints[v].kind != VertexKind::OnSurface || model.constraints[v].surface != 0;
  }
  CHECK(off == 0);
  CHECK(wrong_kind == 0);
  int below = 0;
  for (int v = 0; v < model.mesh.num_vertices(); ++v)
    if (model.constraints[v].kind == VertexKind::Free) below += !(s.signed_distance(model.mesh.point(v)) > 0.0);
  CHECK(below == 0);
  CHECK(std::abs(enclosed_volume(model) - volume) <= 1e-9 * volume);
  int inward = 0;
  for (const Face& f : model.mesh.faces) {
    const Vec3 c = (model.mesh.point(f[0]) + model.mesh.point(f[1]) + model.mesh.point(f[2])) / 3.0;
    inward += face_normal(model.mesh, f).dot(c - inside) <= 0.0;
  }
  CHECK(inward == 0);
  CHECK(std::abs(model.mesh.num_vertices() - p.vertices) <= 0.05 * p.vertices);
  // The disk's Delaunay layout mapped onto the cap: measured 20-28 degrees at seed 1 up to a
  // hemisphere, 17.4 for the tall cap below (the map's stretch grows past the hemisphere).
  CHECK(angle_stats(model.mesh).min_angle_deg > min_angle);
  MESSAGE("on_surface film: " << model.mesh.num_vertices() << " vertices, volume " << enclosed_volume(model)
                              << " (target " << volume << ", relative error "
                              << std::abs(enclosed_volume(model) - volume) / volume << "), min angle " << angle_stats(model.mesh).min_angle_deg
                              << " deg, area " << surface_area(model.mesh));
}

}  // namespace

TEST_CASE("initial free: a film on a plane is the cap of the requested volume") {
  // A tilted table; the bubble's volume 2 pi / 3 over a contact circle of radius 1 makes the
  // exact cap a hemisphere of radius 1 about the foot point (V = pi a (3 r^2 + a^2) / 6 with
  // a = r = 1).
  const Vec3 n = Vec3(1, 2, 2) / 3.0, origin(0.2, -0.1, 0.3);
  const Surface table = Surface::plane(origin, n);
  const Vec3 foot = origin + Vec3(1, -1, 0.5).cross(n);  // a point of the plane
  for (int vertices : {300, 2000}) {
    CAPTURE(vertices);
    Problem p = surface_problem(table, foot + 0.7 * n, 1.0, vertices);
    p.control.value = 2.0 * kPi / 3.0;
    const Model model = build_initial_model(p);
    check_surface_film(model, p, foot + 0.05 * n, p.control.value);
    // The contact line is the circle of radius 1 about the foot (1e-12), and the film is close
    // to the hemisphere: its chords cut inside, so the discrete cap stands a little taller.
    const Topology topo = build_topology(model.mesh);
    double worst = 0.0, lo = 10.0, hi = 0.0;
    for (int v : topo.boundary_loops[0]) worst = std::max(worst, std::abs((model.mesh.point(v) - foot).norm() - 1.0));
    for (int v = 0; v < model.mesh.num_vertices(); ++v) {
      lo = std::min(lo, (model.mesh.point(v) - foot).norm());
      hi = std::max(hi, (model.mesh.point(v) - foot).norm());
    }
    CHECK(worst < 1e-12);
    CHECK(lo > 0.98);
    CHECK(hi < 1.03);
    // Area near the hemisphere's 2 pi.
    CHECK(surface_area(model.mesh) == doctest::Approx(2.0 * kPi).epsilon(0.03));
  }
}

TEST_CASE("initial free: caps from shallow to taller than a hemisphere") {
  // Over the unit contact circle on z = 0: volume 0.1 (cap height about 0.064) and 6 (height
  // about 1.9, the bubble overhangs its contact line).
  const Surface table = Surface::plane(Vec3::Zero(), Vec3::UnitZ());
  for (double volume : {0.1, 6.0}) {
    CAPTURE(volume);
    Problem p = surface_problem(table, Vec3(0, 0, 1), 1.0, 1500);
    p.control.value = volume;
    const Model model = build_initial_model(p);
    check_surface_film(model, p, Vec3(0, 0, 0.01), volume, volume > 5.0 ? 15.0 : 18.0);
  }
}

TEST_CASE("initial free: films on a sphere and on a cylinder meet the support exactly") {
  SUBCASE("sphere") {
    // A ball of radius 2 about the origin; the bubble sits on its top. The foot is (0, 0, 2);
    // the contact circle drops below the tangent plane, so the foot is inside the bubble.
    const Surface ball = Surface::sphere(Vec3::Zero(), 2.0);
    Problem p = surface_problem(ball, Vec3(0.0, 0.0, 5.0), 0.8, 1500);
    p.control.value = 1.0;
    const Model model = build_initial_model(p);
    check_surface_film(model, p, Vec3(0, 0, 2.05), 1.0);
    // The contact line is the tangent circle of radius 0.8 projected onto the ball: the circle
    // of radius 0.8 * 2 / sqrt(4 + 0.64) at height 4 / sqrt(4.64).
    const Topology topo = build_topology(model.mesh);
    double worst = 0.0;
    for (int v : topo.boundary_loops[0]) {
      const Vec3 q = model.mesh.point(v);
      worst = std::max({worst, std::abs(std::hypot(q.x(), q.y()) - 1.6 / std::sqrt(4.64)),
                        std::abs(q.z() - 4.0 / std::sqrt(4.64))});
    }
    CHECK(worst < 1e-12);
  }
  SUBCASE("cylinder") {
    // A horizontal pipe of radius 1 along x; the bubble sits on top at x = 0.3.
    const Surface pipe = Surface::cylinder(Vec3::Zero(), Vec3::UnitX(), 1.0);
    Problem p = surface_problem(pipe, Vec3(0.3, 0.0, 3.0), 0.6, 1500);
    p.control.value = 0.5;
    const Model model = build_initial_model(p);
    check_surface_film(model, p, Vec3(0.3, 0, 1.05), 0.5);
  }
  SUBCASE("no volume control: a shallow cap of height 0.3 r") {
    const Surface table = Surface::plane(Vec3::Zero(), Vec3::UnitZ());
    Problem p = surface_problem(table, Vec3(1, 2, 3), 0.5, 800);
    p.control = {Control::Kind::T, 0.5};
    const Model model = build_initial_model(p);
    check_disk(model);
    double top = 0.0;
    for (int v = 0; v < model.mesh.num_vertices(); ++v) top = std::max(top, model.mesh.point(v).z());
    CHECK(top <= 0.15 + 1e-12);
    CHECK(top > 0.145);
    CHECK(enclosed_volume(model) > 0.0);
  }
}

TEST_CASE("initial free: on_surface input errors name the field") {
  const Surface table = Surface::plane(Vec3::Zero(), Vec3::UnitZ());
  const Surface ball = Surface::sphere(Vec3::Zero(), 1.0);
  const auto field = [](Problem p) { return invalid_field([&] { build_initial_model(p); }); };
  CHECK(field(surface_problem(table, Vec3::Zero(), 0.0, 500)) == "/boundaries/0/radius");
  CHECK(field(surface_problem(table, Vec3::Zero(), -1.0, 500)) == "/boundaries/0/radius");
  CHECK(field(surface_problem(table, Vec3::Zero(), std::nan(""), 500)) == "/boundaries/0/radius");
  CHECK(field(surface_problem(table, Vec3(std::nan(""), 0, 0), 1.0, 500)) == "/boundaries/0/center");
  CHECK(field(surface_problem(ball, Vec3(0, 0, 2), 1.0, 500)) == "/boundaries/0/radius");  // does not fit
  Problem p = surface_problem(table, Vec3::Zero(), 1.0, 500);
  p.control.value = 0.0;
  CHECK(field(p) == "/control/volume");
  p.control.value = 1.0;
  p.surface_boundaries.push_back(p.surface_boundaries[0]);
  CHECK(field(p) == "/boundaries");
}

namespace {

// The unit square frame as an open polyline from (1,1,0) via (0,1,0), (0,0,0) to (1,0,0), and a
// cable of length 1.2 closing it from (1,0,0) to (1,1,0).
Problem cable_problem(int vertices) {
  Problem p;
  p.boundaries = {Curve::polyline({{1, 1, 0}, {0, 1, 0}, {0, 0, 0}, {1, 0, 0}}, false)};
  p.cables = {CableSpec{Vec3(1, 0, 0), Vec3(1, 1, 0), 1.2}};
  p.vertices = vertices;
  return p;
}

// Half the central angle of the circular arc of length L over chord c: sin(a) / a = c / L,
// by Newton from pi/2 (the function is concave decreasing there; independent of the engine's
// bisection).
double half_angle(double c, double len) {
  double a = 1.5;
  for (int it = 0; it < 100; ++it) {
    const double f = std::sin(a) / a - c / len;
    const double df = (a * std::cos(a) - std::sin(a)) / (a * a);
    a -= f / df;
  }
  return a;
}

}  // namespace

TEST_CASE("initial free: a square frame closed by a cable of length 1.2") {
  for (int vertices : {200, 1500, 6000}) {
    CAPTURE(vertices);
    const Problem p = cable_problem(vertices);
    const Model model = build_initial_model(p);
    const Topology topo = check_disk(model);
    const std::vector<int>& loop = topo.boundary_loops[0];
    REQUIRE(model.curves.size() == 1);
    CHECK_FALSE(model.curves[0].closed());
    REQUIRE(model.cables.size() == 1);
    CHECK(model.cables[0].length == 1.2);
    CHECK((model.cables[0].from - Vec3(1, 0, 0)).norm() == 0.0);
    // The arc: half angle alpha with sin(alpha) / alpha = 1 / 1.2, radius R = 1.2 / (2 alpha),
    // bulging into the square (toward -x), centre on the chord's bisector y = 0.5 at
    // x = 1 + R cos(alpha) (the centre lies on the far side, x > 1, as alpha < pi / 2).
    const double alpha = half_angle(1.0, 1.2);
    const double radius = 1.2 / (2.0 * alpha);
    const Vec3 arc_center(1.0 + radius * std::cos(alpha), 0.5, 0.0);
    int ends = 0, corners = 0, cable_edges = 0, bad_cable = 0, bad_frame = 0;
    double length = 0.0;
    for (std::size_t k = 0; k < loop.size(); ++k) {
      const int v = loop[k], w = loop[(k + 1) % loop.size()];
      const Vec3 q = model.mesh.point(v);
      const VertexConstraint& c = model.constraints[v];
      length += (model.mesh.point(w) - q).norm();
      const bool cable_end = q == Vec3(1, 0, 0) || q == Vec3(1, 1, 0);
      if (cable_end) {
        ++ends;
        bad_cable += c.kind != VertexKind::Pinned || c.curve != 0;
      } else if (c.kind == VertexKind::Cable) {
        bad_cable += c.cable != 0 || std::abs((q - arc_center).norm() - radius) > 1e-12 || !(q.x() < 1.0);
      } else {
        bad_frame += c.kind != VertexKind::OnCurve || c.curve != 0 ||
                     (model.curves[0].closest_point(q) - q).norm() > 1e-15;
        corners += q == Vec3(0, 1, 0) || q == Vec3(0, 0, 0);
      }
      // An edge of the arc has a cable vertex at one end at least (or joins the two ends).
      const Vec3 r = model.mesh.point(w);
      const bool w_end = r == Vec3(1, 0, 0) || r == Vec3(1, 1, 0);
      cable_edges += c.kind == VertexKind::Cable || model.constraints[w].kind == VertexKind::Cable ||
                     (cable_end && w_end);
    }
    CHECK(ends == 2);
    CHECK(corners == 2);
    CHECK(bad_cable == 0);
    CHECK(bad_frame == 0);
    // The loop's length: the frame's 3 exactly (its corners are samples, its sides straight)
    // plus the m chords of the arc's equal steps, m 2 R sin(alpha / m); what the chords miss of
    // the arc's 1.2 is about 1.2 (2 alpha / m)^2 / 24.
    const int m = cable_edges;
    const double chords = m * 2.0 * radius * std::sin(alpha / m);
    CHECK(std::abs(length - (3.0 + chords)) < 1e-12);
    CHECK(1.2 - chords < 1.2 * std::pow(2.0 * alpha / m, 2) / 24.0 * 1.001);
    CHECK(1.2 - chords > 0.0);
    // Normals along +z: the loop runs counter-clockwise about it.
    int down = 0;
    for (const Face& f : model.mesh.faces) down += face_normal(model.mesh, f).z() <= 0.0;
    CHECK(down == 0);
    const double min_angle = angle_stats(model.mesh).min_angle_deg;
    CHECK(min_angle > 20.0);
    CHECK(std::abs(model.mesh.num_vertices() - vertices) <= 0.05 * vertices);
    // Flat: the frame and the arc lie in z = 0, and so do the harmonic heights.
    double zmax = 0.0;
    for (int v = 0; v < model.mesh.num_vertices(); ++v) zmax = std::max(zmax, std::abs(model.mesh.point(v).z()));
    CHECK(zmax < 1e-9);
    MESSAGE("cable film: " << model.mesh.num_vertices() << " vertices, " << loop.size() << " on the loop, "
                           << m << " cable edges, loop length " << length << " (3 + " << chords
                           << ", off by " << std::abs(length - 3.0 - chords) << "), min angle " << min_angle << " deg");
  }
}

TEST_CASE("initial free: cable loops in either direction, split frames and pinned frames") {
  SUBCASE("the cable given from (1,1,0) to (1,0,0)") {
    Problem p = cable_problem(1000);
    p.cables[0] = CableSpec{Vec3(1, 1, 0), Vec3(1, 0, 0), 1.2};
    const Model model = build_initial_model(p);
    check_disk(model);
    int cable = 0, inside = 0;
    for (int v = 0; v < model.mesh.num_vertices(); ++v)
      if (model.constraints[v].kind == VertexKind::Cable) {
        ++cable;
        inside += model.mesh.point(v).x() < 1.0;
      }
    CHECK(cable > 0);
    CHECK(inside == cable);
  }
  SUBCASE("a cable too long to bulge inward bulges outward") {
    // Length 3 over the chord 1: half angle alpha with sin(alpha) / alpha = 1/3 (about 2.28),
    // radius 3 / (2 alpha) = 0.66, so the arc spans 1.32 across and reaches 1.09 deep: inward it
    // would cross the frame.
    Problem p = cable_problem(1500);
    p.cables[0].length = 3.0;
    const Model model = build_initial_model(p);
    check_disk(model);
    int cable = 0, outside = 0, down = 0;
    for (int v = 0; v < model.mesh.num_vertices(); ++v)
      if (model.constraints[v].kind == VertexKind::Cable) {
        ++cable;
        outside += model.mesh.point(v).x() > 1.0;
      }
    for (const Face& f : model.mesh.faces) down += face_normal(model.mesh, f).z() <= 0.0;
    CHECK(cable > 0);
    CHECK(outside == cable);
    CHECK(down == 0);
    CHECK(angle_stats(model.mesh).min_angle_deg > 20.0);
  }
  SUBCASE("two polylines and two cables, one polyline reversed, pinned") {
    // Left side (0,0)->(0,1) and right side reversed (1,0)->(1,1) given as (1,1)->(1,0); cables
    // across the top and the bottom of length 1.1, both bulging inward.
    Problem p;
    p.boundaries = {Curve::polyline({{0, 0, 0}, {0, 1, 0}}, false), Curve::polyline({{1, 1, 0}, {1, 0, 0}}, false)};
    p.cables = {CableSpec{Vec3(0, 1, 0), Vec3(1, 1, 0), 1.1}, CableSpec{Vec3(0, 0, 0), Vec3(1, 0, 0), 1.1}};
    p.vertices = 1500;
    p.boundary_mode = BoundaryMode::Pin;
    const Model model = build_initial_model(p);
    check_disk(model);
    int cable[2] = {0, 0}, wrong = 0, pinned = 0;
    for (int v = 0; v < model.mesh.num_vertices(); ++v) {
      const VertexConstraint& c = model.constraints[v];
      const Vec3 q = model.mesh.point(v);
      if (c.kind == VertexKind::Cable) {
        ++cable[c.cable];
        // Cable 0 bulges down from the top, cable 1 up from the bottom.
        wrong += c.cable == 0 ? !(q.y() < 1.0) : !(q.y() > 0.0);
      } else if (c.kind == VertexKind::Pinned) {
        ++pinned;
        wrong += c.curve != (q.x() < 0.5 ? 0 : 1) || (model.curves[c.curve].closest_point(q) - q).norm() > 1e-15;
      }
    }
    CHECK(cable[0] > 0);
    CHECK(cable[1] > 0);
    CHECK(wrong == 0);
    CHECK(pinned >= 4);
    CHECK(angle_stats(model.mesh).min_angle_deg > 20.0);
  }
}

TEST_CASE("initial free: a saddle frame with a cable, and a straight edge with a cable") {
  SUBCASE("saddle") {
    // Three sides of the unit square lifted to z = 0.6 (x - 1/2)(y - 1/2), 30 points a side;
    // the cable joins (1,1,0.15) and (1,0,-0.15) (chord sqrt(1.09)) with length 1.3.
    std::vector<Vec3> pts;
    const auto lift = [](double x, double y) { return Vec3(x, y, 0.6 * (x - 0.5) * (y - 0.5)); };
    for (int k = 0; k < 30; ++k) pts.push_back(lift(1.0 - k / 30.0, 1.0));
    for (int k = 0; k < 30; ++k) pts.push_back(lift(0.0, 1.0 - k / 30.0));
    for (int k = 0; k <= 30; ++k) pts.push_back(lift(k / 30.0, 0.0));
    Problem p;
    p.boundaries = {Curve::polyline(pts, false)};
    p.cables = {CableSpec{pts.back(), pts.front(), 1.3}};
    p.vertices = 2000;
    const Model model = build_initial_model(p);
    const Topology topo = check_disk(model);
    int cable = 0, off = 0, down = 0;
    for (int v : topo.boundary_loops[0]) {
      const VertexConstraint& c = model.constraints[v];
      cable += c.kind == VertexKind::Cable;
      if (c.curve >= 0) off += (model.curves[0].closest_point(model.mesh.point(v)) - model.mesh.point(v)).norm() > 1e-12;
    }
    for (const Face& f : model.mesh.faces) down += face_normal(model.mesh, f).z() <= 0.0;
    CHECK(cable > 0);
    CHECK(off == 0);
    CHECK(down == 0);
    CHECK(angle_stats(model.mesh).min_angle_deg > 15.0);
  }
  SUBCASE("a straight polyline: the film lies in the horizontal plane through it") {
    // The fixed points are collinear, so no plane fits them; the arc of length 2 over the
    // chord 1 is drawn in the plane through the line closest to horizontal, z = 0.
    Problem p;
    p.boundaries = {Curve::polyline({{0, 0, 0}, {1, 0, 0}}, false)};
    p.cables = {CableSpec{Vec3(1, 0, 0), Vec3(0, 0, 0), 2.0}};
    p.vertices = 800;
    const Model model = build_initial_model(p);
    check_disk(model);
    double zmax = 0.0;
    for (int v = 0; v < model.mesh.num_vertices(); ++v) zmax = std::max(zmax, std::abs(model.mesh.point(v).z()));
    CHECK(zmax < 1e-9);
    CHECK(angle_stats(model.mesh).min_angle_deg > 20.0);
  }
}

TEST_CASE("initial free: cable input errors name the piece") {
  const auto field = [](Problem p) { return invalid_field([&] { build_initial_model(p); }); };
  Problem p = cable_problem(500);
  p.cables[0].to = Vec3(1, 0.9, 0);  // the loop does not close
  CHECK(field(p) == "/cables/0/to");
  p = cable_problem(500);
  p.cables[0].length = 0.9;  // shorter than its chord 1
  CHECK(field(p) == "/cables/0/length");
  p.cables[0].length = 1.0;  // a straight cable has no slack either
  CHECK(field(p) == "/cables/0/length");
  p = cable_problem(500);
  p.cables.push_back(p.cables[0]);  // a second cable over the same ends: two loops
  CHECK(field(p) == "/cables/1");
  p = cable_problem(500);
  p.cables.push_back(CableSpec{Vec3(5, 0, 0), Vec3(6, 0, 0), 2.0});  // apart from the loop
  CHECK(field(p) == "/cables/1");
  p = cable_problem(500);
  p.boundaries.push_back(Curve::circle(Vec3(5, 0, 0), Vec3::UnitZ(), 1.0));  // a closed curve
  CHECK(field(p) == "/boundaries/1");
  p = cable_problem(500);
  p.boundaries[0] = Curve::polyline({{1, 1, 0}, {0, 1, 0}, {0, 0, 0}, {1, 0, 0}});  // closed
  CHECK(field(p) == "/boundaries/0");
  p = cable_problem(500);
  p.boundaries.clear();
  CHECK(field(p) == "/boundaries");
  p = cable_problem(500);
  p.cables[0].to = p.cables[0].from;
  CHECK(field(p) == "/cables/0/to");
  // A frame that runs across the cable's chord at x = 0.5: the arc (sagitta about 0.5) crosses
  // it bulging either way.
  p.boundaries = {Curve::polyline({{1, 0, 0}, {1, 0.3, 0}, {0.5, 0.3, 0}, {0.5, -0.3, 0}, {0, -0.3, 0}, {0, 0, 0}},
                                  false)};
  p.cables = {CableSpec{Vec3(0, 0, 0), Vec3(1, 0, 0), 1.5}};
  CHECK(field(p) == "/cables/0/length");
}

}  // namespace plateau::engine
