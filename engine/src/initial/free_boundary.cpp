// Initial films for free boundaries: a cap resting on a support surface, and a disk
// spanning a loop of open polylines and cables. Both reuse the disk builder's sampling,
// Delaunay and harmonic heights (initial/initial.cpp), so their meshes are as good as its disks.
#include "initial/builders.hpp"

#include "initial/sampling.hpp"
#include "plateau/engine/errors.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

namespace plateau::engine::detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string str(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

std::string str(const Vec3& p) { return "(" + str(p.x()) + ", " + str(p.y()) + ", " + str(p.z()) + ")"; }

// ---------------------------------------------------------------------------------------------
// On a support surface.

// Volume of the film as the solver's Assembler measures it: the faces' signed volumes plus the
// cones from `anchor` over the boundary half-edges (from -> to as they run in their faces).
double film_volume(const Eigen::VectorXd& x, const std::vector<Face>& faces,
                   const std::vector<BoundaryHalfedge>& boundary, const Vec3& anchor) {
  double v = 0.0;
  for (const Face& f : faces) {
    const Vec3 a = x.segment<3>(3 * f[0]), b = x.segment<3>(3 * f[1]), c = x.segment<3>(3 * f[2]);
    v += a.dot(b.cross(c));
  }
  for (const BoundaryHalfedge& h : boundary) {
    const Vec3 p = x.segment<3>(3 * h.from), q = x.segment<3>(3 * h.to);
    v += anchor.dot(q.cross(p));
  }
  return v / 6.0;
}

// The flat disk's interior vertices mapped onto the spherical cap of height a over the circle
// (center, radius r, normal n, in-plane frame e1, e2), plus a fixed offset per vertex. The map
// keeps the azimuth; a flat radius t r goes to the polar angle theta (from the top) with
// f(theta) = t f(theta_max), f = sin(theta/2) / sqrt(cos(theta/2)): halfway (in logarithm)
// between the equal-area map (f = sin(theta/2), uniform density, triangles stretched by
// 1 / cos^2(theta/2) toward the rim) and the conformal one (f = tan(theta/2), angles kept,
// triangles 1 / cos^2(theta/2) larger at the top). Over a hemisphere both defects stay below
// 1.41 instead of 2. Boundary vertices (t = 1) land on the circle itself.
struct CapMap {
  Vec3 center, n, e1, e2;
  double r = 1.0;
  std::vector<double> t, cos_phi, sin_phi;  // per vertex, from the flat disk
  Eigen::VectorXd offset;                   // per vertex, 3 each

  void apply(double a, int first, Eigen::VectorXd& x) const {
    const int nv = static_cast<int>(t.size());
    double rc = 0.0, f_max = 0.0;
    if (a > 0.0) {
      rc = (r * r + a * a) / (2.0 * a);
      const double half_max = 0.5 * std::atan2(r, rc - a);
      f_max = std::sin(half_max) / std::sqrt(std::cos(half_max));
    }
    for (int v = first; v < nv; ++v) {
      double radial = t[v] * r, height = 0.0;
      if (a > 0.0) {
        // u = sin(theta / 2) from u^2 / sqrt(1 - u^2) = c^2, c = t f_max, that is
        // u^4 = k (1 - u^2) with k = c^4: u^2 = 2 k / (k + sqrt(k^2 + 4 k)).
        const double c2 = t[v] * t[v] * f_max * f_max, k = c2 * c2;
        const double u2 = k > 0.0 ? 2.0 * k / (k + std::sqrt(k * k + 4.0 * k)) : 0.0;
        radial = 2.0 * rc * std::sqrt(u2 * (1.0 - u2));  // rc sin(theta)
        height = a - 2.0 * rc * u2;                      // rc (cos theta - 1) + a, no cancellation
      }
      const Vec3 p = center + radial * (cos_phi[v] * e1 + sin_phi[v] * e2) + height * n +
                     Vec3(offset.segment<3>(3 * v));
      x.segment<3>(3 * v) = p;
    }
  }
};

// The circle a contact line of `radius` about the support point `foot` is sampled from: in the
// tangent plane at the foot, or on a sphere the circle that plane's circle projects to (its
// points move toward the centre). Checks the radius against a curved support.
Curve contact_sampling_circle(const Surface& surface, const Vec3& foot, double r,
                              const std::string& field) {
  if (surface.kind() == Surface::Kind::Sphere && !(r < surface.radius()))
    throw InvalidInput(field + "/radius", "must be less than the support sphere's radius " +
                                              str(surface.radius()) + ", got " + str(r));
  // Past the cylinder's radius the contact line would wrap more than 45 degrees each way round it.
  if (surface.kind() == Surface::Kind::Cylinder && !(r < surface.radius()))
    throw InvalidInput(field + "/radius", "must be less than the support cylinder's radius " +
                                              str(surface.radius()) + ", got " + str(r));
  const Vec3 n = surface.normal_at(foot);
  if (surface.kind() == Surface::Kind::Sphere) {
    const double big = surface.radius();
    const double q = std::hypot(big, r);
    return Curve::circle(surface.point() + (big * big / q) * n, n, r * big / q);
  }
  return Curve::circle(foot, n, r);
}

// Mean distance of a closed curve's points from its centre: the radius a contact circle paired
// with it starts from.
double mean_radius(const Curve& curve) {
  if (curve.kind() == Curve::Kind::Circle) return curve.radius();
  constexpr int kSamples = 256;
  double sum = 0.0;
  for (int k = 0; k < kSamples; ++k)
    sum += (curve.point_at(static_cast<double>(k) / kSamples) - curve.center()).norm();
  return sum / kSamples;
}

}  // namespace

std::string surface_field(const Problem& problem, int k) {
  return (problem.boundaries.empty() ? "/boundaries/" : "/surface_boundaries/") + std::to_string(k);
}

std::vector<ContactStart> resolve_contact_circles(const Problem& problem) {
  const int count = static_cast<int>(problem.surface_boundaries.size());
  std::vector<ContactStart> out(count);
  for (int k = 0; k < count; ++k) {
    const SurfaceBoundary& sb = problem.surface_boundaries[k];
    Vec3 c = problem.boundaries.empty() ? Vec3::Zero() : problem.boundaries[0].center();
    if (sb.center) {
      if (!sb.center->allFinite()) throw InvalidInput(surface_field(problem, k) + "/center", "must be finite");
      c = *sb.center;
    }
    out[k].center = sb.surface.closest_point(c);
  }
  const Control& control = problem.control;
  const bool volume = control.kind == Control::Kind::Volume && std::isfinite(control.value) && control.value > 0.0;
  const bool pressure = control.kind == Control::Kind::Pressure && std::isfinite(control.value) && control.value > 0.0;
  const std::size_t loops = problem.boundaries.size() + problem.surface_boundaries.size();
  for (int k = 0; k < count; ++k) {
    const SurfaceBoundary& sb = problem.surface_boundaries[k];
    if (sb.radius) {
      const double r = *sb.radius;
      if (!std::isfinite(r) || !(r > 0.0))
        throw InvalidInput(surface_field(problem, k) + "/radius", "must be a finite number > 0");
      out[k].radius = r;
      continue;
    }
    double r = 1.0;
    if (loops == 1) {
      // The hemisphere of the volume, (2/3) pi r^3 = V; or the one of the pressure, p = 2 / r.
      if (volume) r = std::cbrt(3.0 * control.value / (2.0 * kPi));
      else if (pressure) r = 2.0 / control.value;
    } else if (!problem.boundaries.empty()) {
      r = mean_radius(problem.boundaries[0]);
    } else {
      // Two contact lines: the cylinder between them of the volume (pi r^2 d = V) or of the
      // pressure (p = 1 / r), else as wide as they are apart.
      const double d = (out[1 - k].center - out[k].center).norm();
      if (d > 0.0) r = volume ? std::sqrt(control.value / (kPi * d)) : pressure ? 1.0 / control.value : d;
    }
    if (sb.surface.kind() != Surface::Kind::Plane) r = std::min(r, 0.8 * sb.surface.radius());
    out[k].radius = r;
  }
  return out;
}

Model build_surface_film(const Problem& problem) {
  const SurfaceBoundary& sb = problem.surface_boundaries.at(0);
  const Surface& surface = sb.surface;
  const ContactStart start = resolve_contact_circles(problem).at(0);
  const bool by_volume = problem.control.kind == Control::Kind::Volume;
  if (by_volume && !(std::isfinite(problem.control.value) && problem.control.value > 0.0))
    throw InvalidInput("/control/volume", "must be > 0: the film bulges away from the support");

  const Vec3 foot = start.center;
  const Vec3 n = surface.normal_at(foot);
  const Curve circle = contact_sampling_circle(surface, foot, start.radius, surface_field(problem, 0));
  const Vec3 circle_center = circle.center();
  const double circle_radius = circle.radius();

  // The expected cap over the circle: its height a for the volume (cap over the circle's plane,
  // V = pi a (3 r^2 + a^2) / 6; a first guess, refined on the mesh below) or 0.3 r.
  double a0 = 0.3 * circle_radius;
  if (by_volume) {
    // Increasing in a; Newton from above converges (convex).
    const double target = problem.control.value;
    double a = std::max(circle_radius, std::cbrt(6.0 * target / kPi));
    for (int it = 0; it < 100; ++it) {
      const double f = kPi * a * (3.0 * circle_radius * circle_radius + a * a) / 6.0 - target;
      const double df = kPi * (circle_radius * circle_radius + a * a) / 2.0;
      const double step = f / df;
      a -= step;
      if (std::abs(step) <= 1e-15 * a) break;
    }
    a0 = a;
  }
  // Spacing from the area of that cap, pi (r^2 + a^2), over which the map spreads the flat
  // samples.
  const double cap_area = kPi * (circle_radius * circle_radius + a0 * a0);
  const double h = target_edge_length(cap_area, problem.vertices);
  const int nb = boundary_counts({circle.length()}, h, problem.vertices)[0];

  std::mt19937_64 rng(problem.seed);
  LoopSamples loop;
  const double phase = uniform01(rng);
  for (int k = 0; k < nb; ++k) {
    loop.param.push_back((k + phase) / nb);
    loop.points.push_back(circle.point_at(loop.param.back()));
  }
  // The flat disk over the circle, its interior as many samples as the cap should have.
  std::vector<double> uv;
  Mesh mesh = disk_over_loop(circle, loop, problem.vertices, problem.sampling, rng, &uv);
  if (vector_area(mesh).dot(n) < 0.0) flip_all(mesh);
  const int nv = mesh.num_vertices();

  CapMap map;
  map.center = circle_center;
  map.n = n;
  map.e1 = n.unitOrthogonal();
  map.e2 = n.cross(map.e1);
  map.r = circle_radius;
  map.t.resize(nv);
  map.cos_phi.resize(nv);
  map.sin_phi.resize(nv);
  for (int v = 0; v < nv; ++v) {
    const Vec3 d = mesh.point(v) - circle_center;
    const double x = d.dot(map.e1), y = d.dot(map.e2);
    const double rho = std::hypot(x, y);
    map.t[v] = v < nb ? 1.0 : std::min(1.0, rho / circle_radius);
    map.cos_phi[v] = rho > 0.0 ? x / rho : 1.0;
    map.sin_phi[v] = rho > 0.0 ? y / rho : 0.0;
  }
  // The contact line on the support, and its offset from the circle carried into the film
  // harmonically (zero for a plane and a sphere, whose contact lines are the circle itself).
  Mesh offset;
  offset.x = Eigen::VectorXd::Zero(3 * nv);
  offset.faces = mesh.faces;
  double max_offset = 0.0;
  for (int v = 0; v < nb; ++v) {
    const Vec3 p = surface.closest_point(loop.points[v]);
    mesh.set_point(v, p);
    offset.set_point(v, p - loop.points[v]);
    max_offset = std::max(max_offset, (p - loop.points[v]).norm());
  }
  if (max_offset > 1e-12 * circle_radius) {
    for (int v = nb; v < nv; ++v) offset.set_point(v, Vec3::Zero());
    harmonic_extension(offset, uv, nb);
  }
  map.offset = std::move(offset.x);

  Model model;
  model.mesh = std::move(mesh);
  model.constraints.assign(nv, VertexConstraint{});
  for (int v = 0; v < nb; ++v) {
    model.constraints[v].kind = VertexKind::OnSurface;
    model.constraints[v].surface = 0;
  }
  model.surfaces = {surface};

  if (!by_volume) {
    map.apply(a0, nb, model.mesh.x);
    return model;
  }
  // The cap height at which the mesh holds the target volume as the solver measures it.
  const Topology topo = build_topology(model.mesh);
  const Vec3 anchor = model.loop_anchor(topo.boundary_loops.at(0));
  const double target = problem.control.value;
  Eigen::VectorXd& x = model.mesh.x;
  const auto excess = [&](double a) {
    map.apply(a, nb, x);
    return film_volume(x, model.mesh.faces, topo.boundary, anchor) - target;
  };
  double lo = 0.0, flo = excess(0.0);
  if (flo >= 0.0)
    throw InvalidInput("/control/volume", "must exceed " + str(flo + target) +
                                              ", the volume of the flat film over this contact line");
  double hi = a0, fhi = excess(hi);
  for (int it = 0; fhi <= 0.0; ++it) {
    if (it > 200) throw NumericalFailure("on_surface film: no cap height reaches the volume");
    lo = hi;
    flo = fhi;
    hi *= 2.0;
    fhi = excess(hi);
  }
  // Illinois regula falsi: superlinear, and it keeps the bracket.
  int side = 0;
  double a = hi;
  for (int it = 0; it < 200; ++it) {
    a = (lo * fhi - hi * flo) / (fhi - flo);
    if (!(a > lo && a < hi)) a = 0.5 * (lo + hi);
    const double fa = excess(a);
    if (std::abs(fa) <= 1e-14 * target || hi - lo <= 1e-15 * hi) break;
    if ((fa > 0.0) == (fhi > 0.0)) {
      hi = a;
      fhi = fa;
      if (side == -1) flo *= 0.5;
      side = -1;
    } else {
      lo = a;
      flo = fa;
      if (side == 1) fhi *= 0.5;
      side = 1;
    }
  }
  map.apply(a, nb, x);
  return model;
}

Model build_contact_tube(const Problem& problem) {
  const std::vector<ContactStart> starts = resolve_contact_circles(problem);
  std::vector<TubeLoop> loops;
  std::vector<std::string> fields;
  for (std::size_t c = 0; c < problem.boundaries.size(); ++c) {
    VertexConstraint vc;
    vc.kind = problem.boundary_mode == BoundaryMode::Pin ? VertexKind::Pinned : VertexKind::OnCurve;
    vc.curve = static_cast<int>(c);
    loops.push_back({problem.boundaries[c], nullptr, vc});
    fields.push_back("/boundaries/" + std::to_string(c));
  }
  for (std::size_t k = 0; k < problem.surface_boundaries.size(); ++k) {
    const Surface& surface = problem.surface_boundaries[k].surface;
    const std::string field = surface_field(problem, static_cast<int>(k));
    VertexConstraint vc;
    vc.kind = VertexKind::OnSurface;
    vc.surface = static_cast<int>(k);
    loops.push_back({contact_sampling_circle(surface, starts[k].center, starts[k].radius, field),
                     &surface, vc});
    fields.push_back(field);
  }
  if (loops.size() != 2) throw InvalidInput("/boundaries", "a tube spans exactly two loops");
  {
    const Curve& a = loops[0].curve;
    const Curve& b = loops[1].curve;
    const double scale = std::max(a.length(), b.length());
    if ((a.center() - b.center()).norm() <= 1e-9 * scale && std::abs(a.length() - b.length()) <= 1e-9 * scale)
      throw InvalidInput("/boundaries", "the two loops coincide: a tube needs two loops apart");
  }
  // A film rests on the side of its support that the normal points to: the other loop must lie
  // there (plates facing each other, a ring above the table).
  for (int i = 0; i < 2; ++i) {
    if (!loops[i].surface) continue;
    const Curve& other = loops[1 - i].curve;
    if (!(loops[i].surface->signed_distance(other.center()) > 0.0))
      throw InvalidInput(fields[i] + "/surface",
                         "the film rests on the side the support's normal points to, and the "
                         "other loop (centre " + str(other.center()) + ") is not on that side");
  }
  std::mt19937_64 rng(problem.seed);
  Model model = tube_between(loops[0], loops[1], problem, rng);
  model.curves = problem.boundaries;
  for (const SurfaceBoundary& sb : problem.surface_boundaries) model.surfaces.push_back(sb.surface);
  return model;
}

// ---------------------------------------------------------------------------------------------
// A loop of open polylines and cables.

namespace {

// One piece of the loop in traversal order.
struct Piece {
  bool cable = false;
  int index = 0;          // into problem.boundaries or problem.cables
  bool reversed = false;  // traversed from its last point (or `to`) to its first
  Vec3 start, end;        // in traversal order
};

std::string piece_field(bool cable, int index) {
  return (cable ? "/cables/" : "/boundaries/") + std::to_string(index);
}

// The end a piece is left by in traversal, as a field.
std::string end_field(const Piece& p) {
  if (!p.cable) return piece_field(false, p.index) + "/points";
  return piece_field(true, p.index) + (p.reversed ? "/from" : "/to");
}

// Half the central angle alpha of a circular arc of length L over chord c < L:
// sin(alpha) / alpha = c / L, alpha in (0, pi).
double arc_half_angle(double chord, double length) {
  const double ratio = chord / length;
  double lo = 0.0, hi = kPi;
  // sin(a)/a is decreasing on (0, pi): bisect to the last bit (60 halvings of pi).
  for (int it = 0; it < 200 && hi - lo > 1e-16; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (std::sin(mid) / mid > ratio) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

// Points of the arc of half angle alpha from a to b bulging toward the unit in-plane side w
// (orthogonal to b - a), m segments of equal length, both ends exactly a and b.
std::vector<Vec3> arc_points(const Vec3& a, const Vec3& b, const Vec3& w, double alpha, int m) {
  const double chord = (b - a).norm();
  const Vec3 d = (b - a) / chord;
  const double radius = 0.5 * chord / std::sin(alpha);
  const Vec3 center = 0.5 * (a + b) - radius * std::cos(alpha) * w;
  std::vector<Vec3> out(m + 1);
  out[0] = a;
  out[m] = b;
  for (int j = 1; j < m; ++j) {
    const double beta = -alpha + 2.0 * alpha * j / m;
    out[j] = center + radius * (std::sin(beta) * d + std::cos(beta) * w);
  }
  return out;
}

// Points along the sub-polyline pts[i0 .. i1] (i0 < i1) at m equal arc-length steps, both ends
// exactly pts[i0] and pts[i1].
std::vector<Vec3> stretch_points(const std::vector<Vec3>& pts, int i0, int i1, int m) {
  std::vector<double> cum(1, 0.0);
  for (int i = i0; i < i1; ++i) cum.push_back(cum.back() + (pts[i + 1] - pts[i]).norm());
  std::vector<Vec3> out(m + 1);
  out[0] = pts[i0];
  out[m] = pts[i1];
  int seg = 0;
  for (int j = 1; j < m; ++j) {
    const double s = cum.back() * j / m;
    while (seg + 1 < static_cast<int>(cum.size()) - 1 && cum[seg + 1] < s) ++seg;
    const double w = (s - cum[seg]) / (cum[seg + 1] - cum[seg]);
    out[j] = (1.0 - w) * pts[i0 + seg] + w * pts[i0 + seg + 1];
  }
  return out;
}

// Segments (p[i], p[i + 1]) of a closed planar polygon that cross (share a point without being
// neighbours), found through a grid of cells of size `cell`: the first such pair, or {-1, -1}.
std::pair<int, int> first_crossing(const std::vector<double>& p, double cell) {
  const int n = static_cast<int>(p.size() / 2);
  double x0 = p[0], y0 = p[1], x1 = p[0], y1 = p[1];
  for (int i = 0; i < n; ++i) {
    x0 = std::min(x0, p[2 * i]);
    x1 = std::max(x1, p[2 * i]);
    y0 = std::min(y0, p[2 * i + 1]);
    y1 = std::max(y1, p[2 * i + 1]);
  }
  cell = std::max({cell, (x1 - x0) / 4096.0, (y1 - y0) / 4096.0, 1e-300});
  std::unordered_map<std::int64_t, std::vector<int>> grid;
  const auto cell_of = [&](double x, double y) {
    return std::make_pair(static_cast<std::int64_t>(std::floor((x - x0) / cell)),
                          static_cast<std::int64_t>(std::floor((y - y0) / cell)));
  };
  const auto orient = [&](int a, int b, int c) {
    return (p[2 * b] - p[2 * a]) * (p[2 * c + 1] - p[2 * a + 1]) -
           (p[2 * b + 1] - p[2 * a + 1]) * (p[2 * c] - p[2 * a]);
  };
  const auto on_segment = [&](int a, int b, int c) {  // c collinear with a, b: within its box
    return std::min(p[2 * a], p[2 * b]) <= p[2 * c] && p[2 * c] <= std::max(p[2 * a], p[2 * b]) &&
           std::min(p[2 * a + 1], p[2 * b + 1]) <= p[2 * c + 1] &&
           p[2 * c + 1] <= std::max(p[2 * a + 1], p[2 * b + 1]);
  };
  const auto cross = [&](int i, int j) {
    const int a = i, b = (i + 1) % n, c = j, d = (j + 1) % n;
    const double o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
    if (((o1 > 0 && o2 < 0) || (o1 < 0 && o2 > 0)) && ((o3 > 0 && o4 < 0) || (o3 < 0 && o4 > 0))) return true;
    return (o1 == 0 && on_segment(a, b, c)) || (o2 == 0 && on_segment(a, b, d)) ||
           (o3 == 0 && on_segment(c, d, a)) || (o4 == 0 && on_segment(c, d, b));
  };
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    const auto [cx0, cy0] = cell_of(std::min(p[2 * i], p[2 * j]), std::min(p[2 * i + 1], p[2 * j + 1]));
    const auto [cx1, cy1] = cell_of(std::max(p[2 * i], p[2 * j]), std::max(p[2 * i + 1], p[2 * j + 1]));
    for (std::int64_t cx = cx0; cx <= cx1; ++cx) {
      for (std::int64_t cy = cy0; cy <= cy1; ++cy) {
        std::vector<int>& bucket = grid[cx * 1000003 + cy];
        for (int k : bucket) {
          const bool neighbours = k == (i + 1) % n || i == (k + 1) % n;
          if (!neighbours && cross(k, i)) return {k, i};
        }
        bucket.push_back(i);
      }
    }
  }
  return {-1, -1};
}

}  // namespace

Model build_cable_film(const Problem& problem) {
  const int np = static_cast<int>(problem.boundaries.size());
  const int nc = static_cast<int>(problem.cables.size());
  if (np == 0) throw InvalidInput("/boundaries", "cables need at least one open polyline to close their loop");
  for (int k = 0; k < np; ++k) {
    const Curve& c = problem.boundaries[k];
    if (c.kind() != Curve::Kind::Polyline || c.closed())
      throw InvalidInput(piece_field(false, k), "must be an open polyline: a loop with cables is a chain of open "
                                               "polylines and cables, end to end");
  }
  for (int k = 0; k < nc; ++k) {
    const CableSpec& c = problem.cables[k];
    const std::string f = piece_field(true, k);
    if (!c.from.allFinite()) throw InvalidInput(f + "/from", "must be finite");
    if (!c.to.allFinite()) throw InvalidInput(f + "/to", "must be finite");
    const double chord = (c.to - c.from).norm();
    if (!(chord > 0.0)) throw InvalidInput(f + "/to", "must differ from /from");
    if (!std::isfinite(c.length) || !(c.length > chord))
      throw InvalidInput(f + "/length", "must exceed the distance between its ends, " + str(chord) + ", got " +
                                            str(c.length));
  }

  // Chain the pieces end to end, from /boundaries/0 in its own direction.
  Vec3 lo = problem.boundaries[0].points()[0], hi = lo;
  for (const Curve& c : problem.boundaries)
    for (const Vec3& p : c.points()) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  for (const CableSpec& c : problem.cables) {
    lo = lo.cwiseMin(c.from).cwiseMin(c.to);
    hi = hi.cwiseMax(c.from).cwiseMax(c.to);
  }
  const double size = (hi - lo).norm();
  const double tol = 1e-9 * size;
  const auto ends = [&](bool cable, int k) {
    if (cable) return std::make_pair(problem.cables[k].from, problem.cables[k].to);
    return std::make_pair(problem.boundaries[k].points().front(), problem.boundaries[k].points().back());
  };
  std::vector<char> used_poly(np, 0), used_cable(nc, 0);
  std::vector<Piece> chain;
  chain.push_back({false, 0, false, ends(false, 0).first, ends(false, 0).second});
  used_poly[0] = 1;
  for (;;) {
    const Vec3 at = chain.back().end;
    std::vector<Piece> next;
    for (int pass = 0; pass < 2; ++pass) {
      const bool cable = pass == 1;
      const int count = cable ? nc : np;
      for (int k = 0; k < count; ++k) {
        if ((cable ? used_cable[k] : used_poly[k])) continue;
        const auto [a, b] = ends(cable, k);
        if ((a - at).norm() <= tol) next.push_back({cable, k, false, a, b});
        else if ((b - at).norm() <= tol) next.push_back({cable, k, true, b, a});
      }
    }
    const bool closes = (at - chain.front().start).norm() <= tol;
    if (next.empty()) {
      if (closes) break;
      throw InvalidInput(end_field(chain.back()), "ends at " + str(at) + ", where no other piece of the loop "
                                                  "starts or ends: the polylines and cables must close one loop");
    }
    if (next.size() > 1 || closes)
      throw InvalidInput(piece_field(next.back().cable, next.back().index),
                         "meets the loop at " + str(at) + ", where it already continues: the polylines and "
                         "cables must form exactly one loop, end to end");
    chain.push_back(next[0]);
    (next[0].cable ? used_cable : used_poly)[next[0].index] = 1;
  }
  for (int k = 0; k < np; ++k)
    if (!used_poly[k]) throw InvalidInput(piece_field(false, k), "is not part of the loop through /boundaries/0: "
                                                                "the polylines and cables must form exactly one loop");
  for (int k = 0; k < nc; ++k)
    if (!used_cable[k]) throw InvalidInput(piece_field(true, k), "is not part of the loop through /boundaries/0: "
                                                               "the polylines and cables must form exactly one loop");
  // A cable's ends sit exactly where the polylines it joins end.
  const int pieces = static_cast<int>(chain.size());
  for (int i = 0; i < pieces; ++i) {
    Piece& p = chain[i];
    const Piece& prev = chain[(i + pieces - 1) % pieces];
    const Piece& next = chain[(i + 1) % pieces];
    if (!p.cable) continue;
    if (!prev.cable) p.start = prev.end;
    if (!next.cable) p.end = next.start;
  }

  // The plane of the loop: best fit to the fixed pieces' points.
  std::vector<Vec3> fixed_points;
  for (const Curve& c : problem.boundaries) fixed_points.insert(fixed_points.end(), c.points().begin(), c.points().end());
  Vec3 centroid = Vec3::Zero();
  for (const Vec3& p : fixed_points) centroid += p;
  centroid /= static_cast<double>(fixed_points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const Vec3& p : fixed_points) cov += (p - centroid) * (p - centroid).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Vec3 normal = eig.eigenvectors().col(0);
  if (!(eig.eigenvalues()[1] > 1e-18 * size * size * fixed_points.size())) {
    // The fixed points lie on a line: any plane through it; the one closest to horizontal.
    const Vec3 line = eig.eigenvectors().col(2);
    Vec3 z = Vec3::UnitZ() - Vec3::UnitZ().dot(line) * line;
    normal = z.norm() > 1e-6 ? Vec3(z.normalized()) : line.unitOrthogonal();
  }
  // Orient the plane so the loop with straight cables runs counter-clockwise about it.
  {
    Vec3 area = Vec3::Zero();
    std::vector<Vec3> poly;
    for (const Piece& p : chain) {
      if (p.cable) {
        poly.push_back(p.start);
        continue;
      }
      std::vector<Vec3> pts = problem.boundaries[p.index].points();
      if (p.reversed) std::reverse(pts.begin(), pts.end());
      poly.insert(poly.end(), pts.begin(), pts.end() - 1);
    }
    for (std::size_t i = 0; i < poly.size(); ++i)
      area += (poly[i] - centroid).cross(poly[(i + 1) % poly.size()] - centroid);
    if (area.dot(normal) < 0.0) normal = -normal;
  }

  // Each cable's arc: half angle, and its side, toward the inside (left of the direction of
  // travel about the normal) unless that crosses the frame.
  std::vector<double> alpha(pieces, 0.0);
  std::vector<Vec3> side(pieces, Vec3::Zero());
  for (int i = 0; i < pieces; ++i) {
    const Piece& p = chain[i];
    if (!p.cable) continue;
    const double len = problem.cables[p.index].length;
    alpha[i] = arc_half_angle((p.end - p.start).norm(), len);
    const Vec3 d = (p.end - p.start).normalized();
    Vec3 w = normal.cross(d);
    if (!(w.norm() > 1e-9)) w = d.unitOrthogonal();  // a chord along the normal
    side[i] = w.normalized();
  }

  // Stretches: each polyline cut at its feature corners (ends included), each cable whole.
  struct Stretch {
    int piece;
    int i0 = 0, i1 = 0;  // polyline point range (in the polyline's own order)
    double length;
  };
  std::vector<Stretch> stretches;
  for (int i = 0; i < pieces; ++i) {
    const Piece& p = chain[i];
    if (p.cable) {
      stretches.push_back({i, 0, 0, problem.cables[p.index].length});
      continue;
    }
    const Curve& c = problem.boundaries[p.index];
    std::vector<int> cuts = c.feature_corners();
    std::vector<Stretch> own;
    for (std::size_t k = 0; k + 1 < cuts.size(); ++k) {
      double len = 0.0;
      for (int j = cuts[k]; j < cuts[k + 1]; ++j) len += (c.points()[j + 1] - c.points()[j]).norm();
      own.push_back({i, cuts[k], cuts[k + 1], len});
    }
    if (p.reversed) std::reverse(own.begin(), own.end());
    stretches.insert(stretches.end(), own.begin(), own.end());
  }
  double loop_length = 0.0;
  for (const Stretch& s : stretches) loop_length += s.length;

  // Stretch k sampled with `count` segments, both ends included, in loop order.
  const auto stretch_samples = [&](std::size_t k, int count) {
    const Stretch& s = stretches[k];
    const Piece& p = chain[s.piece];
    if (p.cable) return arc_points(p.start, p.end, side[s.piece], alpha[s.piece], count);
    std::vector<Vec3> seg = stretch_points(problem.boundaries[p.index].points(), s.i0, s.i1, count);
    if (p.reversed) std::reverse(seg.begin(), seg.end());
    return seg;
  };
  // The loop's spacing from its area (arcs drawn finely) as build_disk does from the cone area.
  const auto loop_points = [&](const std::vector<int>& counts) {
    std::vector<Vec3> pts;
    for (std::size_t k = 0; k < stretches.size(); ++k) {
      const std::vector<Vec3> seg = stretch_samples(k, counts[k]);
      pts.insert(pts.end(), seg.begin(), seg.end() - 1);
    }
    return pts;
  };
  const auto planar = [&](const std::vector<Vec3>& pts) {
    const Vec3 e1 = normal.unitOrthogonal(), e2 = normal.cross(e1);
    std::vector<double> uv;
    for (const Vec3& q : pts) uv.insert(uv.end(), {(q - centroid).dot(e1), (q - centroid).dot(e2)});
    return uv;
  };
  // Which stretch each loop segment belongs to, for the crossing report.
  const auto segment_stretch = [&](const std::vector<int>& counts) {
    std::vector<int> of;
    for (std::size_t k = 0; k < counts.size(); ++k) of.insert(of.end(), counts[k], static_cast<int>(k));
    return of;
  };
  std::vector<int> counts(stretches.size());
  const double coarse_spacing = loop_length / 1024.0;
  for (std::size_t k = 0; k < stretches.size(); ++k)
    counts[k] = std::max(chain[stretches[k].piece].cable ? 8 : 1,
                         static_cast<int>(std::ceil(stretches[k].length / coarse_spacing)));
  // Flip a cable outward when its inward arc crosses the frame; once per cable.
  std::vector<char> flipped(pieces, 0);
  for (;;) {
    const std::vector<Vec3> pts = loop_points(counts);
    const auto [s1, s2] = first_crossing(planar(pts), coarse_spacing);
    if (s1 < 0) break;
    const std::vector<int> of = segment_stretch(counts);
    int culprit = -1;
    for (int s : {of[s1], of[s2]}) {
      const int piece = stretches[s].piece;
      if (chain[piece].cable && !flipped[piece]) {
        culprit = piece;
        break;
      }
    }
    if (culprit < 0) {
      const int piece = stretches[chain[stretches[of[s1]].piece].cable ? of[s1] : of[s2]].piece;
      const Piece& p = chain[piece];
      throw InvalidInput(p.cable ? piece_field(true, p.index) + "/length" : piece_field(false, p.index),
                         "the loop crosses itself (the cables' arcs cross the frame bulging either way)");
    }
    flipped[culprit] = 1;
    side[culprit] = -side[culprit];
  }
  double area = 0.0;
  {
    const std::vector<double> uv = planar(loop_points(counts));
    const int m = static_cast<int>(uv.size() / 2);
    for (int k = 0; k < m; ++k) {
      const int j = (k + 1) % m;
      area += 0.5 * (uv[2 * k] * uv[2 * j + 1] - uv[2 * j] * uv[2 * k + 1]);
    }
    area = std::max(std::abs(area), 1e-3 * loop_length * loop_length);
  }
  const double h = target_edge_length(area, problem.vertices);
  // As boundary_counts: about length / h each, at least kMinBoundary in all, at most half of the
  // vertex budget (every stretch keeps one segment).
  int total = 0;
  for (std::size_t k = 0; k < stretches.size(); ++k) {
    counts[k] = std::max(1, static_cast<int>(std::lround(stretches[k].length / h)));
    total += counts[k];
  }
  if (total < kMinBoundary || total > problem.vertices / 2) {
    const double goal = total < kMinBoundary ? kMinBoundary : problem.vertices / 2;
    const double scale = goal / total;
    total = 0;
    for (int& c : counts) {
      c = std::max(1, static_cast<int>(std::lround(c * scale)));
      total += c;
    }
    // Rounding can leave a few short of kMinBoundary: add them to the longest stretch.
    if (total < kMinBoundary) {
      std::size_t longest = 0;
      for (std::size_t k = 1; k < stretches.size(); ++k)
        if (stretches[k].length / counts[k] > stretches[longest].length / counts[longest]) longest = k;
      counts[longest] += kMinBoundary - total;
      total = kMinBoundary;
    }
  }
  if (static_cast<int>(stretches.size()) > problem.vertices / 2)
    throw InvalidInput("/vertices", "too few for a loop of " + std::to_string(stretches.size()) +
                                        " corner-to-corner stretches; got " + std::to_string(problem.vertices));

  // The boundary samples and their constraints.
  LoopSamples loop;
  std::vector<VertexConstraint> boundary;
  const auto end_constraint = [&](int piece_a, int piece_b) {
    // A point where two pieces meet: pinned, on the polyline when one of them is one.
    VertexConstraint c;
    c.kind = VertexKind::Pinned;
    if (!chain[piece_a].cable) c.curve = chain[piece_a].index;
    else if (!chain[piece_b].cable) c.curve = chain[piece_b].index;
    return c;
  };
  for (std::size_t k = 0; k < stretches.size(); ++k) {
    const Stretch& s = stretches[k];
    const Piece& p = chain[s.piece];
    const std::vector<Vec3> seg = stretch_samples(k, counts[k]);
    const bool piece_start = k == 0 || stretches[k - 1].piece != s.piece;
    for (int j = 0; j + 1 < static_cast<int>(seg.size()); ++j) {
      loop.points.push_back(seg[j]);
      VertexConstraint c;
      if (j == 0 && piece_start) {
        c = end_constraint((s.piece + pieces - 1) % pieces, s.piece);
      } else if (p.cable) {
        c.kind = VertexKind::Cable;
        c.cable = p.index;
      } else {
        c.kind = problem.boundary_mode == BoundaryMode::Pin ? VertexKind::Pinned : VertexKind::OnCurve;
        c.curve = p.index;
      }
      boundary.push_back(c);
    }
  }
  const int nb = static_cast<int>(loop.points.size());
  const Curve loop_curve = Curve::polyline(loop.points, true);
  {
    double run = 0.0;
    for (int v = 0; v < nb; ++v) {
      loop.param.push_back(run / loop_curve.length());
      run += (loop.points[(v + 1) % nb] - loop.points[v]).norm();
    }
  }

  std::mt19937_64 rng(problem.seed);
  Model model;
  model.mesh = disk_over_loop(loop_curve, loop, problem.vertices, problem.sampling, rng);
  // The faces' vector area equals the loop's: orient them along the loop's normal.
  if (vector_area(model.mesh).dot(loop_curve.normal()) < 0.0) flip_all(model.mesh);
  model.constraints.assign(model.mesh.num_vertices(), VertexConstraint{});
  std::copy(boundary.begin(), boundary.end(), model.constraints.begin());
  model.curves = problem.boundaries;
  for (const CableSpec& c : problem.cables) model.cables.push_back({c.from, c.to, c.length});
  return model;
}

}  // namespace plateau::engine::detail
