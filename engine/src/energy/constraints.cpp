#include "energy/constraints.hpp"

#include "plateau/engine/errors.hpp"

#include <cstdint>
#include <unordered_map>

namespace plateau::engine::energy {
namespace {

std::uint64_t directed_key(int a, int b) {
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) |
         static_cast<std::uint32_t>(b);
}

}  // namespace

BodyVolumes::BodyVolumes(const Model& model)
    : bodies_(static_cast<int>(model.bodies.size())), faces_(model.mesh.faces) {
  if (bodies_ == 0) return;
  if (model.face_bodies.size() != model.mesh.faces.size())
    throw InvalidInput("face_bodies", "expected one entry per face");
  // Directed edge multiplicities per body: a closed chain cancels every edge; what is left are
  // the open edges the cones close.
  std::vector<std::unordered_map<std::uint64_t, int>> directed(bodies_);
  for (int f = 0; f < static_cast<int>(faces_.size()); ++f) {
    const FaceBodies& fb = model.face_bodies[f];
    for (int side = 0; side < 2; ++side) {
      const int body = side == 0 ? fb.inside : fb.outside;
      if (body < 0) continue;
      if (body >= bodies_) throw InvalidInput("face " + std::to_string(f), "names no valid body");
      sides_.push_back({f, body, side == 0 ? 1.0 : -1.0});
      const Face& t = faces_[f];
      for (int e = 0; e < 3; ++e) {
        int u = t[e], w = t[(e + 1) % 3];
        if (side == 1) std::swap(u, w);  // the outside body sees the face reversed
        ++directed[body][directed_key(u, w)];
        --directed[body][directed_key(w, u)];
      }
    }
  }
  anchors_.assign(bodies_, Vec3::Zero());
  for (int body = 0; body < bodies_; ++body) {
    Vec3 centroid = Vec3::Zero();
    int count = 0;
    for (const auto& [k, c] : directed[body]) {
      if (c <= 0) continue;  // each open edge once, in its positive direction
      const int a = static_cast<int>(k >> 32), b = static_cast<int>(k & 0xffffffffu);
      open_.push_back({body, a, b, static_cast<double>(c)});
      centroid += model.mesh.point(a);
      ++count;
    }
    if (count == 0) continue;
    centroid /= static_cast<double>(count);
    anchors_[body] = model.surfaces.empty() ? centroid : model.surfaces.front().closest_point(centroid);
  }
}

void BodyVolumes::evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& volumes,
                           Eigen::MatrixXd* grads) const {
  volumes.setZero(bodies_);
  if (grads) grads->setZero(x.size(), bodies_);
  for (const Side& s : sides_) {
    const Face& t = faces_[s.face];
    const Vec3 a = x.segment<3>(3 * t[0]), b = x.segment<3>(3 * t[1]), c = x.segment<3>(3 * t[2]);
    volumes[s.body] += s.sign * a.dot(b.cross(c)) / 6.0;
    if (grads) {
      auto col = grads->col(s.body);
      col.segment<3>(3 * t[0]) += (s.sign / 6.0) * b.cross(c);
      col.segment<3>(3 * t[1]) += (s.sign / 6.0) * c.cross(a);
      col.segment<3>(3 * t[2]) += (s.sign / 6.0) * a.cross(b);
    }
  }
  // Cone face (anchor, b, a) closes the open edge a -> b.
  for (const OpenEdge& e : open_) {
    const Vec3& o = anchors_[e.body];
    const Vec3 a = x.segment<3>(3 * e.a), b = x.segment<3>(3 * e.b);
    volumes[e.body] += e.count * o.dot(b.cross(a)) / 6.0;
    if (grads) {
      auto col = grads->col(e.body);
      col.segment<3>(3 * e.b) += (e.count / 6.0) * a.cross(o);
      col.segment<3>(3 * e.a) += (e.count / 6.0) * o.cross(b);
    }
  }
}

CableLengths::CableLengths(const Model& model) : cables_(static_cast<int>(model.cables.size())) {
  if (cables_ == 0) return;
  const Topology topo = build_topology(model.mesh);
  for (const BoundaryHalfedge& h : topo.boundary) {
    const VertexConstraint& ca = model.constraints[h.from];
    const VertexConstraint& cb = model.constraints[h.to];
    int cable = -1;
    if (ca.kind == VertexKind::Cable) cable = ca.cable;
    if (cb.kind == VertexKind::Cable) {
      if (cable >= 0 && cb.cable != cable)
        throw InvalidInput("vertex " + std::to_string(h.to), "two cables meet without a pinned end");
      cable = cb.cable;
    }
    if (cable < 0) continue;
    if (cable >= cables_) throw InvalidInput("vertex " + std::to_string(h.from), "names no valid cable");
    edges_.push_back({cable, h.from, h.to});
  }
}

void CableLengths::evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& lengths,
                            Eigen::MatrixXd* grads) const {
  lengths.setZero(cables_);
  if (grads) grads->setZero(x.size(), cables_);
  for (const Edge& e : edges_) {
    const Vec3 d = x.segment<3>(3 * e.a) - x.segment<3>(3 * e.b);
    const double len = d.norm();
    lengths[e.cable] += len;
    if (grads && len > 0.0) {
      grads->col(e.cable).segment<3>(3 * e.a) += d / len;
      grads->col(e.cable).segment<3>(3 * e.b) -= d / len;
    }
  }
}

}  // namespace plateau::engine::energy
