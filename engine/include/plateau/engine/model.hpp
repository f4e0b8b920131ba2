// What the solver optimises: the mesh, how each vertex may move, and the boundary curves.
#pragma once
#include "plateau/engine/curve.hpp"
#include "plateau/engine/mesh.hpp"
#include "plateau/engine/surface.hpp"

#include <array>

#include <vector>

namespace plateau::engine {

/// A cable: a boundary stretch between two pinned ends whose total length is held (its vertices
/// are VertexKind::Cable, free in space otherwise).
struct Cable {
  Vec3 from = Vec3::Zero();
  Vec3 to = Vec3::Zero();
  double length = 0.0;
};

/// What holds one body of a bubble cluster: its volume or its pressure p = 2H (per unit tension).
struct BodyControl {
  enum class Kind { Volume, Pressure };
  Kind kind = Kind::Volume;
  double value = 0.0;
};

/// The two sides of a face in a bubble cluster: its normal points from body `inside` into body
/// `outside`; -1 is the exterior.
struct FaceBodies {
  int inside = -1;
  int outside = -1;
};

struct Model {
  Mesh mesh;
  std::vector<VertexConstraint> constraints;  ///< one per vertex; Pinned boundary vertices keep
                                              ///< their curve index so loops stay anchored
  std::vector<Curve> curves;                  ///< boundary curves
  std::vector<Surface> surfaces;              ///< support surfaces of OnSurface vertices
  std::vector<Cable> cables;                  ///< cables of Cable vertices
  /// Bubble clusters: one entry per face (empty otherwise). Faces of one sheet share their
  /// bodies; sheets meet along Plateau borders (edges with three or more faces).
  std::vector<FaceBodies> face_bodies;
  std::vector<BodyControl> bodies;            ///< per body of a cluster (empty otherwise)

  bool is_cluster() const { return !bodies.empty(); }

  /// Cone apex closing boundary loop `loop` (vertex cycle) for the volume functional: the centre
  /// of the loop's curve; for a contact line (OnSurface vertices, no curve) the point of their
  /// support nearest the loop's vertex centroid (on a plane the cone then lies in the plane);
  /// otherwise the loop's vertex centroid.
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

/// Enclosed volume as the solver measures it (docs/METHOD.md section 3): closed surfaces by the
/// divergence theorem, open ones closed off by the cone from each boundary loop's anchor.
double enclosed_volume(const Model& model);

/// Volume of each body of a cluster (model.bodies order): the faces' signed volumes by
/// model.face_bodies, open stretches (a body resting on a support) closed by cones from the
/// point of the support nearest the body's contact line (exact for a plane).
std::vector<double> body_volumes(const Model& model);

/// Throws InvalidInput naming the element at fault unless every position is finite, every face
/// indexes existing distinct vertices, and constraints/curves are consistent with the mesh.
void check_model(const Model& model);

}  // namespace plateau::engine
