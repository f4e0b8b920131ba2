// Delaunay edge flips between L-BFGS rounds (METHOD.md section 7, "Mesh update").
#pragma once
#include "plateau/engine/mesh.hpp"

namespace plateau::engine::remesh {

struct FlipOptions {
  double angle_tolerance = 1e-9;  ///< flip when the opposite angles sum above pi + this
  int max_flips_per_edge = 4;     ///< an edge re-created more often in one pass is left alone
};

struct FlipReport {
  int flips = 0;
  int unflippable = 0;  ///< violating edges whose flipped edge already exists (topology events)
};

/// Flips interior two-face edges until every pair of opposite angles sums to at most pi.
/// Boundary and non-manifold edges are never flipped; a flip whose new edge already exists is
/// refused and counted. Vertex positions are unchanged.
FlipReport delaunay_flip_pass(Mesh& mesh, const FlipOptions& options = {});

/// True when the two angles opposite interior edge (i, j) sum above pi + tolerance.
bool violates_delaunay(const Vec3& i, const Vec3& j, const Vec3& k, const Vec3& l,
                       double tolerance);

}  // namespace plateau::engine::remesh
