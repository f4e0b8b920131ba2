// Tests for mesh measurements (engine/src/quality.cpp): analytic answers and convergence.
#include "plateau/engine/quality.hpp"

#include <doctest/doctest.h>

#ifdef _OPENMP
#include <omp.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <utility>
#include <vector>

namespace {

using namespace plateau::engine;

Mesh make_mesh(const std::vector<Vec3>& points, std::vector<Face> faces) {
  Mesh mesh;
  mesh.x.resize(3 * static_cast<Eigen::Index>(points.size()));
  for (int i = 0; i < static_cast<int>(points.size()); ++i) mesh.set_point(i, points[i]);
  mesh.faces = std::move(faces);
  return mesh;
}

// The icosahedron split `levels` times (each triangle into four at its edge midpoints) and
// projected onto the sphere of radius r about the origin; faces counter-clockwise from outside.
// 10 * 4^levels + 2 vertices: every vertex has valence 6 except the 12 original ones (5).
Mesh icosphere(int levels, double r) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vec3> p = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                         {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Face> faces = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                             {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                             {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                             {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<int, int>, int> midpoint;
    auto mid = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = midpoint.find(key);
      if (it != midpoint.end()) return it->second;
      p.push_back(0.5 * (p[a] + p[b]));
      return midpoint[key] = static_cast<int>(p.size()) - 1;
    };
    std::vector<Face> finer;
    for (const Face& f : faces) {
      const int ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      finer.push_back({f[0], ab, ca});
      finer.push_back({f[1], bc, ab});
      finer.push_back({f[2], ca, bc});
      finer.push_back({ab, bc, ca});
    }
    faces = std::move(finer);
  }
  for (Vec3& q : p) q = r * q.normalized();
  return make_mesh(p, std::move(faces));
}

// A reproducible number in [0, 1) from an integer (splitmix64), so the meshes do not depend on
// the standard library's distributions.
double hash01(std::uint64_t i) {
  i = (i ^ (i >> 30)) * 0xbf58476d1ce4e5b9ull;
  i = (i ^ (i >> 27)) * 0x94d049bb133111ebull;
  i ^= i >> 31;
  return static_cast<double>(i >> 11) * (1.0 / 9007199254740992.0);
}

// A k x k grid of squares on the unit square, interior vertices jittered, diagonals alternating;
// then rotated and shifted out of the coordinate planes. Returns the mesh; vertex (i, j) is
// i + (k + 1) j.
Mesh flat_patch(int k) {
  std::vector<Vec3> p;
  const Eigen::Matrix3d rotation =
      (Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()) * Eigen::AngleAxisd(0.3, Vec3::UnitX()))
          .toRotationMatrix();
  for (int j = 0; j <= k; ++j)
    for (int i = 0; i <= k; ++i) {
      Vec3 q(static_cast<double>(i) / k, static_cast<double>(j) / k, 0.0);
      if (i > 0 && i < k && j > 0 && j < k) {
        const int id = i + (k + 1) * j;
        q.x() += 0.3 / k * (hash01(2 * id) - 0.5);
        q.y() += 0.3 / k * (hash01(2 * id + 1) - 0.5);
      }
      p.push_back(rotation * q + Vec3(0.5, -2.0, 3.0));
    }
  std::vector<Face> faces;
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < k; ++i) {
      const int a = i + (k + 1) * j, b = a + 1, c = a + k + 1, d = c + 1;
      if ((i + j) % 2 == 0) {
        faces.push_back({a, b, d});
        faces.push_back({a, d, c});
      } else {
        faces.push_back({a, b, c});
        faces.push_back({b, d, c});
      }
    }
  return make_mesh(p, std::move(faces));
}

// An open cylinder of radius r about the z axis: `rings` rings of n vertices, each ring turned
// half a step against the previous one, normals pointing away from the axis.
Mesh cylinder(double r, int n, int rings, double height) {
  std::vector<Vec3> p;
  for (int j = 0; j < rings; ++j)
    for (int i = 0; i < n; ++i) {
      const double phi = 2.0 * M_PI * (i + 0.5 * (j % 2)) / n;
      p.emplace_back(r * std::cos(phi), r * std::sin(phi), height * j / (rings - 1));
    }
  std::vector<Face> faces;
  for (int j = 0; j + 1 < rings; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * n + i, b = j * n + (i + 1) % n;
      const int c = (j + 1) * n + i, d = (j + 1) * n + (i + 1) % n;
      if (j % 2 == 0) {
        faces.push_back({a, b, c});
        faces.push_back({b, d, c});
      } else {
        faces.push_back({a, d, c});
        faces.push_back({a, b, d});
      }
    }
  return make_mesh(p, std::move(faces));
}

double signed_volume(const Mesh& mesh) {
  double v = 0.0;
  for (const Face& f : mesh.faces)
    v += mesh.point(f[0]).dot(mesh.point(f[1]).cross(mesh.point(f[2]))) / 6.0;
  return v;
}

}  // namespace

TEST_CASE("quality: angles of an equilateral and a 30-60-90 triangle") {
  const Mesh equilateral =
      make_mesh({{0, 0, 0}, {1, 0, 0}, {0.5, std::sqrt(3.0) / 2.0, 0}}, {{0, 1, 2}});
  const AngleStats eq = angle_stats(equilateral);
  CHECK(eq.min_angle_deg == doctest::Approx(60.0).epsilon(1e-12));
  CHECK(eq.max_angle_deg == doctest::Approx(60.0).epsilon(1e-12));
  CHECK(eq.frac_min_angle_below_30 == 0.0);
  REQUIRE(eq.min_angles_deg.size() == 1u);

  // Legs sqrt(3) and 1: angles 30 at (sqrt 3, 0), 60 at (0, 1), 90 at the origin.
  const Mesh right = make_mesh({{0, 0, 0}, {std::sqrt(3.0), 0, 0}, {0, 1, 0}}, {{0, 1, 2}});
  const AngleStats rs = angle_stats(right);
  CHECK(rs.min_angle_deg == doctest::Approx(30.0).epsilon(1e-12));
  CHECK(rs.max_angle_deg == doctest::Approx(90.0).epsilon(1e-12));

  // Together with a 10-degree sliver: per-triangle minima in face order, one of three below 30.
  const double s = 5.0 * std::tan(10.0 * M_PI / 180.0);
  const Mesh three = make_mesh({{0, 0, 0},
                                {1, 0, 0},
                                {0.5, std::sqrt(3.0) / 2.0, 0},
                                {std::sqrt(3.0), 0, 0},
                                {0, 1, 0},
                                {0, 0, 5},
                                {0, s, 5}},
                               {{0, 1, 2}, {0, 3, 4}, {0, 5, 6}});
  const AngleStats all = angle_stats(three);
  REQUIRE(all.min_angles_deg.size() == 3u);
  CHECK(all.min_angles_deg[0] == doctest::Approx(60.0).epsilon(1e-12));
  CHECK(all.min_angles_deg[1] == doctest::Approx(30.0).epsilon(1e-12));
  CHECK(all.min_angles_deg[2] == doctest::Approx(10.0).epsilon(1e-12));
  CHECK(all.min_angle_deg == doctest::Approx(10.0).epsilon(1e-12));
  CHECK(all.max_angle_deg == doctest::Approx(90.0).epsilon(1e-12));
  CHECK(all.frac_min_angle_below_30 == doctest::Approx(1.0 / 3.0));

  const AngleStats none = angle_stats(Mesh{});
  CHECK(none.min_angles_deg.empty());
  CHECK(none.frac_min_angle_below_30 == 0.0);
}

TEST_CASE("quality: tiny angles keep their relative accuracy") {
  // acos(u.v / |u||v|) would return 0 or ~1.5e-8 here; atan2 of |u x v| and u.v gets 1e-9.
  const double eps = 1e-9;
  const Mesh sliver = make_mesh({{0, 0, 0}, {1, 0, 0}, {1, eps, 0}}, {{0, 1, 2}});
  const AngleStats stats = angle_stats(sliver);
  CHECK(stats.min_angle_deg == doctest::Approx(std::atan(eps) * 180.0 / M_PI).epsilon(1e-9));
  CHECK(stats.max_angle_deg == doctest::Approx(90.0).epsilon(1e-12));
}

TEST_CASE("quality: valence histogram of known meshes") {
  // Subdivided icosahedron: 12 vertices of valence 5, the other 10 * 4^l - 10 of valence 6.
  for (int level = 0; level <= 2; ++level) {
    CAPTURE(level);
    const Mesh sphere = icosphere(level, 1.0);
    const int sixes = 10 * (1 << (2 * level)) - 10;
    std::map<int, int> expected = {{5, 12}};
    if (sixes > 0) expected[6] = sixes;
    CHECK(valence_histogram(sphere, build_topology(sphere)) == expected);
  }
  // A square fan: the centre has 4 edges, each corner 3 (two on the boundary, one spoke).
  const Mesh fan = make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}, {0, -1, 0}},
                             {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 1}});
  CHECK(valence_histogram(fan, build_topology(fan)) == std::map<int, int>{{3, 4}, {4, 1}});
  // An unused vertex has valence 0.
  Mesh with_unused = fan;
  with_unused.x.conservativeResize(with_unused.x.size() + 3);
  with_unused.x.tail(3) << 9, 9, 9;
  CHECK(valence_histogram(with_unused, build_topology(with_unused)) ==
        std::map<int, int>{{0, 1}, {3, 4}, {4, 1}});
}

TEST_CASE("quality: mean curvature of a sphere of radius 2 is 1/2 and converges") {
  // Golden values: H = 1/R = 0.5 for outward faces; the icosphere error falls with refinement.
  double previous_error = 1.0, previous_area_error = 1.0;
  for (int level = 2; level <= 4; ++level) {
    CAPTURE(level);
    const Mesh sphere = icosphere(level, 2.0);
    REQUIRE(signed_volume(sphere) > 0.0);  // outward orientation
    const Topology topo = build_topology(sphere);
    const std::vector<double> h = mean_curvature(sphere, topo);
    const CurvatureStats stats = curvature_stats(h);
    CHECK(stats.count == sphere.num_vertices());  // closed: no boundary NaN
    CHECK(std::abs(stats.mean - 0.5) < 0.005);
    CHECK(stats.std < 1e-3 * 0.5);
    const double error = std::abs(stats.mean - 0.5);
    CHECK(error < previous_error);
    previous_error = error;
    // Inscribed polyhedron: area below 4 pi R^2 with error O(h^2), a factor ~4 per level.
    const double area_error = 1.0 - surface_area(sphere) / (16.0 * M_PI);
    CHECK(area_error > 0.0);
    CHECK(area_error < previous_area_error / 3.5);
    previous_area_error = area_error;
  }

  // Turning every face over turns the normal inward and the sign of H.
  Mesh inward = icosphere(3, 2.0);
  for (Face& f : inward.faces) std::swap(f[1], f[2]);
  const CurvatureStats in = curvature_stats(mean_curvature(inward, build_topology(inward)));
  CHECK(in.mean == doctest::Approx(-0.5).epsilon(0.01));
}

TEST_CASE("quality: mean curvature on an irregular sphere with obtuse triangles") {
  // Tangential jitter of 0.6 edge lengths makes about a tenth of the triangles obtuse, where the
  // mixed area (Meyer et al.) replaces the Voronoi cell; the mean must stay at 1/R.
  Mesh sphere = icosphere(4, 2.0);
  const double spacing = 2.0 / 16.0;
  for (int v = 0; v < sphere.num_vertices(); ++v) {
    const Vec3 jitter(hash01(3 * v) - 0.5, hash01(3 * v + 1) - 0.5, hash01(3 * v + 2) - 0.5);
    sphere.set_point(v, 2.0 * (sphere.point(v) + 0.6 * spacing * jitter).normalized());
  }
  int obtuse = 0;
  for (const Face& f : sphere.faces)
    for (int k = 0; k < 3; ++k) {
      const Vec3 p = sphere.point(f[k]);
      obtuse += (sphere.point(f[(k + 1) % 3]) - p).dot(sphere.point(f[(k + 2) % 3]) - p) < 0.0;
    }
  REQUIRE(obtuse > sphere.num_faces() / 20);
  const CurvatureStats stats = curvature_stats(mean_curvature(sphere, build_topology(sphere)));
  CHECK(std::abs(stats.mean - 0.5) < 0.0025);
  CHECK(stats.std < 0.05 * 0.5);
}

TEST_CASE("quality: mean curvature of a cylinder is 1/(2r) inside and NaN on its rims") {
  const double r = 1.5;
  const int n = 64, rings = 24;
  const Mesh tube = cylinder(r, n, rings, 2.0);
  const std::vector<double> h = mean_curvature(tube, build_topology(tube));
  for (int v = 0; v < tube.num_vertices(); ++v) {
    CAPTURE(v);
    const int ring = v / n;
    if (ring == 0 || ring == rings - 1) {
      CHECK(std::isnan(h[v]));
    } else {
      CHECK(h[v] == doctest::Approx(1.0 / (2.0 * r)).epsilon(0.01));
    }
  }
  CHECK(curvature_stats(h).count == n * (rings - 2));
}

TEST_CASE("quality: mean curvature vanishes inside a flat patch") {
  const int k = 8;
  const Mesh patch = flat_patch(k);
  const std::vector<double> h = mean_curvature(patch, build_topology(patch));
  int interior = 0;
  for (int j = 0; j <= k; ++j)
    for (int i = 0; i <= k; ++i) {
      CAPTURE(i);
      CAPTURE(j);
      const double value = h[i + (k + 1) * j];
      if (i == 0 || j == 0 || i == k || j == k) {
        CHECK(std::isnan(value));
      } else {
        // The cotangent Laplacian reproduces linear functions exactly, so only rounding is left.
        CHECK(std::abs(value) < 1e-10);
        ++interior;
      }
    }
  const CurvatureStats stats = curvature_stats(h);
  CHECK(stats.count == interior);
  CHECK(std::abs(stats.mean) < 1e-10);
  CHECK(surface_area(patch) == doctest::Approx(1.0).epsilon(1e-12));
}

TEST_CASE("quality: curvature_stats skips non-finite values") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const CurvatureStats stats =
      curvature_stats({1.0, nan, 2.0, std::numeric_limits<double>::infinity(), 3.0});
  CHECK(stats.count == 3);
  CHECK(stats.mean == doctest::Approx(2.0));
  CHECK(stats.std == doctest::Approx(std::sqrt(2.0 / 3.0)));
  const CurvatureStats empty = curvature_stats({nan, nan});
  CHECK(empty.count == 0);
  CHECK(empty.mean == 0.0);
  CHECK(empty.std == 0.0);
  // A constant of large magnitude has (almost) no spread; the one-pass sum of squares would give
  // sqrt(E[x^2] - E[x]^2) with 1e16-sized terms cancelling to noise of order 1.
  CHECK(curvature_stats({1e8 + 0.1, 1e8 + 0.1, 1e8 + 0.1}).std < 1e-6);
}

TEST_CASE("quality: surface area of known meshes") {
  const Mesh right = make_mesh({{0, 0, 0}, {3, 0, 0}, {0, 4, 0}}, {{0, 1, 2}});
  CHECK(surface_area(right) == doctest::Approx(6.0).epsilon(1e-15));
  // The unit octahedron: eight equilateral faces of side sqrt 2, area sqrt(3)/2 each.
  const Mesh octahedron = make_mesh(
      {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}},
      {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}});
  CHECK(surface_area(octahedron) == doctest::Approx(4.0 * std::sqrt(3.0)).epsilon(1e-14));
  CHECK(surface_area(Mesh{}) == 0.0);
}

#ifdef _OPENMP
TEST_CASE("quality: threaded and single-threaded results agree on a large mesh") {
  // 40962 vertices and 81920 faces: above the size where the loops go parallel.
  const Mesh sphere = icosphere(6, 2.0);
  const Topology topo = build_topology(sphere);
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const std::vector<double> h1 = mean_curvature(sphere, topo);
  const AngleStats a1 = angle_stats(sphere);
  const double area1 = surface_area(sphere);
  omp_set_num_threads(std::max(2, threads));
  const std::vector<double> h2 = mean_curvature(sphere, topo);
  const AngleStats a2 = angle_stats(sphere);
  const double area2 = surface_area(sphere);
  omp_set_num_threads(threads);
  CHECK(h1 == h2);  // per-vertex work: identical bits whatever the thread count
  CHECK(a1.min_angles_deg == a2.min_angles_deg);
  CHECK(area2 == doctest::Approx(area1).epsilon(1e-13));  // summation order differs
  CHECK(curvature_stats(h2).mean == doctest::Approx(0.5).epsilon(1e-6));
}
#endif
