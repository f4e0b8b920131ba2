#include "plateau/engine/forces.hpp"

#include "energy/constraints.hpp"
#include "energy/objective.hpp"
#include "plateau/engine/errors.hpp"

#include <cmath>

namespace plateau::engine {
namespace {

void add(Wrench& w, const Vec3& at, const Vec3& f) {
  w.force += f;
  w.moment += at.cross(f);
}

Wrench scaled(const Wrench& w, double force_scale, double moment_scale) {
  return {w.force * force_scale, w.moment * moment_scale};
}

}  // namespace

ForcesResult measure_forces(const Model& model, double pressure,
                            const std::vector<double>& body_pressures,
                            const std::vector<double>& cable_tensions,
                            const std::optional<Units>& units) {
  const Mesh& mesh = model.mesh;
  const int n = mesh.num_vertices();
  ForcesResult r;
  r.physical = units.has_value();
  r.tension = units ? units->tension : 1.0;
  r.metres_per_unit = units ? units->metres() : 1.0;
  if (!(r.tension > 0.0) || !std::isfinite(r.tension)) throw InvalidInput("units/tension", "must be positive");
  const double fs = r.tension * r.metres_per_unit;                        // N per model force
  const double ms = r.tension * r.metres_per_unit * r.metres_per_unit;  // N m per model moment
  r.pressure_pa = pressure * r.tension / r.metres_per_unit;

  energy::Assembler assembler(model);
  Eigen::VectorXd ga(3 * n);
  assembler.evaluate(mesh.x, {nullptr, nullptr, &ga, false});

  std::vector<Wrench> curves(model.curves.size()), cables(model.cables.size());
  std::vector<SupportForce> surfaces(model.surfaces.size());
  const Topology topo = build_topology(mesh);
  std::vector<char> on_boundary(n, 0);
  for (const BoundaryHalfedge& h : topo.boundary) on_boundary[h.from] = on_boundary[h.to] = 1;
  for (int v = 0; v < n; ++v) {
    const VertexConstraint& c = model.constraints[v];
    const Vec3 f = -ga.segment<3>(3 * v);  // the film's pull on the vertex, per unit tension
    const Vec3 x = mesh.point(v);
    if (c.kind == VertexKind::Cable && c.cable >= 0) {
      add(cables[c.cable], x, f);
    } else if (c.kind == VertexKind::OnSurface && c.surface >= 0) {
      add(surfaces[c.surface].pull, x, f);
    } else if ((c.kind == VertexKind::OnCurve || c.kind == VertexKind::Pinned) && c.curve >= 0) {
      add(curves[c.curve], x, f);
    }
  }

  // The gas on each support, by virtual work: p times the change of the enclosed volume when the
  // support moves rigidly with its contact vertices and the anchor of the cone that closes the
  // volume on it (Model::loop_anchor), F = p (sum_contact dVol/dx_v + dVol/dg). This is the
  // discrete counterpart of p times the oriented area of the patch inside the contact line, and
  // it makes pull + load the (CVT-limited) residual of the discrete balance.
  if (model.is_cluster()) {
    const energy::BodyVolumes bodies(model);
    Eigen::VectorXd values;
    Eigen::MatrixXd grads;
    bodies.evaluate(mesh.x, values, &grads);
    for (int b = 0; b < bodies.count() && b < static_cast<int>(body_pressures.size()); ++b) {
      const double pb = body_pressures[b];
      int support = -1;
      for (const energy::BodyVolumes::OpenEdge& e : bodies.open_edges()) {
        if (e.body != b) continue;
        const VertexConstraint& ca = model.constraints[e.a];
        if (ca.kind != VertexKind::OnSurface || ca.surface < 0) continue;
        support = ca.surface;
        // d/dg of count * g . (b x a) / 6.
        const Vec3 dg = e.count * mesh.point(e.b).cross(mesh.point(e.a)) / 6.0;
        add(surfaces[ca.surface].pressure, bodies.anchor(b), pb * dg);
      }
      if (support < 0) continue;
      for (int v = 0; v < n; ++v) {
        const VertexConstraint& c = model.constraints[v];
        if (c.kind != VertexKind::OnSurface || c.surface != support) continue;
        add(surfaces[support].pressure, mesh.point(v), pb * Vec3(grads.col(b).segment<3>(3 * v)));
      }
    }
  } else {
    Eigen::VectorXd gv(3 * n);
    assembler.evaluate(mesh.x, {nullptr, &gv, nullptr, false});
    for (std::size_t l = 0; l < topo.boundary_loops.size(); ++l) {
      const std::vector<int>& loop = topo.boundary_loops[l];
      if (loop.empty()) continue;
      const VertexConstraint& c0 = model.constraints[loop[0]];
      if (c0.kind != VertexKind::OnSurface || c0.surface < 0) continue;
      const Vec3 g = model.loop_anchor(loop);
      Vec3 dg = Vec3::Zero();
      for (const BoundaryHalfedge& h : topo.boundary)
        if (h.loop == static_cast<int>(l)) dg += mesh.point(h.to).cross(mesh.point(h.from)) / 6.0;
      add(surfaces[c0.surface].pressure, g, pressure * dg);
      for (int v : loop)
        if (model.constraints[v].kind == VertexKind::OnSurface)
          add(surfaces[c0.surface].pressure, mesh.point(v), pressure * Vec3(gv.segment<3>(3 * v)));
    }
  }

  for (const Wrench& w : curves) r.curves.push_back(scaled(w, fs, ms));
  for (const Wrench& w : cables) r.cables.push_back(scaled(w, fs, ms));
  for (std::size_t c = 0; c < model.cables.size(); ++c)
    r.cable_tensions.push_back(c < cable_tensions.size() ? cable_tensions[c] * fs : 0.0);
  for (std::size_t s = 0; s < surfaces.size(); ++s) {
    SupportForce sf;
    sf.pull = scaled(surfaces[s].pull, fs, ms);
    sf.pressure = scaled(surfaces[s].pressure, fs, ms);
    sf.total = {sf.pull.force + sf.pressure.force, sf.pull.moment + sf.pressure.moment};
    // The support's normal where the film meets it (the nearest point to its contact vertices).
    Vec3 centre = Vec3::Zero();
    int count = 0;
    for (int v = 0; v < n; ++v)
      if (model.constraints[v].kind == VertexKind::OnSurface && model.constraints[v].surface == static_cast<int>(s)) {
        centre += mesh.point(v);
        ++count;
      }
    if (count > 0) {
      const Vec3 normal = model.surfaces[s].normal_at(model.surfaces[s].closest_point(centre / count));
      sf.normal = sf.total.force.dot(normal);
      sf.tangential = (sf.total.force - sf.normal * normal).norm();
    }
    r.surfaces.push_back(sf);
  }
  return r;
}

}  // namespace plateau::engine
