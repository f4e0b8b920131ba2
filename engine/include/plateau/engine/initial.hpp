// Initial surfaces generated from the boundary curves, or taken from a user mesh.
#pragma once
#include "plateau/engine/model.hpp"
#include "plateau/engine/problem.hpp"

#include <cstdint>
#include <vector>

namespace plateau::engine {

/// Builds the model from problem.initial and problem.boundaries:
///  - Auto: no boundary -> Sphere, one loop -> Disk, two loops -> Tube.
///  - Disk: one loop; a Poisson-disk (or seeded random) vertex distribution mapped onto the loop.
///  - Tube: two loops; normals point away from the axis.
///  - Sphere: no boundary; centre and radius from the spec (radius 0: from a volume control or 1).
///  - Mesh: the user's mesh (already validated); each boundary loop becomes a polyline curve.
///  - Band: one loop that runs twice around; the strip of segments from c(s) to c(s + 1/2),
///    s in [0, 1/2), closing with a half twist (a Moebius band when the loop is its boundary).
/// Boundary vertices get OnCurve (Slide) or Pinned (Pin) with their curve. Vertex counts follow
/// problem.vertices with boundary spacing equal to the interior spacing. Never a regular ring
/// lattice (docs/METHOD.md section 6). Throws InvalidInput naming the field at fault.
Model build_initial_model(const Problem& problem);

/// Planar 2D Delaunay triangulation of points (x, y interleaved); faces counter-clockwise.
/// Duplicate points are an error. O(n log n) expected.
std::vector<Face> delaunay_2d(const std::vector<double>& xy);

/// Poisson-disk samples in the unit disk (radius < 1 - margin) with about `count` points.
std::vector<double> poisson_disk_in_disk(int count, double margin, std::uint64_t seed);

}  // namespace plateau::engine
