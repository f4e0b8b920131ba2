#include "support/moebius.hpp"

#include <cmath>
#include <random>
#include <vector>

namespace plateau::test {
namespace {
constexpr double kPi = 3.14159265358979323846;
using engine::Vec3;

Vec3 direction(double s) {
  return {std::cos(s / 2) * std::cos(s), std::cos(s / 2) * std::sin(s), std::sin(s / 2)};
}
}  // namespace

Vec3 MoebiusCurve::at(double s) const {
  const double w = half_width * (1.0 - pinch * std::pow(0.5 * (1.0 - std::cos(s)), sharpness));
  return radius * Vec3(std::cos(s), std::sin(s), 0.0) + w * direction(s);
}

engine::Curve MoebiusCurve::curve() const {
  std::vector<Vec3> pts(points);
  for (int i = 0; i < points; ++i) pts[i] = at(4.0 * kPi * (i + 0.5) / points);
  return engine::Curve::polyline(std::move(pts), true);
}

engine::Model moebius_band(const MoebiusCurve& c, int columns, int rows, double jitter,
                           std::uint64_t seed) {
  engine::Model model;
  model.curves.push_back(c.curve());
  const engine::Curve& curve = model.curves[0];
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = columns * rows;
  model.mesh.x.resize(3 * n);
  model.constraints.resize(n);
  const auto id = [&](int i, int j) { return i * rows + j; };
  for (int i = 0; i < columns; ++i) {
    for (int j = 0; j < rows; ++j) {
      const bool rim = j == 0 || j == rows - 1;
      double theta = 2.0 * kPi * i / columns;
      double v = -1.0 + 2.0 * j / (rows - 1);
      if (!rim) {
        theta += jitter * u(rng) * 2.0 * kPi / columns;
        v += jitter * u(rng) * 2.0 / (rows - 1);
      }
      // The rim v = +-1 is the curve at s = theta and s = theta + 2 pi (d(s + 2 pi) = -d(s)).
      const Vec3 rim_point = c.at(v > 0 ? theta : theta + 2.0 * kPi);
      const Vec3 core = c.radius * Vec3(std::cos(theta), std::sin(theta), 0.0);
      Vec3 p = core + std::abs(v) * (rim_point - core);
      if (rim) {
        p = curve.closest_point(p);
        model.constraints[id(i, j)] = {engine::VertexKind::OnCurve, 0};
      }
      model.mesh.set_point(id(i, j), p);
    }
  }
  for (int i = 0; i < columns; ++i) {
    const bool seam = i == columns - 1;
    for (int j = 0; j + 1 < rows; ++j) {
      // Column i + 1; across the seam it is column 0 upside down.
      const auto next = [&](int jj) { return seam ? id(0, rows - 1 - jj) : id(i + 1, jj); };
      const int a = id(i, j), b = next(j), c2 = next(j + 1), d = id(i, j + 1);
      if ((i + j) % 2 == 0) {
        model.mesh.faces.push_back({a, b, c2});
        model.mesh.faces.push_back({a, c2, d});
      } else {
        model.mesh.faces.push_back({a, b, d});
        model.mesh.faces.push_back({b, c2, d});
      }
    }
  }
  return model;
}

}  // namespace plateau::test
