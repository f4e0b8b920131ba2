#include "energy/piece_volumes.hpp"

#include <numeric>

namespace plateau::engine::energy {

PieceVolumes::PieceVolumes(const Model& model)
    : n_(model.mesh.num_vertices()), faces_(model.mesh.faces) {
  std::vector<int> parent(n_);
  std::iota(parent.begin(), parent.end(), 0);
  const auto find = [&](int v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (const Face& f : faces_)
    for (int k = 1; k < 3; ++k) {
      const int a = find(f[0]), b = find(f[k]);
      if (a != b) parent[a] = b;
    }
  std::vector<int> id_of_root(n_, -1);
  face_piece_.resize(faces_.size());
  for (std::size_t f = 0; f < faces_.size(); ++f) {
    const int r = find(faces_[f][0]);
    if (id_of_root[r] < 0) id_of_root[r] = pieces_++;
    face_piece_[f] = id_of_root[r];
  }
  vertex_piece_.assign(n_, -1);
  vertex_counts_.assign(pieces_, 0);
  for (const Face& f : faces_)
    for (int v : f) vertex_piece_[v] = id_of_root[find(v)];
  for (int v = 0; v < n_; ++v)
    if (vertex_piece_[v] >= 0) ++vertex_counts_[vertex_piece_[v]];
  const Topology topo = build_topology(model.mesh);
  std::vector<Vec3> anchors;
  for (const auto& loop : topo.boundary_loops) anchors.push_back(model.loop_anchor(loop));
  for (const BoundaryHalfedge& e : topo.boundary)
    cones_.push_back({vertex_piece_[e.from], e.from, e.to, anchors[e.loop]});
}

void PieceVolumes::evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& volumes,
                            Eigen::MatrixXd* grads) const {
  volumes.setZero(pieces_);
  if (grads) grads->setZero(3 * n_, pieces_);
  for (std::size_t f = 0; f < faces_.size(); ++f) {
    const Face& t = faces_[f];
    const int p = face_piece_[f];
    const Vec3 a = x.segment<3>(3 * t[0]), b = x.segment<3>(3 * t[1]), c = x.segment<3>(3 * t[2]);
    volumes[p] += a.dot(b.cross(c)) / 6.0;
    if (grads) {
      grads->block<3, 1>(3 * t[0], p) += b.cross(c) / 6.0;
      grads->block<3, 1>(3 * t[1], p) += c.cross(a) / 6.0;
      grads->block<3, 1>(3 * t[2], p) += a.cross(b) / 6.0;
    }
  }
  // Each boundary half-edge from -> to closed by the cone face (anchor, to, from).
  for (const Cone& e : cones_) {
    const Vec3& g = e.anchor;
    const Vec3 p = x.segment<3>(3 * e.from), q = x.segment<3>(3 * e.to);
    volumes[e.piece] += g.dot(q.cross(p)) / 6.0;
    if (grads) {
      grads->block<3, 1>(3 * e.to, e.piece) += p.cross(g) / 6.0;
      grads->block<3, 1>(3 * e.from, e.piece) += g.cross(q) / 6.0;
    }
  }
}

}  // namespace plateau::engine::energy
