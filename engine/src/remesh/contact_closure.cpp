#include "remesh/contact_closure.hpp"

#include <cmath>
#include <sstream>

namespace plateau::engine::remesh {

ContactClosureReport close_vanished_contacts(Model& model, double edge_length,
                                             const ContactClosureOptions& options) {
  ContactClosureReport report;
  if (!(edge_length > 0.0) || !std::isfinite(edge_length) || model.surfaces.empty()) return report;
  const Topology topo = build_topology(model.mesh);
  if (topo.non_manifold_edges > 0) return report;
  // Boundary half-edges per loop, and how many loops each vertex is on.
  std::vector<std::vector<BoundaryHalfedge>> edges(topo.boundary_loops.size());
  for (const BoundaryHalfedge& h : topo.boundary) edges[h.loop].push_back(h);
  std::vector<int> loops_of(model.mesh.num_vertices(), 0);
  for (const std::vector<int>& loop : topo.boundary_loops)
    for (int v : loop) ++loops_of[v];
  for (std::size_t l = 0; l < topo.boundary_loops.size(); ++l) {
    const std::vector<int>& loop = topo.boundary_loops[l];
    if (loop.size() < 3 || edges[l].size() != loop.size()) continue;
    int surface = -1;
    bool contact = true;
    for (int v : loop) {
      const VertexConstraint& c = model.constraints[v];
      if (c.kind != VertexKind::OnSurface || loops_of[v] != 1 || (surface >= 0 && c.surface != surface)) {
        contact = false;
        break;
      }
      surface = c.surface;
    }
    if (!contact) continue;
    double length = 0.0;
    Vec3 centroid = Vec3::Zero();
    for (const BoundaryHalfedge& h : edges[l]) {
      length += (model.mesh.point(h.to) - model.mesh.point(h.from)).norm();
      centroid += model.mesh.point(h.from);
    }
    if (!(length < options.max_length_edges * edge_length)) continue;
    centroid /= static_cast<double>(loop.size());
    const Vec3 apex = model.surfaces[surface].closest_point(centroid);
    const int c = model.mesh.num_vertices();
    model.mesh.x.conservativeResize(3 * (c + 1));
    model.mesh.set_point(c, apex);
    model.constraints.push_back(VertexConstraint{});
    // The boundary edge runs from -> to in its face; the closing face takes the opposite
    // direction, as the cone face (apex, to, from) did.
    for (const BoundaryHalfedge& h : edges[l]) model.mesh.faces.push_back({h.to, h.from, c});
    for (int v : loop) model.constraints[v] = VertexConstraint{};
    ++report.closed;
    std::ostringstream os;
    os << "contact line on support " << surface << " vanished (" << loop.size()
       << " vertices, length " << length << "): the film left the support and closed over it";
    report.descriptions.push_back(os.str());
  }
  return report;
}

}  // namespace plateau::engine::remesh
