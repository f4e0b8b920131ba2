// The scalar constraints a run holds besides the vertex projections: body volumes of a bubble
// cluster and cable lengths, with their gradients, on a fixed connectivity.
#pragma once
#include "plateau/engine/model.hpp"

#include <Eigen/Core>

#include <vector>

namespace plateau::engine::energy {

/// Volume of each body of a cluster: the signed volumes of its faces (model.face_bodies), with
/// the open edges of a body's face chain (where it rests on a support) closed by cones to an
/// anchor fixed at construction: the support point nearest the chain's open vertices (exact for
/// a plane, where the cones lie in the plane).
class BodyVolumes {
 public:
  explicit BodyVolumes(const Model& model);
  int count() const { return bodies_; }
  /// volumes (resized to count()) and, when grads is set, its columns dVol_b/dx (3N x count()).
  void evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& volumes, Eigen::MatrixXd* grads) const;

  /// A face counted in a body, with sign +1 (the body is inside) or -1 (outside).
  struct Side {
    int face, body;
    double sign;
  };
  /// An open edge a -> b of a body's face chain, closed by the cone face (anchor, b, a).
  struct OpenEdge {
    int body, a, b;
    double count;  ///< signed multiplicity of the directed edge a -> b in the body's chain
  };
  // The pieces, for the per-body terms (energy/terms/body_volume_term.hpp).
  const std::vector<Face>& faces() const { return faces_; }
  const std::vector<Side>& sides() const { return sides_; }
  const std::vector<OpenEdge>& open_edges() const { return open_; }
  const Vec3& anchor(int body) const { return anchors_[body]; }

 private:
  int bodies_ = 0;
  std::vector<Face> faces_;
  std::vector<Side> sides_;
  std::vector<OpenEdge> open_;
  std::vector<Vec3> anchors_;
};

/// Length of each cable (model.cables): the boundary edges with a Cable vertex of that cable.
class CableLengths {
 public:
  explicit CableLengths(const Model& model);
  int count() const { return cables_; }
  void evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& lengths, Eigen::MatrixXd* grads) const;

  struct Edge {
    int cable, a, b;
  };
  /// The cables' boundary edges, for the per-cable terms (energy/terms/cable_length_term.hpp).
  const std::vector<Edge>& edges() const { return edges_; }

 private:
  int cables_ = 0;
  std::vector<Edge> edges_;
};

}  // namespace plateau::engine::energy
