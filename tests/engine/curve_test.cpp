// Boundary curves: parametrisation, projection, orientation.
#include "plateau/engine/curve.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/model.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

using namespace plateau::engine;

namespace {
constexpr double kPi = 3.14159265358979323846;
}

TEST_CASE("curve: a circle runs counter-clockwise about its normal and projects exactly") {
  const Vec3 c(1, 2, 3), n = Vec3(1, 1, 2).normalized();
  const Curve circle = Curve::circle(c, 3.0 * n, 0.75);  // the normal need not be unit
  CHECK(circle.normal().norm() == doctest::Approx(1.0));
  CHECK(circle.length() == doctest::Approx(2 * kPi * 0.75));
  for (double s : {0.0, 0.1, 0.37, 0.8}) {
    const Vec3 p = circle.point_at(s);
    CHECK((p - c).norm() == doctest::Approx(0.75));
    CHECK((p - c).dot(n) == doctest::Approx(0.0).scale(1.0));
    CHECK(circle.parameter_of(p) == doctest::Approx(s).scale(1.0));
    // Counter-clockwise: (p - c) x tangent points along the normal.
    CHECK((p - c).cross(circle.tangent_at(p)).dot(n) > 0.0);
  }
  const Vec3 off = circle.point_at(0.3) + 0.4 * n + 0.2 * (circle.point_at(0.3) - c);
  CHECK((circle.closest_point(off) - circle.point_at(0.3)).norm() < 1e-12);
}

TEST_CASE("curve: polyline arc length, projection, wrap-around and vector-area normal") {
  std::vector<Vec3> square = {{0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {0, 2, 0}};
  const Curve poly = Curve::polyline(square);
  CHECK(poly.length() == doctest::Approx(8.0));
  CHECK((poly.point_at(0.125) - Vec3(1, 0, 0)).norm() < 1e-14);
  CHECK((poly.point_at(1.125) - Vec3(1, 0, 0)).norm() < 1e-14);
  CHECK((poly.point_at(-0.875) - Vec3(1, 0, 0)).norm() < 1e-14);
  CHECK((poly.closest_point(Vec3(1.5, -0.3, 0.7)) - Vec3(1.5, 0, 0)).norm() < 1e-14);
  CHECK((poly.closest_point(Vec3(-1, 1, 0)) - Vec3(0, 1, 0)).norm() < 1e-14);
  CHECK((poly.tangent_at(Vec3(2.1, 1.0, 0)) - Vec3(0, 1, 0)).norm() < 1e-14);
  CHECK((poly.normal() - Vec3(0, 0, 1)).norm() < 1e-14);
  CHECK((poly.center() - Vec3(1, 1, 0)).norm() < 1e-14);
  std::reverse(square.begin(), square.end());
  CHECK((Curve::polyline(square).normal() - Vec3(0, 0, -1)).norm() < 1e-14);
}

TEST_CASE("curve: invalid curves are rejected with the field named") {
  CHECK_THROWS_AS(Curve::circle(Vec3::Zero(), Vec3::Zero(), 1.0), InvalidInput);
  CHECK_THROWS_AS(Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 0.0), InvalidInput);
  CHECK_THROWS_AS(Curve::polyline({{0, 0, 0}, {1, 0, 0}}), InvalidInput);
  try {
    Curve::polyline({{0, 0, 0}, {1, 0, 0}, {1, 0, 0}, {0, 1, 0}});
    FAIL("expected InvalidInput");
  } catch (const InvalidInput& e) {
    CHECK(e.field() == "points");
  }
}

TEST_CASE("curve: polyline projection through the box tree equals a scan of every segment") {
  // A wiggly saddle-like loop with 2000 points, and query points near it, on it and far away:
  // parameter_of prunes segments by bounding boxes and must find exactly the nearest one.
  std::vector<Vec3> pts;
  const int n = 2000;
  for (int i = 0; i < n; ++i) {
    const double s = 2 * 3.14159265358979323846 * i / n;
    pts.emplace_back(std::cos(s) * (1 + 0.1 * std::sin(17 * s)), std::sin(s), 0.5 * std::cos(2 * s));
  }
  const Curve poly = Curve::polyline(pts);
  std::vector<double> cum(n + 1, 0.0);
  for (int i = 0; i < n; ++i) cum[i + 1] = cum[i] + (pts[(i + 1) % n] - pts[i]).norm();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 500; ++trial) {
    const double spread = trial < 250 ? 0.01 : (trial < 450 ? 0.3 : 5.0);
    const Vec3 p = poly.point_at(u(rng)) + spread * Vec3(noise(rng), noise(rng), noise(rng));
    double best = std::numeric_limits<double>::infinity(), best_s = 0.0;
    for (int i = 0; i < n; ++i) {
      const Vec3 e = pts[(i + 1) % n] - pts[i];
      const double w = std::clamp((p - pts[i]).dot(e) / e.squaredNorm(), 0.0, 1.0);
      const double d2 = (pts[i] + w * e - p).squaredNorm();
      if (d2 < best) {
        best = d2;
        best_s = (cum[i] + w * (cum[i + 1] - cum[i])) / cum[n];
      }
    }
    CAPTURE(trial);
    // Equal distance to the curve (the nearest point itself may differ only at exact ties).
    CHECK((poly.closest_point(p) - p).squaredNorm() == doctest::Approx(best).epsilon(1e-12));
    CHECK(std::abs(poly.parameter_of(p) - best_s) <= 1e-12);
  }
}

TEST_CASE("curve: an open polyline ends at its last point and does not wrap") {
  // An L: (0,0,0) -> (2,0,0) -> (2,2,0); length 4 (the chord back, 2 sqrt 2, is no segment).
  const std::vector<Vec3> pts = {{0, 0, 0}, {2, 0, 0}, {2, 2, 0}};
  const Curve open = Curve::polyline(pts, false);
  CHECK_FALSE(open.closed());
  CHECK(open.length() == doctest::Approx(4.0).epsilon(1e-15));
  CHECK((open.point_at(0.25) - Vec3(1, 0, 0)).norm() < 1e-14);
  CHECK((open.point_at(0.0) - pts[0]).norm() == 0.0);
  CHECK((open.point_at(1.0) - pts[2]).norm() == 0.0);  // not wrapped back to the start
  CHECK((open.point_at(-0.5) - pts[0]).norm() == 0.0);  // clamped
  CHECK((open.point_at(1.5) - pts[2]).norm() == 0.0);
  CHECK(open.parameter_of(Vec3(3, 3, 0)) == 1.0);
  CHECK(open.parameter_of(Vec3(-1, 0, 0)) == 0.0);
  CHECK(open.parameter_of(Vec3(1, 0.3, 0)) == doctest::Approx(0.25).epsilon(1e-15));
  // (0.7, 1.2) is 0.28 from the chord but 1.2 from the bottom segment, 1.3 from the right one:
  // the chord is not part of the curve.
  CHECK((open.closest_point(Vec3(0.7, 1.2, 0)) - Vec3(0.7, 0, 0)).norm() < 1e-14);
  // One-sided tangents at the ends, the mean of the two at the corner.
  CHECK((open.tangent_at(pts[0]) - Vec3(1, 0, 0)).norm() < 1e-14);
  CHECK((open.tangent_at(pts[2]) - Vec3(0, 1, 0)).norm() < 1e-14);
  CHECK((open.tangent_at(Vec3(-0.5, 0.1, 0)) - Vec3(1, 0, 0)).norm() < 1e-14);
  CHECK((open.tangent_at(pts[1]) - Vec3(1, 1, 0).normalized()).norm() < 1e-14);
  // Normal of the polygon closed by the chord, counter-clockwise about +z; centroid.
  CHECK((open.normal() - Vec3(0, 0, 1)).norm() < 1e-14);
  CHECK((open.center() - Vec3(4.0 / 3, 2.0 / 3, 0)).norm() < 1e-14);
  // The ends are feature corners, and so is the 90-degree turn.
  CHECK(open.feature_corners() == std::vector<int>{0, 1, 2});
  CHECK(open.feature_at(pts[2], 1e-9) == 2);
  // Kinks: an end has one direction (into the curve), reported as both rays.
  Vec3 fw, bw;
  REQUIRE(open.kink_at(pts[0], fw, bw));
  CHECK((fw - Vec3(1, 0, 0)).norm() < 1e-14);
  CHECK((bw - Vec3(1, 0, 0)).norm() < 1e-14);
  REQUIRE(open.kink_at(pts[2], fw, bw));
  CHECK((fw - Vec3(0, -1, 0)).norm() < 1e-14);
  CHECK((bw - Vec3(0, -1, 0)).norm() < 1e-14);
  REQUIRE(open.kink_at(pts[1], fw, bw));
  CHECK((fw - Vec3(0, 1, 0)).norm() < 1e-14);
  CHECK((bw - Vec3(-1, 0, 0)).norm() < 1e-14);
  CHECK_FALSE(open.kink_at(Vec3(1, 0, 0), fw, bw));
  // A gentle open arc has only its ends as features.
  std::vector<Vec3> arc;
  for (int i = 0; i <= 20; ++i) arc.emplace_back(std::cos(0.05 * i), std::sin(0.05 * i), 0.0);
  CHECK(Curve::polyline(arc, false).feature_corners() == std::vector<int>{0, 20});
  // Two points make a segment; fewer are rejected, as is a repeated point.
  const Curve segment = Curve::polyline({{0, 0, 0}, {0, 0, 3}}, false);
  CHECK(segment.length() == 3.0);
  CHECK((segment.closest_point(Vec3(1, 0, 5)) - Vec3(0, 0, 3)).norm() == 0.0);
  CHECK(segment.feature_corners() == std::vector<int>{0, 1});
  for (const std::vector<Vec3>& bad : {std::vector<Vec3>{{0, 0, 0}}, std::vector<Vec3>{{0, 0, 0}, {0, 0, 0}}}) {
    try {
      Curve::polyline(bad, false);
      FAIL("expected InvalidInput");
    } catch (const InvalidInput& e) {
      CHECK(e.field() == "points");
    }
  }
}

TEST_CASE("curve: open polyline projection through the box tree equals a scan of its segments") {
  // An open spiral of 700 points whose two ends are close together: the missing closing
  // segment would be the nearest for points between the ends if it were (wrongly) included.
  std::vector<Vec3> pts;
  const int n = 700;
  for (int i = 0; i < n; ++i) {
    const double s = 1.98 * kPi * i / (n - 1);
    pts.emplace_back(std::cos(s) * (1 + 0.05 * std::sin(13 * s)), std::sin(s), 0.2 * s);
  }
  const Curve poly = Curve::polyline(pts, false);
  std::vector<double> cum(n, 0.0);
  for (int i = 0; i + 1 < n; ++i) cum[i + 1] = cum[i] + (pts[i + 1] - pts[i]).norm();
  CHECK(poly.length() == doctest::Approx(cum[n - 1]).epsilon(1e-14));
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 400; ++trial) {
    const double spread = trial < 200 ? 0.01 : (trial < 350 ? 0.3 : 5.0);
    const Vec3 p = poly.point_at(u(rng)) + spread * Vec3(noise(rng), noise(rng), noise(rng));
    double best = std::numeric_limits<double>::infinity(), best_s = 0.0;
    for (int i = 0; i + 1 < n; ++i) {
      const Vec3 e = pts[i + 1] - pts[i];
      const double w = std::clamp((p - pts[i]).dot(e) / e.squaredNorm(), 0.0, 1.0);
      const double d2 = (pts[i] + w * e - p).squaredNorm();
      if (d2 < best) {
        best = d2;
        best_s = (cum[i] + w * (cum[i + 1] - cum[i])) / cum[n - 1];
      }
    }
    CAPTURE(trial);
    CHECK((poly.closest_point(p) - p).squaredNorm() == doctest::Approx(best).epsilon(1e-12));
    CHECK(std::abs(poly.parameter_of(p) - best_s) <= 1e-12);
    const double s = poly.parameter_of(p);
    CHECK((s >= 0.0 && s <= 1.0));
  }
}

TEST_CASE("curve: the solver pins vertices at the ends of an open polyline") {
  // pin_feature_corners turns OnCurve vertices on feature corners into Pinned ones; an open
  // polyline's ends are features (vertices 0 and 2), a point inside a segment is not.
  Model model;
  model.mesh.x.resize(9);
  model.mesh.set_point(0, Vec3(0, 0, 0));
  model.mesh.set_point(1, Vec3(1, 0, 0));
  model.mesh.set_point(2, Vec3(3, 3, 0));
  model.mesh.faces = {{0, 1, 2}};
  model.curves = {Curve::polyline({{0, 0, 0}, {3, 0, 0}, {3, 3, 0}}, false)};
  model.constraints.assign(3, VertexConstraint{VertexKind::OnCurve, 0});
  CHECK(pin_feature_corners(model) == 2);
  CHECK(model.constraints[0].kind == VertexKind::Pinned);
  CHECK(model.constraints[1].kind == VertexKind::OnCurve);
  CHECK(model.constraints[2].kind == VertexKind::Pinned);
  CHECK(model.constraints[2].curve == 0);
}
