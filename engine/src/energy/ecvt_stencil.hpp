// Per-triangle stencils of the CVT-CMC energies (docs/METHOD.md sections 1-3): pure functions of the
// three corner positions, no mesh and no state, each testable alone by finite differences.
#pragma once
#include "plateau/engine/mesh.hpp"

#include <array>

namespace plateau::engine::energy {

/// Moments of the three restricted Voronoi regions R_a, R_b, R_c of triangle (a, b, c), split by
/// the perpendicular bisectors of its edges (exact for acute and obtuse triangles):
/// mass[k] = |R_k|, first[k] = int_{R_k} (y - p_k) dA, second[k] = int_{R_k} |y - p_k|^2 dA.
struct CornerMoments {
  std::array<double, 3> mass{};
  std::array<Vec3, 3> first{};
  std::array<double, 3> second{};
};
CornerMoments corner_moments(const Vec3& a, const Vec3& b, const Vec3& c);

/// E_T = sum_k int_{R_k} |y - p_k|^2 dA and its exact gradient with respect to a, b, c
/// (docs/METHOD.md section 2: 2 m (p - c) + K nu on both incident edges, with the obtuse-edge K).
struct TriangleEnergy {
  double energy = 0.0;
  std::array<Vec3, 3> grad{};
};
TriangleEnergy ecvt_triangle(const Vec3& a, const Vec3& b, const Vec3& c);
/// The same through the general fan decomposition of corner_moments for every triangle
/// (ecvt_triangle takes a closed form on acute ones); kept to test one against the other.
TriangleEnergy ecvt_triangle_general(const Vec3& a, const Vec3& b, const Vec3& c);
/// Energy only (cheaper: no gradient terms); equal to ecvt_triangle(...).energy.
double ecvt_triangle_energy(const Vec3& a, const Vec3& b, const Vec3& c);

/// The edge weight K_a(aX) of docs/METHOD.md section 2 for the edge from `a` to `x` whose opposite
/// vertex is `y`: L^3/24, minus the obtuse correction when the angle at y exceeds 90 degrees.
double edge_weight(const Vec3& a, const Vec3& x, const Vec3& y);

/// Signed cone volume (1/6) a.(b x c) of triangle (a, b, c) from the origin, and its gradient.
struct TriangleVolume {
  double volume = 0.0;
  std::array<Vec3, 3> grad{};
};
TriangleVolume volume_triangle(const Vec3& a, const Vec3& b, const Vec3& c);

/// Area |(b-a) x (c-a)| / 2 and its gradient (1/2) n x (opposite edge).
struct TriangleArea {
  double area = 0.0;
  std::array<Vec3, 3> grad{};
};
TriangleArea area_triangle(const Vec3& a, const Vec3& b, const Vec3& c);

}  // namespace plateau::engine::energy
