// The enclosed volume of each connected piece of a film: a film that has split into pieces
// holds each piece's volume separately (one total volume over two drops is itself unstable:
// the smaller, at the higher pressure, empties into the larger).
#pragma once
#include "plateau/engine/model.hpp"

#include <Eigen/Core>

#include <vector>

namespace plateau::engine::energy {

/// Volume of each connected piece (faces joined through shared vertices), measured as
/// enclosed_volume() measures the whole film: the faces' signed volumes (1/6) a . (b x c), each
/// open boundary loop closed by the cone to its anchor (Model::loop_anchor, fixed at
/// construction), the loop counted in the piece of its vertices. The pieces' volumes sum to the
/// film's enclosed volume. Pieces are numbered in the order of their first face.
class PieceVolumes {
 public:
  explicit PieceVolumes(const Model& model);
  int count() const { return pieces_; }
  /// The piece of each vertex (-1 for a vertex no face uses).
  const std::vector<int>& piece_of_vertex() const { return vertex_piece_; }
  /// Vertices of each piece.
  const std::vector<int>& vertex_counts() const { return vertex_counts_; }
  /// volumes (resized to count()) and, when grads is set, its columns dVol_p/dx (3N x count()).
  void evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& volumes, Eigen::MatrixXd* grads) const;

 private:
  int pieces_ = 0;
  int n_ = 0;
  std::vector<int> vertex_piece_, face_piece_, vertex_counts_;
  std::vector<Face> faces_;
  struct Cone {
    int piece, from, to;
    Vec3 anchor;
  };
  std::vector<Cone> cones_;
};

}  // namespace plateau::engine::energy
