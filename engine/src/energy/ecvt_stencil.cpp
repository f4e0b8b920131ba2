#include "energy/ecvt_stencil.hpp"

#include <cmath>

namespace plateau::engine::energy {
namespace {

// Accumulates the moments of the triangle (a, p, q) about a (METHOD.md section 1, "fanning").
inline void add_fan(const Vec3& a, const Vec3& p, const Vec3& q, double& mass, Vec3& first,
                    double& second) {
  const Vec3 u = p - a, v = q - a;
  const double area = 0.5 * u.cross(v).norm();
  mass += area;
  first += (area / 3.0) * (u + v);
  second += (area / 6.0) * (u.squaredNorm() + v.squaredNorm() + u.dot(v));
}

// Region R_a of corner a in triangle (a, b, c): a, then the polygon vertices after a.
// d_a, d_b, d_c are the dot products at each corner (negative = obtuse there).
inline void corner_region(const Vec3& a, const Vec3& b, const Vec3& c, double da, double db,
                          double dc, const Vec3& circumcentre, double& mass, Vec3& first,
                          double& second) {
  const Vec3 mab = 0.5 * (a + b), mac = 0.5 * (a + c);
  mass = 0.0;
  first.setZero();
  second = 0.0;
  if (da < 0.0) {  // obtuse at a: pentagon a, M_ab, P_b, P_c, M_ac
    const Vec3 pb = b + ((b - a).squaredNorm() / (2.0 * db)) * (c - b);
    const Vec3 pc = c + ((c - a).squaredNorm() / (2.0 * dc)) * (b - c);
    add_fan(a, mab, pb, mass, first, second);
    add_fan(a, pb, pc, mass, first, second);
    add_fan(a, pc, mac, mass, first, second);
  } else if (db < 0.0) {  // obtuse at b: triangle a, M_ab, Q_b
    const Vec3 qb = a + ((b - a).squaredNorm() / (2.0 * da)) * (c - a);
    add_fan(a, mab, qb, mass, first, second);
  } else if (dc < 0.0) {  // obtuse at c: triangle a, Q_c, M_ac
    const Vec3 qc = a + ((c - a).squaredNorm() / (2.0 * da)) * (b - a);
    add_fan(a, qc, mac, mass, first, second);
  } else {  // kite a, M_ab, O, M_ac
    add_fan(a, mab, circumcentre, mass, first, second);
    add_fan(a, circumcentre, mac, mass, first, second);
  }
}

inline Vec3 circumcentre(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 e = b - a, w = c - a;
  const Vec3 n = e.cross(w);
  return a + (e.squaredNorm() * w.cross(n) + w.squaredNorm() * n.cross(e)) / (2.0 * n.squaredNorm());
}

// Unit vector in the plane of the triangle, perpendicular to edge (p, q), pointing away from r.
inline Vec3 outward_edge_normal(const Vec3& p, const Vec3& q, const Vec3& r) {
  const Vec3 e = q - p;
  const Vec3 w = r - p;
  const Vec3 perp = w - (w.dot(e) / e.squaredNorm()) * e;
  return -perp.normalized();
}

}  // namespace

double edge_weight(const Vec3& a, const Vec3& x, const Vec3& y) {
  const Vec3 ax = x - a;
  const double L = ax.norm();
  const double base = L * L * L / 24.0;
  const double k = (a - y).dot(x - y);
  if (k >= 0.0) return base;  // the angle at y is not obtuse
  const double l2 = (y - a).squaredNorm();
  const double u = (y - a).dot(ax) / L;
  const double lu = L - u;
  return base - k * k * (4.0 * L * L * u + 2.0 * l2 * u - L * l2 - 5.0 * L * u * u) /
                    (24.0 * u * u * lu * lu);
}

CornerMoments corner_moments(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double da = (b - a).dot(c - a), db = (c - b).dot(a - b), dc = (a - c).dot(b - c);
  const bool acute = da >= 0.0 && db >= 0.0 && dc >= 0.0;
  const Vec3 o = acute ? circumcentre(a, b, c) : Vec3::Zero();
  CornerMoments m;
  corner_region(a, b, c, da, db, dc, o, m.mass[0], m.first[0], m.second[0]);
  corner_region(b, c, a, db, dc, da, o, m.mass[1], m.first[1], m.second[1]);
  corner_region(c, a, b, dc, da, db, o, m.mass[2], m.first[2], m.second[2]);
  return m;
}

double ecvt_triangle_energy(const Vec3& a, const Vec3& b, const Vec3& c) {
  const CornerMoments m = corner_moments(a, b, c);
  return m.second[0] + m.second[1] + m.second[2];
}

TriangleEnergy ecvt_triangle(const Vec3& a, const Vec3& b, const Vec3& c) {
  const CornerMoments m = corner_moments(a, b, c);
  TriangleEnergy out;
  out.energy = m.second[0] + m.second[1] + m.second[2];
  const Vec3* p[3] = {&a, &b, &c};
  // Edge normals nu, pointing out of the triangle, for edges (0,1), (1,2), (2,0).
  const Vec3 nu01 = outward_edge_normal(a, b, c);
  const Vec3 nu12 = outward_edge_normal(b, c, a);
  const Vec3 nu20 = outward_edge_normal(c, a, b);
  const Vec3* nu_next[3] = {&nu01, &nu12, &nu20};  // edge (k, k+1)
  const Vec3* nu_prev[3] = {&nu20, &nu01, &nu12};  // edge (k, k-1)
  for (int k = 0; k < 3; ++k) {
    const Vec3& v = *p[k];
    const Vec3& x = *p[(k + 1) % 3];
    const Vec3& y = *p[(k + 2) % 3];
    // d/dv int_{R_v} |y - v|^2 = -2 int (y - v) = 2 m (v - c_v), plus the moving-edge terms.
    out.grad[k] = -2.0 * m.first[k] + edge_weight(v, x, y) * *nu_next[k] +
                  edge_weight(v, y, x) * *nu_prev[k];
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
