// Boundary curves: parametrisation, projection, orientation.
#include "plateau/engine/curve.hpp"

#include "plateau/engine/errors.hpp"

#include <doctest/doctest.h>

#include <cmath>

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
