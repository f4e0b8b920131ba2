// Tests of the initial bubble-cluster meshes (engine/src/initial/cluster.cpp): the double bubble,
// a chain, the triple bubble, clusters on a table and a hemisphere, checked for shared Plateau
// borders, orientation, volumes against exact region volumes, triangle quality, vertex count,
// determinism and input errors.
#include "initial/builders.hpp"
#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/model.hpp"
#include "plateau/engine/quality.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <vector>

namespace plateau::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Ball {
  Vec3 c;
  double r;
};

BodySpec volume_body(const Vec3& c, double volume, double radius = 0.0) {
  BodySpec b;
  b.center = c;
  b.radius = radius;
  b.control.kind = BodyControl::Kind::Volume;
  b.control.value = volume;
  return b;
}

Problem cluster_problem(std::vector<BodySpec> bodies, int vertices = 1000,
                        std::optional<Surface> support = std::nullopt) {
  Problem p;
  p.bodies = std::move(bodies);
  p.support = support;
  p.vertices = vertices;
  return p;
}

// The radius a body starts with, derived independently of the builder: the ball of the body's
// volume, or with its centre on the support the half ball of that volume.
double free_radius(double volume) { return std::cbrt(3.0 * volume / (4.0 * kPi)); }
double half_radius(double volume) { return std::cbrt(3.0 * volume / (2.0 * kPi)); }
// The general case, centre at height z above the support: the ball less the cap below it, by
// bisection on r between the free ball's radius and the half ball's.
double cut_radius(double volume, double z) {
  double lo = free_radius(volume), hi = half_radius(volume);
  for (int it = 0; it < 200; ++it) {
    const double r = 0.5 * (lo + hi);
    const double below = r > z ? kPi * (r - z) * (r - z) * (2.0 * r + z) / 3.0 : 0.0;
    (4.0 * kPi * r * r * r / 3.0 - below < volume ? lo : hi) = r;
  }
  return 0.5 * (lo + hi);
}

// Volume of the cap of height h cut from a ball of radius r.
double cap_volume(double r, double h) { return kPi * h * h * (3.0 * r - h) / 3.0; }

// Exact volume of ball a's power cell against ball b (two balls): the ball less the cap beyond
// their radical plane, which lies s = (d^2 + ra^2 - rb^2) / 2d from a's centre.
double two_ball_cell(const Ball& a, const Ball& b) {
  const double d = (a.c - b.c).norm();
  const double s = (d * d + a.r * a.r - b.r * b.r) / (2.0 * d);
  return 4.0 * kPi * a.r * a.r * a.r / 3.0 - cap_volume(a.r, a.r - s);
}

// Region volumes by columns: body i owns x when its power |x - c_i|^2 - r_i^2 is negative and
// the smallest, above the table if any. Along a line that is an interval, computed exactly (the
// ball gives a quadratic, each other body and the table a linear inequality), so only the
// midpoint rule over the n x n columns errs, at O(step^1.5) from the silhouettes. The columns
// run along a direction parallel to no wall or table of the tests (a column along a plane would
// fall wholly on one side of it: a first-order error). Checked against two_ball_cell in the
// double-bubble test.
std::vector<double> column_volumes(const std::vector<Ball>& balls, const Surface* table, int n) {
  const Vec3 d = Vec3(0.31, 0.47, 0.83).normalized();
  const Vec3 e1 = d.unitOrthogonal(), e2 = d.cross(e1);
  double lo1 = 1e300, hi1 = -1e300, lo2 = 1e300, hi2 = -1e300;
  for (const Ball& b : balls) {
    lo1 = std::min(lo1, b.c.dot(e1) - b.r);
    hi1 = std::max(hi1, b.c.dot(e1) + b.r);
    lo2 = std::min(lo2, b.c.dot(e2) - b.r);
    hi2 = std::max(hi2, b.c.dot(e2) + b.r);
  }
  const double ds = (hi1 - lo1) / n, dt = (hi2 - lo2) / n;
  std::vector<double> vol(balls.size(), 0.0);
  for (std::size_t i = 0; i < balls.size(); ++i) {
    const Ball& bi = balls[i];
    for (int is = 0; is < n; ++is) {
      for (int it = 0; it < n; ++it) {
        // The column p(z) = o + z d.
        const Vec3 o = (lo1 + (is + 0.5) * ds) * e1 + (lo2 + (it + 0.5) * dt) * e2;
        const Vec3 q = o - bi.c;
        const double along = q.dot(d), h2 = bi.r * bi.r - (q.squaredNorm() - along * along);
        if (h2 <= 0.0) continue;
        double z0 = -along - std::sqrt(h2), z1 = -along + std::sqrt(h2);
        // A linear condition g . p(z) + c >= 0.
        auto keep = [&](const Vec3& g, double c) {
          const double a = g.dot(d), b = g.dot(o) + c;
          if (a > 0.0) {
            z0 = std::max(z0, -b / a);
          } else if (a < 0.0) {
            z1 = std::min(z1, -b / a);
          } else if (b < 0.0) {
            z1 = z0;
          }
        };
        for (std::size_t k = 0; k < balls.size(); ++k) {
          if (k == i) continue;
          // power_k - power_i = 2 p.(c_i - c_k) + |c_k|^2 - r_k^2 - |c_i|^2 + r_i^2.
          keep(2.0 * (bi.c - balls[k].c), balls[k].c.squaredNorm() - balls[k].r * balls[k].r -
                                              bi.c.squaredNorm() + bi.r * bi.r);
        }
        if (table) keep(table->axis(), -table->axis().dot(table->point()));
        if (z1 > z0) vol[i] += (z1 - z0) * ds * dt;
      }
    }
  }
  return vol;
}

// A sheet is identified by its two sides: (i, -1) the outer sheet of body i, (i, j) a wall.
std::pair<int, int> sheet_of(const FaceBodies& fb) { return {fb.inside, fb.outside}; }

struct Measured {
  std::map<int, int> valence;  // edges per face count
  int border_edges_bad = 0;    // 3-face edges whose faces are not from three different sheets
  int contact_edges_bad = 0;   // 1-face edges not on the support
  int mixed_edges = 0;         // 2-face edges whose faces come from two sheets
  int misoriented = 0;         // 2-face edges of one sheet traversed the same way twice
  int wrong_side = 0;          // faces whose normal does not point from `inside` to `outside`
  int off_carrier = 0;         // face vertices off their sheet's sphere or plane
  int open_edges_off_support = 0;  // per body, unmatched directed edges not on the support
  std::vector<double> deficit_bound;  // per body: sum over its curved faces of area x sagitta
  double min_angle = 0.0;
};

Vec3 point(const Model& m, int v) { return m.mesh.point(v); }

Measured measure(const Model& m, const std::vector<Ball>& balls, const Surface* table) {
  Measured out;
  const int nb = static_cast<int>(balls.size());
  REQUIRE(m.face_bodies.size() == m.mesh.faces.size());
  REQUIRE(static_cast<int>(m.bodies.size()) == nb);
  REQUIRE(static_cast<int>(m.constraints.size()) == m.mesh.num_vertices());
  CHECK(m.curves.empty());
  const Topology topo = build_topology(m.mesh);
  for (int e = 0; e < topo.num_edges(); ++e) {
    const int val = topo.edge_valence(e);
    ++out.valence[val];
    const int a = topo.edges[e][0], b = topo.edges[e][1];
    std::vector<int> faces(topo.edge_face_list.begin() + topo.edge_face_offsets[e],
                           topo.edge_face_list.begin() + topo.edge_face_offsets[e + 1]);
    std::set<std::pair<int, int>> sheets;
    for (int f : faces) sheets.insert(sheet_of(m.face_bodies[f]));
    if (val == 1) {
      const bool ok = table && m.constraints[a].kind == VertexKind::OnSurface &&
                      m.constraints[b].kind == VertexKind::OnSurface &&
                      std::abs(table->signed_distance(point(m, a))) < 1e-12 &&
                      std::abs(table->signed_distance(point(m, b))) < 1e-12;
      if (!ok) ++out.contact_edges_bad;
    } else if (val == 2) {
      if (sheets.size() != 1) {
        ++out.mixed_edges;
      } else {
        // Opposite directions: one face runs a -> b, the other b -> a.
        int forward = 0;
        for (int f : faces) {
          const Face& t = m.mesh.faces[f];
          for (int k = 0; k < 3; ++k)
            if (t[k] == a && t[(k + 1) % 3] == b) ++forward;
        }
        if (forward != 1) ++out.misoriented;
      }
    } else if (val == 3) {
      if (sheets.size() != 3) ++out.border_edges_bad;
    }
  }
  out.deficit_bound.assign(nb, 0.0);
  for (int f = 0; f < m.mesh.num_faces(); ++f) {
    const Face& t = m.mesh.faces[f];
    const Vec3 a = point(m, t[0]), b = point(m, t[1]), c = point(m, t[2]);
    const Vec3 n2 = (b - a).cross(c - a);
    const Vec3 g = (a + b + c) / 3.0;
    const FaceBodies fb = m.face_bodies[f];
    REQUIRE(fb.inside >= 0);
    REQUIRE(fb.inside < nb);
    const Ball& bi = balls[fb.inside];
    if (fb.outside < 0) {
      if (n2.dot(g - bi.c) <= 0.0) ++out.wrong_side;
      for (const Vec3& p : {a, b, c})
        if (std::abs((p - bi.c).norm() - bi.r) > 1e-9) ++out.off_carrier;
      // The flat face lies within its circumcircle's sagitta of the sphere.
      const double la = (b - c).norm(), lb = (c - a).norm(), lc = (a - b).norm();
      const double area = 0.5 * n2.norm();
      const double rho = la * lb * lc / (4.0 * area);
      const double sag = bi.r - std::sqrt(std::max(0.0, bi.r * bi.r - rho * rho));
      out.deficit_bound[fb.inside] += area * sag;
    } else {
      const Ball& bj = balls[fb.outside];
      if (n2.dot(bj.c - bi.c) <= 0.0) ++out.wrong_side;
      for (const Vec3& p : {a, b, c}) {
        const double pi = (p - bi.c).squaredNorm() - bi.r * bi.r;
        const double pj = (p - bj.c).squaredNorm() - bj.r * bj.r;
        if (std::abs(pi - pj) > 1e-9) ++out.off_carrier;
      }
    }
  }
  // Each body's faces, seen from inside it, close up except along the support.
  for (int body = 0; body < nb; ++body) {
    std::map<std::pair<int, int>, int> directed;
    for (int f = 0; f < m.mesh.num_faces(); ++f) {
      const FaceBodies fb = m.face_bodies[f];
      if (fb.inside != body && fb.outside != body) continue;
      const Face& t = m.mesh.faces[f];
      for (int k = 0; k < 3; ++k) {
        int u = t[k], w = t[(k + 1) % 3];
        if (fb.outside == body) std::swap(u, w);
        auto it = directed.find({w, u});
        if (it != directed.end()) {
          if (--it->second == 0) directed.erase(it);
        } else {
          ++directed[{u, w}];
        }
      }
    }
    for (const auto& [e, count] : directed) {
      (void)count;
      const bool on_table = table && std::abs(table->signed_distance(point(m, e.first))) < 1e-12 &&
                            std::abs(table->signed_distance(point(m, e.second))) < 1e-12;
      if (!on_table) ++out.open_edges_off_support;
    }
  }
  out.min_angle = angle_stats(m.mesh).min_angle_deg;
  return out;
}

// The checks every cluster mesh must pass; `exact` are the bodies' region volumes, known to
// `exact_tol` (0 for closed forms, the quadrature's error otherwise).
void check_cluster(const Model& m, const std::vector<Ball>& balls, const Surface* table, int target,
                   const std::vector<double>& exact, double exact_tol) {
  CHECK_NOTHROW(check_model(m));
  const Measured r = measure(m, balls, table);
  std::string valences;
  for (const auto& [k, c] : r.valence) valences += " " + std::to_string(k) + ":" + std::to_string(c);
  CAPTURE(valences);
  for (const auto& [k, c] : r.valence) {
    CAPTURE(k);
    CHECK((k == 2 || k == 3 || (k == 1 && table)));
  }
  CHECK(r.valence.count(3) == 1);  // there are Plateau borders (the callers pass clusters)
  CHECK(r.border_edges_bad == 0);
  CHECK(r.contact_edges_bad == 0);
  CHECK(r.mixed_edges == 0);
  CHECK(r.misoriented == 0);
  CHECK(r.wrong_side == 0);
  CHECK(r.off_carrier == 0);
  CHECK(r.open_edges_off_support == 0);
  CHECK(is_orientable(m.mesh));  // the solver would report a non-orientable start as an event
  CHECK(r.min_angle > 20.0);
  const int nv = m.mesh.num_vertices();
  CAPTURE(nv);
  CHECK(std::abs(nv - target) <= 0.05 * target);
  // The mesh's vertices lie on the boundary of each (convex) region, so its polyhedron is
  // inscribed: its volume is below the exact one by the gaps between the flat faces and the
  // spheres. A face's gap at distance s from its circumcentre is (rho^2 - s^2) / 2R against the
  // sagitta rho^2 / 2R used for the bound; over an equilateral face the mean of s^2 is rho^2 / 4,
  // so the deficit is 3/4 of the bound (Poisson-disk faces: 0.69-0.73 measured).
  const std::vector<double> vol = body_volumes(m);
  for (std::size_t b = 0; b < balls.size(); ++b) {
    CAPTURE(b);
    CAPTURE(vol[b]);
    CAPTURE(exact[b]);
    CAPTURE(r.deficit_bound[b]);
    CHECK(exact[b] - vol[b] <= 0.8 * r.deficit_bound[b] + exact_tol);
    CHECK(exact[b] - vol[b] >= 0.6 * r.deficit_bound[b] - exact_tol);
  }
}

int count_on_surface(const Model& m) {
  int n = 0;
  for (const VertexConstraint& c : m.constraints) {
    if (c.kind == VertexKind::OnSurface) {
      CHECK(c.surface == 0);
      ++n;
    }
  }
  return n;
}

TEST_CASE("cluster: double bubble, equal and unequal volumes") {
  for (double v2 : {1.0, 0.5}) {
    CAPTURE(v2);
    const Problem p = cluster_problem({volume_body({-0.5, 0, 0}, 1.0), volume_body({0.5, 0, 0}, v2)});
    const Model m = build_initial_model(p);
    const std::vector<Ball> balls = {{{-0.5, 0, 0}, free_radius(1.0)}, {{0.5, 0, 0}, free_radius(v2)}};
    const std::vector<double> exact = {two_ball_cell(balls[0], balls[1]),
                                       two_ball_cell(balls[1], balls[0])};
    check_cluster(m, balls, nullptr, 1000, exact, 0.0);
    CHECK(m.surfaces.empty());
    CHECK(count_on_surface(m) == 0);
    CHECK(m.bodies[1].value == v2);
    // The quadrature used for the other layouts, against this closed form.
    const std::vector<double> grid = column_volumes(balls, nullptr, 400);
    for (int b = 0; b < 2; ++b) CHECK(std::abs(grid[b] - exact[b]) < 3e-5);  // measured 5.7e-6, 9.0e-6
  }
}

TEST_CASE("cluster: the volume deficit of the double bubble falls as h^2") {
  const std::vector<Ball> balls = {{{-0.5, 0, 0}, free_radius(1.0)}, {{0.5, 0, 0}, free_radius(1.0)}};
  const double exact = two_ball_cell(balls[0], balls[1]);
  std::vector<double> deficit;
  for (int n : {1000, 4000}) {
    const Model m = build_initial_model(
        cluster_problem({volume_body({-0.5, 0, 0}, 1.0), volume_body({0.5, 0, 0}, 1.0)}, n));
    check_cluster(m, balls, nullptr, n, {exact, exact}, 0.0);
    deficit.push_back(exact - body_volumes(m)[0]);
  }
  CAPTURE(deficit[0]);
  CAPTURE(deficit[1]);
  // Four times the vertices: h halves, the sagitta gap (h^2 / 8R per unit area) quarters.
  CHECK(deficit[0] / deficit[1] > 3.2);
  CHECK(deficit[0] / deficit[1] < 4.8);
}

TEST_CASE("cluster: a double bubble barely overlapping keeps its triangles shaped") {
  // Radii 0.6204 at distance 1.239: the wall is a disk of radius sqrt(r^2 - (d/2)^2) = 0.032, a
  // border circle of 0.20 at spacing h ~ 0.1, so its 6 edges are a third of a spacing: the
  // interior spacing is graded down to them (25.3 deg measured; 12.4 deg without the grading).
  const double r = free_radius(1.0), d = 1.239;
  const Model m = build_initial_model(
      cluster_problem({volume_body({0, 0, 0}, 1.0), volume_body({d, 0, 0}, 1.0)}));
  const std::vector<Ball> balls = {{{0, 0, 0}, r}, {{d, 0, 0}, r}};
  const double exact = two_ball_cell(balls[0], balls[1]);
  check_cluster(m, balls, nullptr, 1000, {exact, exact}, 0.0);
}

TEST_CASE("cluster: a linear chain of three bubbles") {
  const Problem p = cluster_problem(
      {volume_body({-1, 0, 0}, 1.0), volume_body({0, 0, 0}, 1.0), volume_body({1, 0, 0}, 1.0)});
  const Model m = build_initial_model(p);
  const double r = free_radius(1.0);
  const std::vector<Ball> balls = {{{-1, 0, 0}, r}, {{0, 0, 0}, r}, {{1, 0, 0}, r}};
  REQUIRE(2.0 > 2.0 * r);  // the end balls do not overlap: each cell is a ball less its caps
  const double one_cap = cap_volume(r, r - 0.5);
  const double ball = 4.0 * kPi * r * r * r / 3.0;
  check_cluster(m, balls, nullptr, 1000, {ball - one_cap, ball - 2.0 * one_cap, ball - one_cap}, 0.0);
}

// Three bodies of volume 1 with centres at distance d from the z axis, 120 degrees apart, at
// height 0.
std::vector<BodySpec> ring_of_three(double d, std::vector<Ball>& balls, double radius) {
  std::vector<BodySpec> bodies;
  for (int k = 0; k < 3; ++k) {
    const double a = 2.0 * kPi * k / 3.0;
    const Vec3 c(d * std::cos(a), d * std::sin(a), 0.0);
    bodies.push_back(volume_body(c, 1.0));
    balls.push_back({c, radius});
  }
  return bodies;
}

// Edges whose three faces are all walls (the triple line), checked to lie on the z axis.
int triple_line_edges(const Model& m) {
  const Topology topo = build_topology(m.mesh);
  int triple = 0;
  for (int e = 0; e < topo.num_edges(); ++e) {
    if (topo.edge_valence(e) != 3) continue;
    bool walls = true;
    for (int k = topo.edge_face_offsets[e]; k < topo.edge_face_offsets[e + 1]; ++k)
      walls = walls && m.face_bodies[topo.edge_face_list[k]].outside >= 0;
    if (!walls) continue;
    ++triple;
    for (int v : topo.edges[e]) CHECK(std::hypot(point(m, v).x(), point(m, v).y()) < 1e-9);
  }
  return triple;
}

TEST_CASE("cluster: the symmetric triple bubble") {
  // Radii 0.620 at distance 0.45 from the z axis: the axis is inside all three balls for
  // |z| < sqrt(0.620^2 - 0.45^2) = 0.427, and that stretch is the triple line where the three
  // walls meet; the outer sheets meet it at its two ends.
  std::vector<Ball> balls;
  const std::vector<BodySpec> bodies = ring_of_three(0.45, balls, free_radius(1.0));
  const Model m = build_initial_model(cluster_problem(bodies));
  // The double-bubble test bounds the quadrature error by 3e-5.
  check_cluster(m, balls, nullptr, 1000, column_volumes(balls, nullptr, 400), 3e-5);
  // 2 x 0.427 at spacing h ~ 0.09: about 9 edges.
  const int triple = triple_line_edges(m);
  CHECK(triple >= 6);
  CHECK(triple <= 14);
}

TEST_CASE("cluster: a hemisphere and clusters of two and three on a table") {
  const Surface table = Surface::plane({0, 0, 0}, {0, 0, 1});
  SUBCASE("one body: a hemisphere of radius 1") {
    // Volume 2 pi / 3 with the centre on the table: the half ball of radius 1.
    const Model m = build_initial_model(cluster_problem({volume_body({0, 0, 0}, 2.0 * kPi / 3.0)}, 1000, table));
    const Measured r = measure(m, {{{0, 0, 0}, 1.0}}, &table);
    CHECK(r.valence.size() == 2);
    CHECK(r.valence.count(3) == 0);
    CHECK(r.contact_edges_bad == 0);
    CHECK(r.misoriented == 0);
    CHECK(r.wrong_side == 0);
    CHECK(r.off_carrier == 0);
    CHECK(r.open_edges_off_support == 0);
    CHECK(r.min_angle > 20.0);
    CHECK(std::abs(m.mesh.num_vertices() - 1000) <= 50);
    const double vol = body_volumes(m)[0];
    CAPTURE(vol);
    CHECK(2.0 * kPi / 3.0 - vol <= 0.8 * r.deficit_bound[0]);  // as in check_cluster
    CHECK(2.0 * kPi / 3.0 - vol >= 0.6 * r.deficit_bound[0]);
    CHECK(count_on_surface(m) == r.valence.at(1));  // the contact circle: as many edges as vertices
    REQUIRE(m.surfaces.size() == 1);
    CHECK(m.surfaces[0].kind() == Surface::Kind::Plane);
  }
  SUBCASE("two bodies on the table: half a double bubble") {
    const Model m = build_initial_model(cluster_problem(
        {volume_body({-0.5, 0, 0}, 1.0), volume_body({0.5, 0, 0}, 1.0)}, 1000, table));
    const double r = half_radius(1.0);
    const std::vector<Ball> balls = {{{-0.5, 0, 0}, r}, {{0.5, 0, 0}, r}};
    // The table halves the free double bubble's cells.
    const double exact = 0.5 * two_ball_cell(balls[0], balls[1]);
    check_cluster(m, balls, &table, 1000, {exact, exact}, 0.0);
    CHECK(count_on_surface(m) > 0);
  }
  SUBCASE("three bodies on the table (paper Figure 17)") {
    // Half-ball radii 0.782 at distance 0.5 from the z axis: the triple line stands on the
    // table at the origin, where the three walls' contact lines meet.
    std::vector<Ball> balls;
    const std::vector<BodySpec> bodies = ring_of_three(0.5, balls, half_radius(1.0));
    const Model m = build_initial_model(cluster_problem(bodies, 1000, table));
    check_cluster(m, balls, &table, 1000, column_volumes(balls, &table, 400), 3e-5);
    CHECK(triple_line_edges(m) >= 4);
    int foot = 0;
    for (int v = 0; v < m.mesh.num_vertices(); ++v)
      if (point(m, v).norm() < 1e-9 && m.constraints[v].kind == VertexKind::OnSurface) ++foot;
    CHECK(foot == 1);
  }
  SUBCASE("three bodies on the table around a gap") {
    // At distance 0.8 > 0.782 the z axis is in no ball: no triple line; a narrow channel runs
    // up the axis from the table, lined by the three outer sheets, which meet the table there.
    std::vector<Ball> balls;
    const std::vector<BodySpec> bodies = ring_of_three(0.8, balls, half_radius(1.0));
    const Model m = build_initial_model(cluster_problem(bodies, 1000, table));
    check_cluster(m, balls, &table, 1000, column_volumes(balls, &table, 400), 3e-5);
    CHECK(triple_line_edges(m) == 0);
  }
}

TEST_CASE("cluster: four unequal bodies on a tilted table, off any symmetry") {
  const Surface table = Surface::plane({0, 0, -0.3}, {0, 0.1, 1});
  const std::vector<BodySpec> bodies = {
      volume_body({0.8, 0, 0.2}, 1.0), volume_body({-0.4, 0.69, 0.3}, 0.7),
      volume_body({-0.4, -0.69, 0}, 1.3), volume_body({0, 0, 0.9}, 0.8, 0.55)};
  const Model m = build_initial_model(cluster_problem(bodies, 2000, table));
  std::vector<Ball> balls;
  for (const BodySpec& b : bodies)
    balls.push_back({b.center, b.radius > 0.0 ? b.radius
                                              : cut_radius(b.control.value, table.signed_distance(b.center))});
  check_cluster(m, balls, &table, 2000, column_volumes(balls, &table, 400), 3e-5);
}

TEST_CASE("cluster: random layouts of one to six bodies, on a table or free") {
  // Seeded layouts: centres in [-1, 1]^3 (on a table: heights in [0, 0.6], some on it),
  // volumes 0.3-1.8, some radii given. Those the builder refuses (bodies apart, inside others,
  // empty cells) are skipped; every mesh it builds must pass the structural and volume checks.
  // Close junctions make short border pieces and nearly touching cuts thin strips of sheet, so
  // no angle bound holds in general: each mesh must only be free of degenerate triangles. (23 of
  // the 40 build; 20 of those have a smallest angle over 15 deg, the others 2.2, 5.2, 7.3 deg.)
  int built = 0;
  for (int layout = 0; layout < 40; ++layout) {
    CAPTURE(layout);
    std::mt19937_64 rng(1000 + layout);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const int nb = 1 + static_cast<int>(u(rng) * 6);
    const bool on_table = u(rng) < 0.5;
    std::vector<BodySpec> bodies;
    for (int k = 0; k < nb; ++k) {
      Vec3 c(2.0 * u(rng) - 1.0, 2.0 * u(rng) - 1.0, on_table ? 0.6 * u(rng) : 2.0 * u(rng) - 1.0);
      if (on_table && u(rng) < 0.3) c.z() = 0.0;
      const double volume = 0.3 + 1.5 * u(rng);
      bodies.push_back(volume_body(c, volume, u(rng) < 0.2 ? 0.5 + 0.5 * u(rng) : 0.0));
    }
    const Surface table = Surface::plane({0, 0, 0}, {0, 0, 1});
    Problem p = cluster_problem(bodies, 1000, on_table ? std::optional<Surface>(table) : std::nullopt);
    p.seed = layout;
    Model m;
    try {
      m = build_initial_model(p);
    } catch (const InvalidInput&) {
      continue;
    }
    ++built;
    std::vector<Ball> balls;
    for (const BodySpec& b : bodies) {
      const double z = on_table ? b.center.z() : std::numeric_limits<double>::infinity();
      balls.push_back({b.center, b.radius > 0.0 ? b.radius : cut_radius(b.control.value, z)});
    }
    const Surface* t = on_table ? &table : nullptr;
    CHECK_NOTHROW(check_model(m));
    const Measured r = measure(m, balls, t);
    CHECK(r.contact_edges_bad == 0);
    CHECK(r.misoriented == 0);
    CHECK(r.wrong_side == 0);
    CHECK(r.off_carrier == 0);
    CHECK(r.open_edges_off_support == 0);
    CHECK(r.border_edges_bad == 0);
    CHECK(r.mixed_edges == 0);
    for (const auto& [k, c] : r.valence) {
      CAPTURE(k);
      CHECK((k == 2 || k == 3 || (k == 1 && on_table)));
    }
    CHECK(r.min_angle > 1.0);
    CHECK(std::abs(m.mesh.num_vertices() - 1000) <= 50);
    const std::vector<double> exact = column_volumes(balls, t, 400), vol = body_volumes(m);
    for (int b = 0; b < nb; ++b) {
      CAPTURE(b);
      CHECK(exact[b] - vol[b] <= 0.8 * r.deficit_bound[b] + 3e-5);
      CHECK(exact[b] - vol[b] >= 0.6 * r.deficit_bound[b] - 3e-5);
    }
  }
  CHECK(built >= 20);
}

TEST_CASE("cluster: the same seed gives the same mesh, another seed another") {
  Problem p = cluster_problem({volume_body({-0.5, 0, 0}, 1.0), volume_body({0.5, 0, 0}, 0.5)});
  const Model a = build_initial_model(p), b = build_initial_model(p);
  CHECK(a.mesh.x == b.mesh.x);
  CHECK(a.mesh.faces == b.mesh.faces);
  p.seed = 2;
  const Model c = build_initial_model(p);
  CHECK((c.mesh.x.size() != a.mesh.x.size() || c.mesh.x != a.mesh.x));
}

TEST_CASE("cluster: random sampling and pressure-controlled bodies") {
  const std::vector<Ball> balls = {{{-0.5, 0, 0}, 0.7}, {{0.5, 0, 0}, free_radius(1.0)}};
  BodySpec pressured = volume_body({-0.5, 0, 0}, 0.0, 0.7);
  pressured.control = {BodyControl::Kind::Pressure, 2.0 / 0.7};
  Problem p = cluster_problem({pressured, volume_body({0.5, 0, 0}, 1.0)});
  p.sampling = Sampling::Random;
  const Model m = build_initial_model(p);
  CHECK(m.bodies[0].kind == BodyControl::Kind::Pressure);
  CHECK(m.bodies[0].value == doctest::Approx(2.0 / 0.7));
  const Measured r = measure(m, balls, nullptr);
  CHECK(r.border_edges_bad == 0);
  CHECK(r.mixed_edges == 0);
  CHECK(r.misoriented == 0);
  CHECK(r.wrong_side == 0);
  CHECK(r.open_edges_off_support == 0);
  // Rejection-thinned uniform points keep 0.3 h apart: no Poisson angle bound, but no slivers.
  CHECK(r.min_angle > 1.0);
  CHECK(std::abs(m.mesh.num_vertices() - 1000) <= 200);
  const std::vector<double> vol = body_volumes(m);
  CHECK(vol[0] <= two_ball_cell(balls[0], balls[1]));
  CHECK(two_ball_cell(balls[0], balls[1]) - vol[0] <= r.deficit_bound[0]);
}

std::string error_field(const Problem& p) {
  try {
    (void)detail::build_cluster(p);
  } catch (const InvalidInput& e) {
    return e.field();
  }
  return "(no error)";
}

TEST_CASE("cluster: invalid inputs name their field") {
  const BodySpec a = volume_body({-0.5, 0, 0}, 1.0), b = volume_body({0.5, 0, 0}, 1.0);
  CHECK(error_field(cluster_problem({})) == "/bodies");
  {
    Problem p = cluster_problem({a, b});
    p.support = Surface::sphere({0, 0, -2}, 1.0);
    CHECK(error_field(p) == "/support/type");
  }
  BodySpec bad = b;
  bad.center.x() = std::numeric_limits<double>::quiet_NaN();
  CHECK(error_field(cluster_problem({a, bad})) == "/bodies/1/center");
  bad = a;
  bad.radius = -1.0;
  CHECK(error_field(cluster_problem({bad, b})) == "/bodies/0/radius");
  bad = b;
  bad.control.value = 0.0;
  CHECK(error_field(cluster_problem({a, bad})) == "/bodies/1/volume");
  bad = a;
  bad.control = {BodyControl::Kind::Pressure, 3.0};
  CHECK(error_field(cluster_problem({bad, b})) == "/bodies/0/radius");
  bad.control.value = std::numeric_limits<double>::infinity();
  bad.radius = 0.7;
  CHECK(error_field(cluster_problem({bad, b})) == "/bodies/0/pressure");
  // Too far: radii 0.62 each, centres 3 apart from the others.
  CHECK(error_field(cluster_problem({a, b, volume_body({3.5, 0, 0}, 1.0)})) == "/bodies/2");
  // Radius 0.3 at distance 0.2 from a ball of radius 0.62: inside it.
  CHECK(error_field(cluster_problem({a, volume_body({-0.3, 0, 0}, 0.01, 0.3), b})) == "/bodies/1");
  {
    // A small ball in the crease above the wall of two unit balls: it is inside neither
    // (0.901 + 0.1 > 1), but where its power is below both others' needs 1.5 z - |x| > 1.3025
    // (the radical-plane inequalities), and in the ball 1.5 z - |x| <= 1.5 * 0.85: empty.
    const BodySpec u0 = volume_body({-0.5, 0, 0}, 1.0, 1.0), u2 = volume_body({0.5, 0, 0}, 1.0, 1.0);
    CHECK(error_field(cluster_problem({u0, volume_body({0, 0, 0.75}, 1.0, 0.1), u2})) == "/bodies/1");
  }
  {
    Problem p = cluster_problem({a, volume_body({0.5, 0, -0.1}, 1.0)});
    p.support = Surface::plane({0, 0, 0}, {0, 0, 1});
    CHECK(error_field(p) == "/bodies/1/center");
  }
}

}  // namespace
}  // namespace plateau::engine
