// What the solver optimises: the mesh, how each vertex may move, and the boundary curves.
#pragma once
#include "plateau/engine/curve.hpp"
#include "plateau/engine/mesh.hpp"

#include <vector>

namespace plateau::engine {

struct Model {
  Mesh mesh;
  std::vector<VertexConstraint> constraints;  ///< one per vertex; Pinned boundary vertices keep
                                              ///< their curve index so loops stay anchored
  std::vector<Curve> curves;                  ///< boundary curves

  /// Cone apex closing boundary loop `loop` (vertex cycle) for the volume functional: the centre
  /// of the loop's curve, or the loop's vertex centroid when its vertices carry no curve.
  Vec3 loop_anchor(const std::vector<int>& loop) const;
};

/// Renumbers vertices along a Morton (Z-order) curve of their positions and sorts faces by their
/// first vertex, so that the per-triangle loop walks memory in order (large meshes run about
/// twice as fast). Positions, faces and constraints are permuted together.
void reorder_spatially(Model& model);

/// Pins the sliding boundary vertices that sit on a feature corner of their curve (a polyline
/// corner sharper than Curve::kFeatureTurnDeg): sliding away would cut the corner off. Returns
/// how many were pinned.
int pin_feature_corners(Model& model);

/// Enclosed volume as the solver measures it (METHOD.md section 3): closed surfaces by the
/// divergence theorem, open ones closed off by the cone from each boundary loop's anchor.
double enclosed_volume(const Model& model);

/// Throws InvalidInput naming the element at fault unless every position is finite, every face
/// indexes existing distinct vertices, and constraints/curves are consistent with the mesh.
void check_model(const Model& model);

}  // namespace plateau::engine
