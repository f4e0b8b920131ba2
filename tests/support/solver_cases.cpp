#include "support/solver_cases.hpp"

#include <algorithm>
#include <cmath>

namespace plateau::test {

using engine::Control;
using engine::Curve;
using engine::Vec3;

namespace {
constexpr double kPi = 3.14159265358979323846;
}

engine::Problem catenoid_problem(double h, int vertices) {
  engine::Problem p;
  const double r = std::cosh(h);
  p.boundaries = {Curve::circle(Vec3(0, 0, h), Vec3::UnitZ(), r),
                  Curve::circle(Vec3(0, 0, -h), Vec3::UnitZ(), r)};
  p.vertices = vertices;
  p.control = {Control::Kind::T, 0.0};
  return p;
}

double catenoid_area(double h) { return kPi * (2 * h + std::sinh(2 * h)); }

double max_distance_to_catenoid(const engine::Mesh& mesh) {
  double worst = 0.0;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const Vec3 p = mesh.point(v);
    const double r = std::hypot(p.x(), p.y()), z = p.z();
    // Closest point (cosh s, s) of the meridian: minimise (cosh s - r)^2 + (s - z)^2 by Newton.
    double s = z;
    for (int it = 0; it < 50; ++it) {
      const double c = std::cosh(s), sh = std::sinh(s);
      const double g = (c - r) * sh + (s - z);
      const double gp = sh * sh + (c - r) * c + 1.0;
      const double step = g / gp;
      s -= step;
      if (std::abs(step) < 1e-15) break;
    }
    worst = std::max(worst, std::hypot(std::cosh(s) - r, s - z));
  }
  return worst;
}

engine::Problem cap_problem(double volume, int vertices) {
  engine::Problem p;
  p.boundaries = {Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 1.0)};
  p.vertices = vertices;
  p.control = {Control::Kind::Volume, volume};
  return p;
}

double cap_height(double volume) {
  double h = 1.0;
  for (int i = 0; i < 100; ++i) {
    const double step = (kPi * h * (3 + h * h) / 6 - volume) / (kPi * (1 + h * h) / 2);
    h -= step;
    if (std::abs(step) < 1e-16) break;
  }
  return h;
}

double cap_area(double volume) {
  const double h = cap_height(volume);
  return kPi * (1 + h * h);
}

double max_distance_to_cap_sphere(const engine::Mesh& mesh, double volume) {
  const double h = cap_height(volume);
  const double R = (1 + h * h) / (2 * h);
  const Vec3 centre(0, 0, h - R);
  double worst = 0.0;
  for (int v = 0; v < mesh.num_vertices(); ++v)
    worst = std::max(worst, std::abs((mesh.point(v) - centre).norm() - R));
  return worst;
}

}  // namespace plateau::test

namespace plateau::test {
double catenoid_area_for_separation(double d) {
  // g(c) = c cosh(d / 2c) - 1: the stable branch is the larger root; bisect between the
  // minimiser of g (where the two branches meet) and c = 1.
  const auto g = [d](double c) { return c * std::cosh(d / (2 * c)) - 1.0; };
  double lo = 1e-3, hi = 1.0;
  // The minimum of c cosh(d/2c) lies at d/2c = 1.19968 (x tanh x = 1).
  const double c_min = d / (2 * 1.1996786402577338);
  if (g(c_min) > 0) return std::nan("");
  lo = c_min;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (g(mid) > 0 ? hi : lo) = mid;
  }
  const double c = 0.5 * (lo + hi);
  return kPi * c * (d + c * std::sinh(d / c));
}
}  // namespace plateau::test
