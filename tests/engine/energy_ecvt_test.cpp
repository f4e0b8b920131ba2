// Per-triangle stencils (docs/METHOD.md sections 1-3) against central finite differences and closed forms.
#include "energy/ecvt_stencil.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <random>

using namespace plateau::engine;
using namespace plateau::engine::energy;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Triangle with its largest angle `apex_deg` at a, random shape otherwise, in a random 3D frame.
std::array<Vec3, 3> triangle_with_angle(double apex_deg, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double apex = apex_deg * kPi / 180.0;
  const double l1 = 0.5 + u(rng), l2 = 0.5 + u(rng);
  Vec3 a(0, 0, 0), b(l1, 0, 0), c(l2 * std::cos(apex), l2 * std::sin(apex), 0);
  const Eigen::Matrix3d rot =
      Eigen::AngleAxisd(2 * kPi * u(rng), Vec3(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
  const Vec3 shift(u(rng), u(rng), u(rng));
  return {rot * a + shift, rot * b + shift, rot * c + shift};
}

// Largest relative error of the analytic gradient against central differences (h = 1e-6).
double gradient_error(const std::array<Vec3, 3>& p) {
  const TriangleEnergy e = ecvt_triangle(p[0], p[1], p[2]);
  double scale = 0.0;
  for (const Vec3& g : e.grad) scale = std::max(scale, g.norm());
  double worst = 0.0;
  const double h = 1e-6;
  for (int k = 0; k < 3; ++k)
    for (int d = 0; d < 3; ++d) {
      std::array<Vec3, 3> q = p;
      q[k][d] += h;
      const double ep = ecvt_triangle_energy(q[0], q[1], q[2]);
      q[k][d] -= 2 * h;
      const double em = ecvt_triangle_energy(q[0], q[1], q[2]);
      worst = std::max(worst, std::abs((ep - em) / (2 * h) - e.grad[k][d]) / scale);
    }
  return worst;
}

}  // namespace

TEST_CASE("energy: ECVT triangle gradient matches finite differences on acute triangles") {
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 200; ++trial) {
    const double apex = 61.0 + 28.0 * trial / 200.0;  // largest angle in (60, 89] degrees
    const auto p = triangle_with_angle(apex, rng);
    const double da = (p[1] - p[0]).dot(p[2] - p[0]), db = (p[2] - p[1]).dot(p[0] - p[1]),
                 dc = (p[0] - p[2]).dot(p[1] - p[2]);
    if (da < 0 || db < 0 || dc < 0) continue;  // the random sides made another corner obtuse
    CAPTURE(trial);
    CHECK(gradient_error(p) <= 1e-6);
  }
}

TEST_CASE("energy: the acute closed form agrees with the general fan decomposition") {
  // ecvt_triangle takes a closed form on acute triangles (ecvt_stencil.cpp); the general path
  // integrates the corner regions of corner_moments by fans. Both must agree to round-off,
  // including right triangles, where the circumcentre sits on the hypotenuse.
  std::mt19937_64 rng(21);
  int compared = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const double apex = trial < 20 ? 90.0 : 60.0 + 30.0 * trial / 300.0;
    const auto p = triangle_with_angle(apex, rng);
    const double da = (p[1] - p[0]).dot(p[2] - p[0]), db = (p[2] - p[1]).dot(p[0] - p[1]),
                 dc = (p[0] - p[2]).dot(p[1] - p[2]);
    if (da < 0 || db < 0 || dc < 0) continue;
    ++compared;
    const TriangleEnergy fast = ecvt_triangle(p[0], p[1], p[2]);
    const TriangleEnergy general = ecvt_triangle_general(p[0], p[1], p[2]);
    const CornerMoments m = corner_moments(p[0], p[1], p[2]);
    CAPTURE(trial);
    CHECK(fast.energy == doctest::Approx(general.energy).epsilon(1e-12));
    CHECK(ecvt_triangle_energy(p[0], p[1], p[2]) == doctest::Approx(general.energy).epsilon(1e-12));
    CHECK(fast.energy == doctest::Approx(m.second[0] + m.second[1] + m.second[2]).epsilon(1e-12));
    double scale = 0.0;
    for (const Vec3& g : general.grad) scale = std::max(scale, g.norm());
    for (int k = 0; k < 3; ++k) CHECK((fast.grad[k] - general.grad[k]).norm() <= 1e-12 * scale);
  }
  CHECK(compared >= 150);
}

TEST_CASE("energy: ECVT triangle gradient matches finite differences on obtuse triangles") {
  std::mt19937_64 rng(12);
  for (int trial = 0; trial < 300; ++trial) {
    const double apex = 91.0 + 78.0 * trial / 300.0;  // obtuse angle in (90, 169] degrees
    const auto p = triangle_with_angle(apex, rng);
    CAPTURE(trial);
    CAPTURE(apex);
    CHECK(gradient_error(p) <= 1e-6);
  }
}

TEST_CASE("energy: printed Eq. 10 (K = L^3/24 everywhere) is wrong on obtuse triangles") {
  // The obtuse correction must matter: with it removed the gradient is off by percents.
  std::mt19937_64 rng(13);
  const auto p = triangle_with_angle(130.0, rng);
  const TriangleEnergy e = ecvt_triangle(p[0], p[1], p[2]);
  const Vec3 a = p[0], b = p[1], c = p[2];  // obtuse at a: edge bc is the corrected one
  const double full = edge_weight(b, c, a), plain = std::pow((c - b).norm(), 3) / 24.0;
  CHECK(full < 0.95 * plain);
  CHECK(gradient_error(p) <= 1e-6);
  CHECK(e.energy > 0.0);
}

TEST_CASE("energy: obtuse edge weight ratios on isosceles triangles (docs/METHOD.md section 2)") {
  // Isosceles with apex angle theta at y: K/(L^3/24) = 0.934 at 100, 0.667 at 120, 0.354 at 150.
  const double expected[3][2] = {{100.0, 0.934}, {120.0, 0.667}, {150.0, 0.354}};
  for (const auto& row : expected) {
    const double half = row[0] * kPi / 360.0;
    const Vec3 y(0, 0, 0), a(-std::sin(half), -std::cos(half), 0), x(std::sin(half), -std::cos(half), 0);
    const double L = (x - a).norm();
    CAPTURE(row[0]);
    CHECK(edge_weight(a, x, y) / (L * L * L / 24.0) == doctest::Approx(row[1]).epsilon(2e-3));
    CHECK(edge_weight(x, a, y) / (L * L * L / 24.0) == doctest::Approx(row[1]).epsilon(2e-3));
  }
}

TEST_CASE("energy: corner regions partition the triangle and match the closed forms") {
  std::mt19937_64 rng(14);
  for (int trial = 0; trial < 100; ++trial) {
    const double apex = 40.0 + 130.0 * trial / 100.0;
    const auto p = triangle_with_angle(std::max(apex, 61.0), rng);
    const CornerMoments m = corner_moments(p[0], p[1], p[2]);
    const double area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).norm();
    CAPTURE(trial);
    CHECK(m.mass[0] + m.mass[1] + m.mass[2] == doctest::Approx(area).epsilon(1e-12));
    // Each region is closer to its own corner than to the others: the centroid of R_k is.
    for (int k = 0; k < 3; ++k) {
      const Vec3 centroid = p[k] + m.first[k] / m.mass[k];
      for (int j = 0; j < 3; ++j)
        if (j != k) CHECK((centroid - p[k]).norm() <= (centroid - p[j]).norm() + 1e-12);
    }
    const Vec3 a = p[0], b = p[1], c = p[2];
    const double da = (b - a).dot(c - a), db = (c - b).dot(a - b), dc = (a - c).dot(b - c);
    if (da >= 0 && db >= 0 && dc >= 0) {
      // m_a = (|ab|^2 cot C + |ac|^2 cot B) / 8 and E_T = sum_e L^4 cot g (3 + cot^2 g) / 96.
      const auto cot = [](const Vec3& apex_pt, const Vec3& u, const Vec3& v) {
        const Vec3 e1 = u - apex_pt, e2 = v - apex_pt;
        return e1.dot(e2) / e1.cross(e2).norm();
      };
      const double cotA = cot(a, b, c), cotB = cot(b, c, a), cotC = cot(c, a, b);
      CHECK(m.mass[0] == doctest::Approx(((b - a).squaredNorm() * cotC + (c - a).squaredNorm() * cotB) / 8).epsilon(1e-12));
      const double et = (std::pow((b - c).norm(), 4) * cotA * (3 + cotA * cotA) +
                         std::pow((c - a).norm(), 4) * cotB * (3 + cotB * cotB) +
                         std::pow((a - b).norm(), 4) * cotC * (3 + cotC * cotC)) / 96.0;
      CHECK(m.second[0] + m.second[1] + m.second[2] == doctest::Approx(et).epsilon(1e-12));
    }
  }
}

TEST_CASE("energy: the ECVT energy is invariant under rigid motions") {
  std::mt19937_64 rng(15);
  const auto p = triangle_with_angle(120.0, rng);
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  const Vec3 s(3, -2, 5);
  const TriangleEnergy e0 = ecvt_triangle(p[0], p[1], p[2]);
  const TriangleEnergy e1 = ecvt_triangle(rot * p[0] + s, rot * p[1] + s, rot * p[2] + s);
  CHECK(e1.energy == doctest::Approx(e0.energy).epsilon(1e-12));
  for (int k = 0; k < 3; ++k) CHECK((e1.grad[k] - rot * e0.grad[k]).norm() <= 1e-12);
  CHECK((e0.grad[0] + e0.grad[1] + e0.grad[2]).norm() <= 1e-12);  // translation invariance
}

TEST_CASE("energy: volume and area stencils match finite differences") {
  std::mt19937_64 rng(16);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 50; ++trial) {
    std::array<Vec3, 3> p = {Vec3(u(rng), u(rng), u(rng)), Vec3(u(rng), u(rng), u(rng)),
                             Vec3(u(rng), u(rng), u(rng))};
    const TriangleVolume v = volume_triangle(p[0], p[1], p[2]);
    const TriangleArea a = area_triangle(p[0], p[1], p[2]);
    const double h = 1e-6;
    for (int k = 0; k < 3; ++k)
      for (int d = 0; d < 3; ++d) {
        auto q = p;
        q[k][d] += h;
        const double vp = volume_triangle(q[0], q[1], q[2]).volume, ap = area_triangle(q[0], q[1], q[2]).area;
        q[k][d] -= 2 * h;
        const double vm = volume_triangle(q[0], q[1], q[2]).volume, am = area_triangle(q[0], q[1], q[2]).area;
        CHECK((vp - vm) / (2 * h) == doctest::Approx(v.grad[k][d]).epsilon(1e-6).scale(1.0));
        CHECK((ap - am) / (2 * h) == doctest::Approx(a.grad[k][d]).epsilon(1e-6).scale(1.0));
      }
  }
}
