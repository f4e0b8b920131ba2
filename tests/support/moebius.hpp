// The Moebius band of the paper's Figure 12, built in code: its double-loop boundary curve, a
// family of such curves pinched together at one place, and a triangulated band spanning one.
#pragma once
#include "plateau/engine/curve.hpp"
#include "plateau/engine/model.hpp"

#include <cstdint>

namespace plateau::test {

/// The boundary of a Moebius band about the circle of radius `radius` in z = 0, pinched at
/// theta = pi: c(s) = R (cos s, sin s, 0) + w(s) d(s), s in [0, 4 pi), with
/// d(s) = (cos(s/2) cos s, cos(s/2) sin s, sin(s/2)) and the half-width
/// w(s) = w0 (1 - pinch ((1 - cos s) / 2)^sharpness). pinch = 0 is the plain band's boundary,
/// pinch -> 1 brings its two strands together at theta = pi (gap 2 w0 (1 - pinch) there). The
/// points are linear in w, so interpolating two of these point by point (solve_process) moves
/// through the family. `points` samples, at s = 4 pi (i + 1/2) / points.
struct MoebiusCurve {
  double radius = 1.0;
  double half_width = 0.3;
  double pinch = 0.0;
  double sharpness = 6.0;
  int points = 240;

  engine::Vec3 at(double s) const;
  engine::Curve curve() const;
};

/// A triangulated band spanning `c`: `columns` x `rows` vertices (rows >= 2) at
/// core(theta) + v w(theta) d(theta), v in [-1, 1], the last column joined to the first with
/// the rows reversed (the half twist), diagonals alternating. Rim vertices are OnCurve on curve
/// 0 (projected onto it); interior vertices are moved along the band by up to `jitter` of a
/// cell (seeded), so runs with different seeds start from different meshes. One-sided: Euler
/// characteristic 0, not orientable.
engine::Model moebius_band(const MoebiusCurve& c, int columns, int rows, double jitter,
                           std::uint64_t seed);

}  // namespace plateau::test
