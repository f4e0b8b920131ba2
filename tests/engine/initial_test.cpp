// Tests of the initial surfaces: the Delaunay triangulation, the samplers and the generated
// disk, tube and sphere models, plus user meshes and input errors.
#include "plateau/engine/initial.hpp"
#include "plateau/engine/errors.hpp"
#include "plateau/engine/io.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace plateau::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Twice the signed area of (a, b, c) in long double: exact enough to see CCW on test inputs.
long double cross2(const std::vector<double>& xy, int a, int b, int c) {
  const long double ax = xy[2 * a], ay = xy[2 * a + 1];
  return (static_cast<long double>(xy[2 * b]) - ax) * (xy[2 * c + 1] - ay) -
         (static_cast<long double>(xy[2 * b + 1]) - ay) * (xy[2 * c] - ax);
}

// Convex hull (Andrew's monotone chain) keeping collinear hull points, counter-clockwise.
std::vector<int> hull_with_collinear(const std::vector<double>& xy) {
  const int n = static_cast<int>(xy.size() / 2);
  std::vector<int> idx(n);
  for (int i = 0; i < n; ++i) idx[i] = i;
  std::sort(idx.begin(), idx.end(), [&](int i, int j) {
    return xy[2 * i] != xy[2 * j] ? xy[2 * i] < xy[2 * j] : xy[2 * i + 1] < xy[2 * j + 1];
  });
  std::vector<int> h(2 * n);
  int k = 0;
  for (int i = 0; i < n; ++i) {
    while (k >= 2 && cross2(xy, h[k - 2], h[k - 1], idx[i]) < 0) --k;
    h[k++] = idx[i];
  }
  for (int i = n - 2, t = k + 1; i >= 0; --i) {
    while (k >= t && cross2(xy, h[k - 2], h[k - 1], idx[i]) < 0) --k;
    h[k++] = idx[i];
  }
  h.resize(k - 1);
  return h;
}

long double polygon_area(const std::vector<double>& xy, const std::vector<int>& poly) {
  long double a = 0.0;
  for (std::size_t i = 1; i + 1 < poly.size(); ++i) a += cross2(xy, poly[0], poly[i], poly[i + 1]);
  return a / 2;
}

// A valid triangulation of the convex hull: every face CCW and non-degenerate, every point
// used, faces = 2n - h - 2 (Euler with h points on the hull boundary), areas sum to the hull's,
// every interior edge shared by exactly two faces with opposite directions.
void check_triangulation(const std::vector<double>& xy, const std::vector<Face>& faces) {
  const int n = static_cast<int>(xy.size() / 2);
  const std::vector<int> hull = hull_with_collinear(xy);
  CHECK(static_cast<int>(faces.size()) == 2 * n - static_cast<int>(hull.size()) - 2);
  std::vector<char> used(n, 0);
  long double area = 0.0;
  int not_ccw = 0;
  std::vector<std::uint64_t> half;  // directed edges a -> b as (a << 32) | b
  auto key = [](int a, int b) {
    return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b);
  };
  for (const Face& f : faces) {
    const long double c = cross2(xy, f[0], f[1], f[2]);
    if (!(c > 0)) ++not_ccw;
    area += c / 2;
    for (int k = 0; k < 3; ++k) {
      used[f[k]] = 1;
      half.push_back(key(f[k], f[(k + 1) % 3]));
    }
  }
  CHECK(not_ccw == 0);
  CHECK(std::count(used.begin(), used.end(), 1) == n);
  const long double hull_area = polygon_area(xy, hull);
  CHECK(static_cast<double>(std::abs(area - hull_area)) <= 1e-9 * static_cast<double>(hull_area));
  std::sort(half.begin(), half.end());
  CHECK(std::adjacent_find(half.begin(), half.end()) == half.end());  // no directed edge twice
  int unmatched = 0;
  for (std::uint64_t e : half) {
    const std::uint64_t twin = (e << 32) | (e >> 32);
    unmatched += !std::binary_search(half.begin(), half.end(), twin);
  }
  CHECK(unmatched == static_cast<int>(hull.size()));  // the hull edges, once each
}

// Largest value of the in-circle determinant of any point against any face, relative to the
// scale: <= ~0 for a Delaunay triangulation (cocircular ties are allowed).
double worst_incircle(const std::vector<double>& xy, const std::vector<Face>& faces) {
  const int n = static_cast<int>(xy.size() / 2);
  double worst = -1.0;
  for (const Face& f : faces) {
    for (int d = 0; d < n; ++d) {
      if (d == f[0] || d == f[1] || d == f[2]) continue;
      long double m[3][3];
      for (int k = 0; k < 3; ++k) {
        const long double dx = static_cast<long double>(xy[2 * f[k]]) - xy[2 * d];
        const long double dy = static_cast<long double>(xy[2 * f[k] + 1]) - xy[2 * d + 1];
        m[k][0] = dx;
        m[k][1] = dy;
        m[k][2] = dx * dx + dy * dy;
      }
      const long double det = m[0][0] * (m[1][1] * m[2][2] - m[2][1] * m[1][2]) -
                              m[1][0] * (m[0][1] * m[2][2] - m[2][1] * m[0][2]) +
                              m[2][0] * (m[0][1] * m[1][2] - m[1][1] * m[0][2]);
      worst = std::max(worst, static_cast<double>(det));
    }
  }
  return worst;
}

std::vector<double> random_points(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> xy(2 * n);
  for (double& c : xy) c = u(rng);
  return xy;
}

// Smallest triangle angle in degrees.
double min_angle_deg(const Mesh& mesh) {
  double worst = 180.0;
  for (const Face& f : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      const Vec3 a = mesh.point(f[k]);
      const Vec3 e1 = mesh.point(f[(k + 1) % 3]) - a, e2 = mesh.point(f[(k + 2) % 3]) - a;
      const double ang = std::atan2(e1.cross(e2).norm(), e1.dot(e2)) * 180.0 / kPi;
      worst = std::min(worst, ang);
    }
  }
  return worst;
}

int euler_characteristic(const Mesh& mesh, const Topology& topo) {
  return mesh.num_vertices() - topo.num_edges() + mesh.num_faces();
}

Vec3 face_normal(const Mesh& mesh, const Face& f) {
  const Vec3 a = mesh.point(f[0]);
  return (mesh.point(f[1]) - a).cross(mesh.point(f[2]) - a);
}

// Share of interior vertices whose valence is not 6: a regular lattice has none.
double non_six_share(const Model& model, const Topology& topo) {
  std::vector<int> valence(model.mesh.num_vertices(), 0);
  for (const auto& e : topo.edges) {
    ++valence[e[0]];
    ++valence[e[1]];
  }
  int interior = 0, odd = 0;
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    if (model.constraints[v].kind != VertexKind::Free) continue;
    ++interior;
    odd += valence[v] != 6;
  }
  return interior > 0 ? static_cast<double>(odd) / interior : 0.0;
}

// The common checks of a generated model: a manifold, consistent mesh with the expected
// topology, constraints on exactly the boundary vertices, each on its own curve.
Topology check_generated(const Model& model, int euler, int loops) {
  check_model(model);
  const Topology topo = build_topology(model.mesh);
  CHECK(topo.components == 1);
  CHECK(topo.non_manifold_edges == 0);
  CHECK(topo.non_manifold_vertices == 0);
  CHECK(euler_characteristic(model.mesh, topo) == euler);
  CHECK(static_cast<int>(topo.boundary_loops.size()) == loops);
  std::vector<char> on_boundary(model.mesh.num_vertices(), 0);
  for (const auto& he : topo.boundary) on_boundary[he.from] = 1;
  int wrong = 0, off_curve = 0;
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    const VertexConstraint& c = model.constraints[v];
    if (on_boundary[v] != (c.kind != VertexKind::Free)) ++wrong;
    if (on_boundary[v] && c.curve >= 0) {
      const Vec3 p = model.mesh.point(v);
      if ((model.curves[c.curve].closest_point(p) - p).norm() > 1e-9) ++off_curve;
    }
  }
  CHECK(wrong == 0);
  CHECK(off_curve == 0);
  // Each boundary loop lies on a single curve.
  for (const auto& loop : topo.boundary_loops) {
    const int c = model.constraints[loop[0]].curve;
    int mixed = 0;
    for (int v : loop) mixed += model.constraints[v].curve != c;
    CHECK(mixed == 0);
  }
  return topo;
}

Curve saddle_polyline(int points) {
  std::vector<Vec3> p;
  for (int k = 0; k < points; ++k) {
    const double s = 2.0 * kPi * k / points;
    p.emplace_back(std::cos(s), std::sin(s), 0.5 * std::cos(2.0 * s));
  }
  return Curve::polyline(p);
}

Problem disk_problem(const Curve& curve, int vertices) {
  Problem p;
  p.boundaries = {curve};
  p.vertices = vertices;
  return p;
}

Problem tube_problem(int vertices, const Vec3& normal1) {
  Problem p;
  p.boundaries = {Curve::circle(Vec3(0, 0, -0.5), Vec3::UnitZ(), 1.0),
                  Curve::circle(Vec3(0, 0, 0.5), normal1, 1.0)};
  p.vertices = vertices;
  return p;
}

template <class F>
std::string invalid_field(F&& f) {
  try {
    f();
  } catch (const InvalidInput& e) {
    return e.field();
  }
  return "(no InvalidInput)";
}

}  // namespace

TEST_CASE("initial: delaunay on random points is Delaunay and covers the hull") {
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    CAPTURE(seed);
    const int n = static_cast<int>(5 + 40 * seed);
    const std::vector<double> xy = random_points(n, seed);
    const std::vector<Face> faces = delaunay_2d(xy);
    check_triangulation(xy, faces);
    CHECK(worst_incircle(xy, faces) <= 1e-15);
  }
}

TEST_CASE("initial: delaunay on cocircular and lattice points stays valid") {
  SUBCASE("points on a circle plus the centre") {
    for (int n : {3, 4, 7, 64, 500}) {
      CAPTURE(n);
      std::vector<double> xy;
      for (int k = 0; k < n; ++k) {
        xy.push_back(std::cos(2.0 * kPi * k / n));
        xy.push_back(std::sin(2.0 * kPi * k / n));
      }
      xy.insert(xy.end(), {0.0, 0.0});
      const std::vector<Face> faces = delaunay_2d(xy);
      check_triangulation(xy, faces);
      CHECK(worst_incircle(xy, faces) <= 1e-12);
    }
  }
  SUBCASE("points on a circle only") {
    std::vector<double> xy;
    for (int k = 0; k < 360; ++k) {
      xy.push_back(3.0 * std::cos(2.0 * kPi * k / 360));
      xy.push_back(3.0 * std::sin(2.0 * kPi * k / 360));
    }
    check_triangulation(xy, delaunay_2d(xy));
  }
  SUBCASE("a square lattice: every cell cocircular, collinear hull points") {
    std::vector<double> xy;
    for (int i = 0; i < 30; ++i) {
      for (int j = 0; j < 30; ++j) xy.insert(xy.end(), {0.1 * i, 0.1 * j});
    }
    const std::vector<Face> faces = delaunay_2d(xy);
    check_triangulation(xy, faces);
    CHECK(worst_incircle(xy, faces) <= 1e-12);
  }
  SUBCASE("two concentric circles and a line of collinear points") {
    std::vector<double> xy;
    for (int k = 0; k < 100; ++k) {
      const double a = 2.0 * kPi * k / 100;
      xy.insert(xy.end(),
                {std::cos(a), std::sin(a), 5.0 * std::cos(a + 0.01), 5.0 * std::sin(a + 0.01)});
    }
    for (int k = 1; k < 20; ++k) xy.insert(xy.end(), {1.5 + 0.1 * k, 0.3});
    check_triangulation(xy, delaunay_2d(xy));
  }
}

TEST_CASE("initial: delaunay on 100k points") {
  const std::vector<double> xy = random_points(100000, 7);
  const std::vector<Face> faces = delaunay_2d(xy);
  check_triangulation(xy, faces);
}

TEST_CASE("initial: delaunay degenerate and invalid input") {
  CHECK(delaunay_2d({}).empty());
  CHECK(delaunay_2d({0.0, 0.0, 1.0, 0.0, 2.0, 0.0}).empty());  // collinear: no triangle
  const std::vector<Face> one = delaunay_2d({0.0, 0.0, 1.0, 0.0, 0.0, 1.0});
  REQUIRE(one.size() == 1);
  CHECK(invalid_field([] { delaunay_2d({0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0}); }) == "point 3");
  CHECK_THROWS_AS(delaunay_2d({0.0, 0.0, 1.0}), InvalidInput);
  CHECK_THROWS_AS(delaunay_2d({0.0, 0.0, 1.0, NAN, 0.0, 1.0}), InvalidInput);
}

TEST_CASE("initial: poisson disk in the unit disk") {
  for (int count : {50, 2000}) {
    CAPTURE(count);
    const std::vector<double> xy = poisson_disk_in_disk(count, 0.1, 42);
    const int n = static_cast<int>(xy.size() / 2);
    CHECK(std::abs(n - count) <= std::max(2, count / 50));
    double min_d2 = 1e300, max_r = 0.0;
    for (int i = 0; i < n; ++i) {
      max_r = std::max(max_r, std::hypot(xy[2 * i], xy[2 * i + 1]));
      for (int j = i + 1; j < n; ++j) {
        const double dx = xy[2 * i] - xy[2 * j], dy = xy[2 * i + 1] - xy[2 * j + 1];
        min_d2 = std::min(min_d2, dx * dx + dy * dy);
      }
    }
    CHECK(max_r < 0.9);
    // Poisson-disk: no pair much closer than the mean spacing of a hexagonal packing would be.
    const double hex = std::sqrt(2.0 * kPi * 0.81 / (std::sqrt(3.0) * n));
    CHECK(std::sqrt(min_d2) > 0.6 * hex);
    CHECK(poisson_disk_in_disk(count, 0.1, 42) == xy);  // seeded
  }
  CHECK_THROWS_AS(poisson_disk_in_disk(10, 1.0, 1), InvalidInput);
}

TEST_CASE("initial: disk on a circle") {
  const Vec3 center(0.5, -1.0, 2.0);
  const Vec3 normal = Vec3(1.0, 1.0, 1.0).normalized();
  const double radius = 2.0;
  for (int vertices : {200, 1000, 5000}) {
    CAPTURE(vertices);
    const Model model =
        build_initial_model(disk_problem(Curve::circle(center, normal, radius), vertices));
    const Topology topo = check_generated(model, 1, 1);
    CHECK(std::abs(model.mesh.num_vertices() - vertices) <= 0.05 * vertices);
    int off_circle = 0, wrong_side = 0;
    for (int v : topo.boundary_loops[0]) {
      const Vec3 d = model.mesh.point(v) - center;
      if (std::abs(d.norm() - radius) > 1e-9 || std::abs(d.dot(normal)) > 1e-9) ++off_circle;
    }
    for (const Face& f : model.mesh.faces)
      wrong_side += face_normal(model.mesh, f).dot(normal) <= 0;
    CHECK(off_circle == 0);
    CHECK(wrong_side == 0);
    CHECK(min_angle_deg(model.mesh) >= 15.0);
    CHECK(non_six_share(model, topo) > 0.2);  // docs/METHOD.md section 6: keep 5/7 defects
    // Boundary spacing close to the interior edge length h of the vertex budget.
    const double h = std::sqrt(2.0 * kPi * radius * radius / (std::sqrt(3.0) * vertices));
    const double spacing = 2.0 * kPi * radius / topo.boundary_loops[0].size();
    CHECK(spacing == doctest::Approx(h).epsilon(0.05));
  }
}

TEST_CASE("initial: disk on a saddle polyline") {
  const Model model = build_initial_model(disk_problem(saddle_polyline(400), 3000));
  const Topology topo = check_generated(model, 1, 1);
  CHECK(std::abs(model.mesh.num_vertices() - 3000) <= 150);
  // The harmonic extension of this boundary is z = r^2 cos(2 theta) / 2, a graph over the disk:
  // every face looks up.
  int down = 0;
  for (const Face& f : model.mesh.faces) down += face_normal(model.mesh, f).z() <= 0;
  CHECK(down == 0);
  double worst = 0.0;
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    const Vec3 p = model.mesh.point(v);
    const double r2 = p.x() * p.x() + p.y() * p.y();
    const double theta = std::atan2(p.y(), p.x());
    worst = std::max(worst, std::abs(p.z() - 0.5 * r2 * std::cos(2.0 * theta)));
  }
  CHECK(worst < 0.02);
  CHECK(min_angle_deg(model.mesh) > 10.0);
}

TEST_CASE("initial: disk on non-convex planar loops does not fold") {
  std::vector<std::pair<std::string, std::vector<Vec3>>> loops;
  loops.push_back({"L-shape", {{0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1, 1, 0}, {1, 2, 0}, {0, 2, 0}}});
  std::vector<Vec3> flower, crescent;
  for (int k = 0; k < 300; ++k) {
    const double t = 2.0 * kPi * k / 300;
    const double r = 1.0 + 0.3 * std::cos(5.0 * t);
    flower.emplace_back(r * std::cos(t), r * std::sin(t), 0.0);
  }
  for (int k = 0; k <= 150; ++k) {  // outer arc, then the inner arc back: a C
    const double t = (-150.0 + 2.0 * k) * kPi / 180.0;
    crescent.emplace_back(std::cos(t), std::sin(t), 0.0);
  }
  for (int k = 149; k >= 1; --k) {
    const double t = (-140.0 + 280.0 * k / 150) * kPi / 180.0;
    crescent.emplace_back(0.4 + 0.5 * std::cos(t), 0.5 * std::sin(t), 0.0);
  }
  loops.push_back({"flower", flower});
  loops.push_back({"crescent", crescent});
  for (const auto& [name, points] : loops) {
    CAPTURE(name);
    const Curve curve = Curve::polyline(points);
    const Model model = build_initial_model(disk_problem(curve, 2000));
    check_generated(model, 1, 1);
    CHECK(std::abs(model.mesh.num_vertices() - 2000) <= 100);
    int flipped = 0;
    for (const Face& f : model.mesh.faces) {
      flipped += face_normal(model.mesh, f).dot(curve.normal()) <= 0;
    }
    CHECK(flipped == 0);
    CHECK(min_angle_deg(model.mesh) >= 15.0);
  }
}

TEST_CASE("initial: disk on a loop whose projection crosses itself") {
  // A tennis-ball seam: its projection along its (vanishing) vector area is self-intersecting,
  // so the disk comes from the round parameter disk instead of the mean plane.
  std::vector<Vec3> seam;
  const double a = 0.5, b = 0.5;
  for (int k = 0; k < 400; ++k) {
    const double t = 2.0 * kPi * k / 400;
    seam.emplace_back(a * std::cos(t) + b * std::cos(3.0 * t),
                      a * std::sin(t) - b * std::sin(3.0 * t),
                      2.0 * std::sqrt(a * b) * std::sin(2.0 * t));
  }
  const Model model = build_initial_model(disk_problem(Curve::polyline(seam), 1000));
  check_generated(model, 1, 1);
  CHECK(std::abs(model.mesh.num_vertices() - 1000) <= 50);
}

TEST_CASE("initial: disk boundary modes and random sampling") {
  Problem p = disk_problem(Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 1.0), 800);
  p.boundary_mode = BoundaryMode::Pin;
  p.sampling = Sampling::Random;
  p.seed = 9;
  const Model model = build_initial_model(p);
  const Topology topo = check_generated(model, 1, 1);
  for (int v : topo.boundary_loops[0]) {
    CHECK(model.constraints[v].kind == VertexKind::Pinned);
    CHECK(model.constraints[v].curve == 0);
  }
  CHECK(std::abs(model.mesh.num_vertices() - 800) <= 40);
  CHECK(min_angle_deg(model.mesh) > 1.0);  // rejection at 0.3 h keeps slivers out
  CHECK(non_six_share(model, topo) > 0.3);
  // The same seed gives the same mesh; another seed a different one.
  const Model again = build_initial_model(p);
  CHECK(again.mesh.x == model.mesh.x);
  p.seed = 10;
  CHECK(build_initial_model(p).mesh.x != model.mesh.x);
}

TEST_CASE("initial: small disk at the lower vertex limit") {
  const Model model =
      build_initial_model(disk_problem(Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 1.0), 20));
  check_generated(model, 1, 1);
  CHECK(std::abs(model.mesh.num_vertices() - 20) <= 3);
}

TEST_CASE("initial: tube between two rings") {
  for (const Vec3& normal1 : {Vec3(Vec3::UnitZ()), Vec3(-Vec3::UnitZ())}) {
    CAPTURE(normal1.z());
    const int vertices = 2000;
    const Model model = build_initial_model(tube_problem(vertices, normal1));
    const Topology topo = check_generated(model, 0, 2);
    CHECK(std::abs(model.mesh.num_vertices() - vertices) <= 0.05 * vertices);
    int inward = 0;
    for (const Face& f : model.mesh.faces) {
      const Vec3 g = (model.mesh.point(f[0]) + model.mesh.point(f[1]) + model.mesh.point(f[2])) / 3;
      inward += face_normal(model.mesh, f).dot(Vec3(g.x(), g.y(), 0.0)) <= 0;
    }
    CHECK(inward == 0);
    // Aligned loops: the ruled surface between equal coaxial rings is the cylinder itself.
    double off = 0.0;
    for (int v = 0; v < model.mesh.num_vertices(); ++v) {
      const Vec3 p = model.mesh.point(v);
      off = std::max(off, std::abs(std::hypot(p.x(), p.y()) - 1.0));
    }
    CHECK(off < 1e-9);
    CHECK(min_angle_deg(model.mesh) >= 15.0);
    CHECK(non_six_share(model, topo) > 0.2);
    int on_curve[2] = {0, 0};
    for (const auto& c : model.constraints) {
      if (c.kind == VertexKind::OnCurve) ++on_curve[c.curve];
    }
    CHECK(on_curve[0] == on_curve[1]);  // equal rings get equal counts
  }
}

TEST_CASE("initial: tube between rings of different radii and a flat annulus") {
  Problem p;
  p.vertices = 1500;
  bool flat = false;
  SUBCASE("frustum") {
    p.boundaries = {Curve::circle(Vec3(0, 0, 0), Vec3::UnitZ(), 1.0),
                    Curve::circle(Vec3(0, 0, 1), Vec3::UnitZ(), 2.0)};
  }
  SUBCASE("annulus") {
    p.boundaries = {Curve::circle(Vec3(0, 0, 0), Vec3::UnitZ(), 1.0),
                    Curve::circle(Vec3(0, 0, 0), -Vec3::UnitZ(), 2.0)};
    flat = true;
  }
  CAPTURE(flat);
  const Model model = build_initial_model(p);
  check_generated(model, 0, 2);
  CHECK(std::abs(model.mesh.num_vertices() - 1500) <= 75);
  CHECK(min_angle_deg(model.mesh) > 10.0);
  // Outward from the axis; a flat annulus has no outside and follows the first loop's normal.
  int wrong = 0;
  for (const Face& f : model.mesh.faces) {
    const Vec3 n = face_normal(model.mesh, f);
    const Vec3 g = (model.mesh.point(f[0]) + model.mesh.point(f[1]) + model.mesh.point(f[2])) / 3;
    wrong += flat ? n.z() <= 0 : n.dot(Vec3(g.x(), g.y(), 0.0)) <= 0;
  }
  CHECK(wrong == 0);
}

TEST_CASE("initial: sphere") {
  Problem p;
  p.vertices = 3000;
  p.initial.kind = InitialSpec::Kind::Sphere;
  p.initial.center = Vec3(1.0, 2.0, 3.0);
  p.initial.radius = 1.5;
  const Model model = build_initial_model(p);
  const Topology topo = check_generated(model, 2, 0);
  CHECK(topo.boundary.empty());
  CHECK(std::abs(model.mesh.num_vertices() - 3000) <= 150);
  double off = 0.0;
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    off = std::max(off, std::abs((model.mesh.point(v) - p.initial.center).norm() - 1.5));
  }
  CHECK(off < 1e-12);
  int inward = 0;
  for (const Face& f : model.mesh.faces) {
    inward += face_normal(model.mesh, f).dot(model.mesh.point(f[0]) - p.initial.center) <= 0;
  }
  CHECK(inward == 0);
  CHECK(min_angle_deg(model.mesh) >= 15.0);
  CHECK(non_six_share(model, topo) > 0.2);
}

TEST_CASE("initial: sphere radius from a volume control, and Auto with no loops") {
  Problem p;
  p.vertices = 500;
  p.control.kind = Control::Kind::Volume;
  p.control.value = 36.0 * kPi;  // r = (3 V / 4 pi)^(1/3) = 3
  const Model model = build_initial_model(p);
  check_generated(model, 2, 0);
  CHECK(model.mesh.point(7).norm() == doctest::Approx(3.0));
  p.control.kind = Control::Kind::T;
  CHECK(build_initial_model(p).mesh.point(7).norm() == doctest::Approx(1.0));
  p.sampling = Sampling::Random;
  check_generated(build_initial_model(p), 2, 0);
}

TEST_CASE("initial: a user mesh turns its boundary loops into curves") {
  // A tube generated here, then handed back as a user mesh.
  const Model tube = build_initial_model(tube_problem(600, Vec3::UnitZ()));
  Problem p;
  p.initial.kind = InitialSpec::Kind::Mesh;
  p.initial.mesh = tube.mesh;
  p.boundary_mode = BoundaryMode::Pin;
  const Model model = build_initial_model(p);
  CHECK(model.mesh.x == tube.mesh.x);
  CHECK(model.mesh.faces == tube.mesh.faces);
  REQUIRE(model.curves.size() == 2);
  const Topology topo = check_generated(model, 0, 2);
  for (std::size_t l = 0; l < 2; ++l) {
    const Curve& c = model.curves[l];
    CHECK(c.kind() == Curve::Kind::Polyline);
    REQUIRE(c.points().size() == topo.boundary_loops[l].size());
    // The polyline follows the loop's half-edge direction.
    for (std::size_t k = 0; k < c.points().size(); ++k) {
      CHECK(c.points()[k] == model.mesh.point(topo.boundary_loops[l][k]));
    }
    for (int v : topo.boundary_loops[l]) {
      CHECK(model.constraints[v].kind == VertexKind::Pinned);
      CHECK(model.constraints[v].curve == static_cast<int>(l));
    }
  }
  p.boundaries = {Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 1.0)};
  CHECK(invalid_field([&] { build_initial_model(p); }) == "/boundaries");
  p.boundaries.clear();
  p.initial.mesh.faces.push_back({0, 1, 1});
  CHECK(invalid_field([&] { build_initial_model(p); }) == "/initial/data");
}

TEST_CASE("initial: errors name the field at fault") {
  const Curve ring = Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 1.0);
  Problem p;
  p.boundaries = {ring, ring, ring};
  CHECK(invalid_field([&] { build_initial_model(p); }) == "/boundaries");
  p.initial.kind = InitialSpec::Kind::Disk;
  CHECK(invalid_field([&] { build_initial_model(p); }) == "/initial/type");
  p.initial.kind = InitialSpec::Kind::Tube;
  CHECK(invalid_field([&] { build_initial_model(p); }) == "/initial/type");
  p.boundaries = {ring};
  CHECK(invalid_field([&] { build_initial_model(p); }) == "/initial/type");
  p.initial.kind = InitialSpec::Kind::Sphere;
  CHECK(invalid_field([&] { build_initial_model(p); }) == "/initial/type");
  p.initial.kind = InitialSpec::Kind::Disk;
  p.vertices = 19;
  CHECK(invalid_field([&] { build_initial_model(p); }) == "/vertices");
  p.vertices = 2000001;
  CHECK(invalid_field([&] { build_initial_model(p); }) == "/vertices");
  p.boundaries.clear();
  p.initial.kind = InitialSpec::Kind::Sphere;
  p.vertices = 100;
  p.initial.radius = -1.0;
  CHECK(invalid_field([&] { build_initial_model(p); }) == "/initial/radius");
  p.initial.kind = InitialSpec::Kind::Tube;
  p.boundaries = {ring, Curve::circle(Vec3(0, 0, 200), Vec3::UnitZ(), 1.0)};
  CHECK(invalid_field([&] { build_initial_model(p); }) == "/boundaries");
}

}  // namespace plateau::engine
