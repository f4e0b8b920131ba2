#include "energy/ecvt_stencil.hpp"

#include <cmath>

namespace plateau::engine::energy {
namespace {

// Accumulates the moments of the triangle (a, p, q) about a (docs/METHOD.md section 1, "fanning").
// Every fan triangle lies in the plane of T and runs counter-clockwise about its unit normal n,
// so its area is n.(u x v)/2 without a square root.
inline void add_fan(const Vec3& a, const Vec3& p, const Vec3& q, const Vec3& n, double& mass,
                    Vec3& first, double& second) {
  const Vec3 u = p - a, v = q - a;
  const double area = 0.5 * n.dot(u.cross(v));
  mass += area;
  first += (area / 3.0) * (u + v);
  second += (area / 6.0) * (u.squaredNorm() + v.squaredNorm() + u.dot(v));
}

// Region R_a of corner a in triangle (a, b, c): a, then the polygon vertices after a.
// d_a, d_b, d_c are the dot products at each corner (negative = obtuse there).
inline void corner_region(const Vec3& a, const Vec3& b, const Vec3& c, double da, double db,
                          double dc, const Vec3& circumcentre, const Vec3& n, double& mass,
                          Vec3& first, double& second) {
  const Vec3 mab = 0.5 * (a + b), mac = 0.5 * (a + c);
  mass = 0.0;
  first.setZero();
  second = 0.0;
  if (da < 0.0) {  // obtuse at a: pentagon a, M_ab, P_b, P_c, M_ac
    const Vec3 pb = b + ((b - a).squaredNorm() / (2.0 * db)) * (c - b);
    const Vec3 pc = c + ((c - a).squaredNorm() / (2.0 * dc)) * (b - c);
    add_fan(a, mab, pb, n, mass, first, second);
    add_fan(a, pb, pc, n, mass, first, second);
    add_fan(a, pc, mac, n, mass, first, second);
  } else if (db < 0.0) {  // obtuse at b: triangle a, M_ab, Q_b
    const Vec3 qb = a + ((b - a).squaredNorm() / (2.0 * da)) * (c - a);
    add_fan(a, mab, qb, n, mass, first, second);
  } else if (dc < 0.0) {  // obtuse at c: triangle a, Q_c, M_ac
    const Vec3 qc = a + ((c - a).squaredNorm() / (2.0 * da)) * (b - a);
    add_fan(a, qc, mac, n, mass, first, second);
  } else {  // kite a, M_ab, O, M_ac
    add_fan(a, mab, circumcentre, n, mass, first, second);
    add_fan(a, circumcentre, mac, n, mass, first, second);
  }
}

// Circumcentre from the (unnormalised) normal cr = (b - a) x (c - a).
inline Vec3 circumcentre(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& cr) {
  const Vec3 e = b - a, w = c - a;
  return a + (e.squaredNorm() * w.cross(cr) + w.squaredNorm() * cr.cross(e)) /
                 (2.0 * cr.squaredNorm());
}

// Shared by the energy-only and the energy-and-gradient paths.
inline CornerMoments moments_with_normal(const Vec3& a, const Vec3& b, const Vec3& c,
                                         const Vec3& cr, const Vec3& n) {
  const double da = (b - a).dot(c - a), db = (c - b).dot(a - b), dc = (a - c).dot(b - c);
  const bool acute = da >= 0.0 && db >= 0.0 && dc >= 0.0;
  const Vec3 o = acute ? circumcentre(a, b, c, cr) : Vec3::Zero();
  CornerMoments m;
  corner_region(a, b, c, da, db, dc, o, n, m.mass[0], m.first[0], m.second[0]);
  corner_region(b, c, a, db, dc, da, o, n, m.mass[1], m.first[1], m.second[1]);
  corner_region(c, a, b, dc, da, db, o, n, m.mass[2], m.first[2], m.second[2]);
  return m;
}

// K_a(aX) with L = |aX| known (see edge_weight).
inline double edge_weight_with_length(const Vec3& a, const Vec3& x, const Vec3& y, double L) {
  const double base = L * L * L / 24.0;
  const double k = (a - y).dot(x - y);
  if (k >= 0.0) return base;  // the angle at y is not obtuse
  const double l2 = (y - a).squaredNorm();
  const double u = (y - a).dot(x - a) / L;
  const double lu = L - u;
  return base - k * k * (4.0 * L * L * u + 2.0 * l2 * u - L * l2 - 5.0 * L * u * u) /
                    (24.0 * u * u * lu * lu);
}

}  // namespace

double edge_weight(const Vec3& a, const Vec3& x, const Vec3& y) {
  return edge_weight_with_length(a, x, y, (x - a).norm());
}

CornerMoments corner_moments(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 cr = (b - a).cross(c - a);
  return moments_with_normal(a, b, c, cr, cr.normalized());
}

namespace {

// Acute (or right) triangle: every corner region is the kite (p, M_px, O, M_py), and the fan
// formulas simplify because the circumcentre O projects onto each edge at its midpoint:
// |O - p|^2 = R^2 and (M_px - p).(O - p) = |x - p|^2 / 4, so the half-kite (p, M_px, O) has
// area h = n.((x - p) x (O - p)) / 4, first moment (h / 3)((x - p) / 2 + (O - p)) and second
// moment (h / 6)(|x - p|^2 / 2 + R^2). Its edge weights are all L^3 / 24 (no obtuse angle), so
// K nu = (L^2 / 24) (e x n) needs no edge length. Same values as the general path to round-off
// (tests/engine/energy_ecvt_test.cpp), at a third of the cost.
void ecvt_acute(const Vec3* p[3], const Vec3& cr, const Vec3& n, double& energy,
                std::array<Vec3, 3>* grad) {
  const Vec3 e[3] = {*p[1] - *p[0], *p[2] - *p[1], *p[0] - *p[2]};  // e[k] = p[k+1] - p[k]
  const double l2[3] = {e[0].squaredNorm(), e[1].squaredNorm(), e[2].squaredNorm()};
  const double inv = 1.0 / (2.0 * cr.squaredNorm());
  // O - p[0] from the standard formula with e0 = b - a and -e2 = c - a.
  const Vec3 oa = (l2[0] * (-e[2]).cross(cr) + l2[2] * cr.cross(e[0])) * inv;
  const Vec3 o[3] = {oa, oa - e[0], oa + e[2]};  // O - p[k]
  const double r2 = oa.squaredNorm();
  // Half-kite on edge k (between p[k] and p[k+1]): the same area from either end.
  double h[3];
  for (int k = 0; k < 3; ++k) h[k] = 0.25 * n.dot(e[k].cross(o[k]));
  energy = 0.0;
  for (int k = 0; k < 3; ++k) energy += (h[k] / 3.0) * (0.5 * l2[k] + r2);  // two halves per edge
  if (!grad) return;
  for (int k = 0; k < 3; ++k) {
    const int kp = (k + 2) % 3;  // edge kp runs from p[kp] to p[k]
    // Corner k: half-kites on edge k (toward p[k+1]) and on edge kp (toward p[k-1]).
    const Vec3 first = (h[k] / 3.0) * (0.5 * e[k] + o[k]) + (h[kp] / 3.0) * (-0.5 * e[kp] + o[k]);
    (*grad)[k] = -2.0 * first + (l2[k] / 24.0) * e[k].cross(n) + (l2[kp] / 24.0) * e[kp].cross(n);
  }
}

}  // namespace

TriangleEnergy ecvt_triangle(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 cr = (b - a).cross(c - a);
  const Vec3 n = cr.normalized();
  if ((b - a).dot(c - a) >= 0.0 && (c - b).dot(a - b) >= 0.0 && (a - c).dot(b - c) >= 0.0) {
    const Vec3* p[3] = {&a, &b, &c};
    TriangleEnergy out;
    ecvt_acute(p, cr, n, out.energy, &out.grad);
    return out;
  }
  return ecvt_triangle_general(a, b, c);
}

double ecvt_triangle_energy(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 cr = (b - a).cross(c - a);
  const Vec3 n = cr.normalized();
  if ((b - a).dot(c - a) >= 0.0 && (c - b).dot(a - b) >= 0.0 && (a - c).dot(b - c) >= 0.0) {
    const Vec3* p[3] = {&a, &b, &c};
    double energy = 0.0;
    ecvt_acute(p, cr, n, energy, nullptr);
    return energy;
  }
  const CornerMoments m = moments_with_normal(a, b, c, cr, n);
  return m.second[0] + m.second[1] + m.second[2];
}

TriangleEnergy ecvt_triangle_general(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 cr = (b - a).cross(c - a);
  const Vec3 n = cr.normalized();
  const CornerMoments m = moments_with_normal(a, b, c, cr, n);
  TriangleEnergy out;
  out.energy = m.second[0] + m.second[1] + m.second[2];
  const Vec3* p[3] = {&a, &b, &c};
  // Edge (k, k+1) of a counter-clockwise triangle: its outward in-plane normal is e x n / |e|.
  Vec3 nu[3];
  double len[3];
  for (int k = 0; k < 3; ++k) {
    const Vec3 e = *p[(k + 1) % 3] - *p[k];
    len[k] = e.norm();
    nu[k] = e.cross(n) / len[k];
  }
  for (int k = 0; k < 3; ++k) {
    const int kn = (k + 1) % 3, kp = (k + 2) % 3;
    const Vec3& v = *p[k];
    const Vec3& x = *p[kn];
    const Vec3& y = *p[kp];
    // d/dv int_{R_v} |y - v|^2 = -2 int (y - v) = 2 m (v - c_v), plus the moving-edge terms.
    out.grad[k] = -2.0 * m.first[k] + edge_weight_with_length(v, x, y, len[k]) * nu[k] +
                  edge_weight_with_length(v, y, x, len[kp]) * nu[kp];
  }
  return out;
}

TriangleVolume volume_triangle(const Vec3& a, const Vec3& b, const Vec3& c) {
  TriangleVolume out;
  out.volume = a.dot(b.cross(c)) / 6.0;
  out.grad[0] = b.cross(c) / 6.0;
  out.grad[1] = c.cross(a) / 6.0;
  out.grad[2] = a.cross(b) / 6.0;
  return out;
}

TriangleArea area_triangle(const Vec3& a, const Vec3& b, const Vec3& c) {
  TriangleArea out;
  const Vec3 cr = (b - a).cross(c - a);
  const double len = cr.norm();
  out.area = 0.5 * len;
  if (len > 0.0) {
    const Vec3 n = cr / len;
    out.grad[0] = 0.5 * (b - c).cross(n);
    out.grad[1] = 0.5 * (c - a).cross(n);
    out.grad[2] = 0.5 * (a - b).cross(n);
  }
  return out;
}

}  // namespace plateau::engine::energy
