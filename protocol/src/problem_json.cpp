// The problem file format: strict parsing with JSON-pointer errors, and its inverse.
#include "plateau/protocol/problem_json.hpp"

#include "boundary_overlap.hpp"
#include "json_read.hpp"

#include "plateau/engine/io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <optional>
#include <sstream>
#include <utility>
#include <vector>

namespace plateau::protocol {
namespace {

using json = nlohmann::json;
using engine::Vec3;
using detail::check_fields;
using detail::child;
using detail::fail;
using detail::is_finite_number;
using detail::read_bool;
using detail::read_bounded;
using detail::read_enum;
using detail::read_finite;
using detail::read_int;
using detail::read_length;
using detail::read_positive;
using detail::read_seed;
using detail::read_vec3;
using detail::require_member;
using detail::require_object;

// Rescaled before normalising so that tiny but non-zero normals (1e-200) survive.
Vec3 read_normal(const json& value, const std::string& ptr) {
  const Vec3 n = read_vec3(value, ptr);
  const double scale = n.cwiseAbs().maxCoeff();
  if (!(scale > 0.0)) fail(ptr, "expected a non-zero array of 3 finite numbers");
  return (n / scale).normalized();
}

engine::Curve read_circle(const json& b, const std::string& ptr) {
  check_fields(b, ptr, {"type", "center", "normal", "radius"});
  const Vec3 center = read_vec3(require_member(b, ptr, "center", "an array of 3 finite numbers"),
                                child(ptr, "center"));
  const Vec3 normal =
      read_normal(require_member(b, ptr, "normal", "a non-zero array of 3 finite numbers"),
                  child(ptr, "normal"));
  const double radius =
      read_length(require_member(b, ptr, "radius", "a positive number"), child(ptr, "radius"));
  return engine::Curve::circle(center, normal, radius);
}

engine::Curve read_polyline(const json& b, const std::string& ptr) {
  check_fields(b, ptr, {"type", "points", "closed"});
  const bool closed = b.contains("closed") ? read_bool(b["closed"], child(ptr, "closed")) : true;
  const int min_points = closed ? kMinPolylinePoints : kMinOpenPolylinePoints;
  const std::string points_ptr = child(ptr, "points");
  const json& points = require_member(b, ptr, "points", "an array of points");
  if (!points.is_array() || points.size() < static_cast<std::size_t>(min_points) ||
      points.size() > static_cast<std::size_t>(kMaxPolylinePoints)) {
    fail(points_ptr, "expected an array of " + std::to_string(min_points) + " to " +
                         std::to_string(kMaxPolylinePoints) + " points" +
                         (closed ? "" : " (an open polyline)"));
  }
  std::vector<Vec3> p;
  p.reserve(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    p.push_back(read_vec3(points[i], child(points_ptr, i)));
    if (i > 0 && p[i] == p[i - 1]) {
      fail(child(points_ptr, i),
           "equal to the previous point; expected consecutive points to "
           "differ");
    }
  }
  if (!closed) {
    if (p.back() == p.front()) {
      fail(child(points_ptr, p.size() - 1),
           "equal to the first point; an open polyline's two ends must differ");
    }
    // Curve::polyline names its argument ("closed", "points") without a pointer.
    try {
      return engine::Curve::polyline(std::move(p), false);
    } catch (const engine::InvalidInput& e) {
      const std::string what = e.what();
      const std::string prefix = e.field() + ": ";
      fail(e.field().empty() ? ptr : child(ptr, e.field()),
           what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what);
    }
  }
  if (p.back() == p.front()) {
    fail(child(points_ptr, p.size() - 1),
         "equal to the first point; the polyline closes itself, so do not repeat it");
  }
  // The curve's normal is its normalised vector area; a loop without one (collinear points,
  // or a planar figure eight whose lobes cancel) has no side to bulge toward.
  Vec3 centroid = Vec3::Zero();
  for (const Vec3& q : p) centroid += q;
  centroid /= static_cast<double>(p.size());
  Vec3 vector_area = Vec3::Zero();
  double length = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Vec3& a = p[i];
    const Vec3& b2 = p[(i + 1) % p.size()];
    vector_area += 0.5 * (a - centroid).cross(b2 - centroid);
    length += (b2 - a).norm();
  }
  if (!(vector_area.norm() > 1e-9 * length * length)) {
    fail(points_ptr,
         "expected a loop that encloses a non-zero vector area (the points are "
         "collinear or the loop cancels itself)");
  }
  return engine::Curve::polyline(std::move(p));
}

// Surface::plane/sphere/cylinder name their argument ("normal", "radius") without a pointer.
template <typename Make>
engine::Surface make_surface(const std::string& ptr, Make make) {
  try {
    return make();
  } catch (const engine::InvalidInput& e) {
    const std::string what = e.what();
    const std::string prefix = e.field() + ": ";
    fail(e.field().empty() ? ptr : child(ptr, e.field()),
         what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what);
  }
}

engine::Surface read_surface(const json& value, const std::string& ptr) {
  const json& s = require_object(value, ptr);
  const std::size_t type =
      read_enum(require_member(s, ptr, "type", "\"plane\", \"sphere\" or \"cylinder\""),
                child(ptr, "type"), {"plane", "sphere", "cylinder"});
  const char* const kVec = "an array of 3 finite numbers";
  const char* const kDir = "a non-zero array of 3 finite numbers";
  if (type == 0) {
    check_fields(s, ptr, {"type", "point", "normal"});
    const Vec3 point = read_vec3(require_member(s, ptr, "point", kVec), child(ptr, "point"));
    const Vec3 normal = read_normal(require_member(s, ptr, "normal", kDir), child(ptr, "normal"));
    return make_surface(ptr, [&] { return engine::Surface::plane(point, normal); });
  }
  if (type == 1) {
    check_fields(s, ptr, {"type", "center", "radius"});
    const Vec3 center = read_vec3(require_member(s, ptr, "center", kVec), child(ptr, "center"));
    const double radius =
        read_length(require_member(s, ptr, "radius", "a positive number"), child(ptr, "radius"));
    return make_surface(ptr, [&] { return engine::Surface::sphere(center, radius); });
  }
  check_fields(s, ptr, {"type", "point", "axis", "radius"});
  const Vec3 point = read_vec3(require_member(s, ptr, "point", kVec), child(ptr, "point"));
  const Vec3 axis = read_normal(require_member(s, ptr, "axis", kDir), child(ptr, "axis"));
  const double radius =
      read_length(require_member(s, ptr, "radius", "a positive number"), child(ptr, "radius"));
  return make_surface(ptr, [&] { return engine::Surface::cylinder(point, axis, radius); });
}

engine::SurfaceBoundary read_on_surface(const json& b, const std::string& ptr) {
  check_fields(b, ptr, {"type", "surface", "center", "radius"});
  engine::SurfaceBoundary out;
  out.surface = read_surface(require_member(b, ptr, "surface", "a surface object"),
                             child(ptr, "surface"));
  // Both optional: the engine's defaults (engine::SurfaceBoundary) place the circle.
  if (b.contains("center")) out.center = read_vec3(b["center"], child(ptr, "center"));
  if (b.contains("radius")) out.radius = read_length(b["radius"], child(ptr, "radius"));
  return out;
}

engine::CableSpec read_cable(const json& b, const std::string& ptr) {
  check_fields(b, ptr, {"type", "from", "to", "length"});
  engine::CableSpec out;
  out.from = read_vec3(require_member(b, ptr, "from", "an array of 3 finite numbers"),
                       child(ptr, "from"));
  out.to = read_vec3(require_member(b, ptr, "to", "an array of 3 finite numbers"),
                     child(ptr, "to"));
  out.length =
      read_length(require_member(b, ptr, "length", "a positive number"), child(ptr, "length"));
  const double chord = (out.to - out.from).norm();
  if (!(chord > 0.0)) fail(child(ptr, "to"), "equal to \"from\"; a cable joins two different points");
  // A cable no longer than its chord would be a straight bar under infinite tension.
  if (!(out.length > chord)) {
    fail(child(ptr, "length"), "expected a length greater than the distance between \"from\" and "
                               "\"to\" (" + json(chord).dump() + ")");
  }
  return out;
}

// The document's boundaries, split the engine's way.
struct Boundaries {
  std::vector<engine::Curve> curves;
  std::vector<engine::SurfaceBoundary> surfaces;
  std::vector<engine::CableSpec> cables;
  BoundarySources sources;
  std::vector<int> kind;  // per document item: 0 circle, 1 polyline, 2 on_surface, 3 cable
};

// `all`: a problem's "boundaries" (every type); otherwise fixed closed curves only.
Boundaries read_boundary_items(const json& value, const std::string& ptr, bool all) {
  if (!value.is_array()) fail(ptr, "expected an array of boundaries");
  if (value.size() > static_cast<std::size_t>(kMaxBoundaries)) {
    fail(ptr, "expected at most " + std::to_string(kMaxBoundaries) + " boundaries");
  }
  Boundaries out;
  for (std::size_t i = 0; i < value.size(); ++i) {
    const std::string bptr = child(ptr, i);
    const json& b = require_object(value[i], bptr);
    const int index = static_cast<int>(i);
    std::size_t type = 0;
    if (all) {
      type = read_enum(require_member(b, bptr, "type",
                                      "one of \"circle\", \"polyline\", \"on_surface\", \"cable\""),
                       child(bptr, "type"), {"circle", "polyline", "on_surface", "cable"});
    } else {
      type = read_enum(require_member(b, bptr, "type", "\"circle\" or \"polyline\""),
                       child(bptr, "type"), {"circle", "polyline"});
    }
    out.kind.push_back(static_cast<int>(type));
    switch (type) {
      case 0:
        out.curves.push_back(read_circle(b, bptr));
        out.sources.curves.push_back(index);
        break;
      case 1:
        out.curves.push_back(read_polyline(b, bptr));
        if (!all && !out.curves.back().closed()) {
          fail(child(bptr, "closed"),
               "expected true here: an open polyline is part of a loop closed by cables, which "
               "only a problem document has");
        }
        out.sources.curves.push_back(index);
        break;
      case 2:
        out.surfaces.push_back(read_on_surface(b, bptr));
        out.sources.surfaces.push_back(index);
        break;
      default:
        out.cables.push_back(read_cable(b, bptr));
        out.sources.cables.push_back(index);
        break;
    }
  }
  detail::check_curves_apart(out.curves, out.sources.curves, ptr);
  return out;
}

std::vector<engine::Curve> read_boundaries(const json& value, const std::string& ptr) {
  return read_boundary_items(value, ptr, false).curves;
}

// Open polylines and cables must close one loop end to end: every piece end meets exactly one
// other piece end (within 1e-9 of the loop's coordinate scale), and walking from piece to piece
// visits them all. Either direction of travel along a piece is fine.
void check_cable_loop(const Boundaries& b, const std::string& ptr) {
  struct End {
    int item;           // document index
    std::string field;  // pointer of the end ("/boundaries/2/to", "/boundaries/0/points/4")
    Vec3 point;
  };
  std::vector<End> ends;  // 2 per piece: piece k has ends 2k and 2k + 1
  for (std::size_t c = 0; c < b.curves.size(); ++c) {
    const engine::Curve& curve = b.curves[c];
    const int item = b.sources.curves[c];
    const std::string iptr = child(ptr, static_cast<std::size_t>(item));
    if (curve.closed()) {
      fail(iptr, "a film held by cables spans one loop of open polylines and cables; a closed "
                 "curve cannot be part of it");
    }
    ends.push_back({item, child(child(iptr, "points"), std::size_t{0}), curve.points().front()});
    ends.push_back({item, child(child(iptr, "points"), curve.points().size() - 1),
                    curve.points().back()});
  }
  for (std::size_t c = 0; c < b.cables.size(); ++c) {
    const int item = b.sources.cables[c];
    const std::string iptr = child(ptr, static_cast<std::size_t>(item));
    ends.push_back({item, child(iptr, "from"), b.cables[c].from});
    ends.push_back({item, child(iptr, "to"), b.cables[c].to});
  }
  double scale = 1.0;
  for (const End& e : ends) scale = std::max(scale, e.point.cwiseAbs().maxCoeff());
  const double tolerance = 1e-9 * scale;
  const std::size_t n = ends.size();
  std::vector<std::size_t> partner(n, n);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) {
      if (j / 2 == i / 2 || (ends[i].point - ends[j].point).norm() > tolerance) continue;
      if (partner[i] != n) {
        fail(ends[i].field, "meets more than one other end; the open polylines and cables must "
                            "form one loop, each end meeting exactly one other");
      }
      partner[i] = j;
    }
    if (partner[i] == n) {
      fail(ends[i].field, "meets no other end; the open polylines and cables must form one "
                          "closed loop end to end");
    }
  }
  // Walk the loop from piece 0: enter each piece at one end, leave by the other.
  std::size_t visited = 0, at = 0;
  do {
    ++visited;
    const std::size_t out_end = at ^ 1;  // the piece's other end
    at = partner[out_end];
  } while (at / 2 != 0 && visited <= n / 2);
  if (visited != n / 2) {
    fail(ptr, "the open polylines and cables form more than one loop; expected exactly one");
  }
}

// Engine errors from the mesh reader keep their field when it lies inside /initial/data, and
// become ProblemErrors so callers see one error type with a separate message.
engine::Mesh read_initial_mesh(const std::string& data, engine::MeshFormat format,
                               const std::string& ptr) {
  try {
    engine::Mesh mesh = engine::read_mesh_string(data, format, ptr);
    engine::validate_surface_mesh(mesh, ptr);
    return mesh;
  } catch (const ProblemError&) {
    throw;
  } catch (const engine::InvalidInput& e) {
    const std::string what = e.what();
    const std::string prefix = e.field() + ": ";
    if (e.field().rfind(ptr, 0) == 0 && what.rfind(prefix, 0) == 0) {
      throw ProblemError(e.field(), what.substr(prefix.size()));
    }
    throw ProblemError(ptr, what);
  } catch (const engine::Error& e) {
    throw ProblemError(ptr, e.what());
  }
}

engine::InitialSpec read_initial(const json& value, const std::string& ptr) {
  using Kind = engine::InitialSpec::Kind;
  const json& init = require_object(value, ptr);
  const std::size_t type =
      read_enum(require_member(init, ptr, "type",
                               "one of \"auto\", \"disk\", \"tube\", \"sphere\", \"mesh\", \"band\""),
                child(ptr, "type"), {"auto", "disk", "tube", "sphere", "mesh", "band"});
  engine::InitialSpec spec;
  switch (type) {
    case 0:
    case 1:
    case 2:
      check_fields(init, ptr, {"type"});
      spec.kind = type == 0 ? Kind::Auto : type == 1 ? Kind::Disk : Kind::Tube;
      break;
    case 5:
      check_fields(init, ptr, {"type"});
      spec.kind = Kind::Band;
      break;
    case 3:
      check_fields(init, ptr, {"type", "center", "radius"});
      spec.kind = Kind::Sphere;
      if (init.contains("center")) spec.center = read_vec3(init["center"], child(ptr, "center"));
      if (init.contains("radius")) spec.radius = read_length(init["radius"], child(ptr, "radius"));
      break;
    default: {
      check_fields(init, ptr, {"type", "format", "data"});
      spec.kind = Kind::Mesh;
      // STL is binary in practice and cannot travel in a JSON string; it stays an output format.
      const std::size_t format =
          read_enum(require_member(init, ptr, "format", "\"obj\", \"off\" or \"ply\""),
                    child(ptr, "format"), {"obj", "off", "ply"});
      const std::string data_ptr = child(ptr, "data");
      const json& data = require_member(init, ptr, "data", "a string holding the mesh file");
      if (!data.is_string()) fail(data_ptr, "expected a string holding the mesh file");
      if (data.get_ref<const std::string&>().size() > kMaxMeshDataBytes) {
        fail(data_ptr, "expected a string of at most 64 MiB");
      }
      const engine::MeshFormat formats[] = {engine::MeshFormat::Obj, engine::MeshFormat::Off,
                                            engine::MeshFormat::Ply};
      spec.mesh = read_initial_mesh(data.get_ref<const std::string&>(), formats[format], data_ptr);
      break;
    }
  }
  return spec;
}

engine::Control read_control(const json& value, const std::string& ptr) {
  using Kind = engine::Control::Kind;
  const json& control = require_object(value, ptr);
  check_fields(control, ptr, {"t", "pressure", "volume"});
  if (control.size() != 1) {
    fail(ptr, "expected exactly one of \"t\", \"pressure\", \"volume\"");
  }
  engine::Control out;
  const std::string& name = control.begin().key();
  const json& v = control.begin().value();
  const std::string vptr = child(ptr, name);
  if (name == "t") {
    if (v.is_string() && v.get_ref<const std::string&>() == "auto") {
      out.kind = Kind::TAuto;
    } else if (is_finite_number(v)) {
      out.kind = Kind::T;
      out.value = read_bounded(v, vptr, kMaxCoordinate, "expected a number between -1e9 and 1e9");
    } else {
      fail(vptr, "expected a finite number or \"auto\"");
    }
  } else if (name == "pressure") {
    out.kind = Kind::Pressure;
    // p = 2H has units 1/length.
    out.value = read_bounded(v, vptr, kMaxCoordinate, "expected a number between -1e9 and 1e9");
  } else {
    out.kind = Kind::Volume;
    out.value = read_positive(v, vptr);
    const double max_volume = kMaxCoordinate * kMaxCoordinate * kMaxCoordinate;
    if (out.value < 1.0 / max_volume || out.value > max_volume) {
      fail(vptr, "expected a positive number between 1e-27 and 1e27");
    }
  }
  return out;
}

// How many loops each generated initial surface spans; checked here so a server can reject the
// problem before it queues any work.
void check_boundary_count(const engine::Problem& problem) {
  using Kind = engine::InitialSpec::Kind;
  const std::size_t n = problem.boundaries.size();
  switch (problem.initial.kind) {
    case Kind::Auto:
      if (n > 2) {
        fail("/boundaries",
             "expected at most 2 boundaries for initial type \"auto\" (none: a "
             "sphere, one: a disk, two: a tube)");
      }
      break;
    case Kind::Disk:
      if (n != 1) fail("/boundaries", "expected exactly 1 boundary for initial type \"disk\"");
      break;
    case Kind::Tube:
      if (n != 2) fail("/boundaries", "expected exactly 2 boundaries for initial type \"tube\"");
      break;
    case Kind::Sphere:
      if (n != 0) fail("/boundaries", "expected no boundaries for initial type \"sphere\"");
      break;
    case Kind::Mesh:
      if (n != 0) {
        fail("/boundaries",
             "expected no boundaries for initial type \"mesh\" (the mesh's own "
             "boundary loops become the curves)");
      }
      break;
  }
}

double read_volume(const json& v, const std::string& vptr) {
  const double value = read_positive(v, vptr);
  const double max_volume = kMaxCoordinate * kMaxCoordinate * kMaxCoordinate;
  if (value < 1.0 / max_volume || value > max_volume) {
    fail(vptr, "expected a positive number between 1e-27 and 1e27");
  }
  return value;
}

engine::BodySpec read_body(const json& value, const std::string& ptr) {
  const json& b = require_object(value, ptr);
  check_fields(b, ptr, {"center", "volume", "pressure", "radius"});
  engine::BodySpec out;
  out.center = read_vec3(require_member(b, ptr, "center", "an array of 3 finite numbers"),
                         child(ptr, "center"));
  out.control = parse_body_control(b, ptr);
  const std::string rptr = child(ptr, "radius");
  if (out.control.kind == engine::BodyControl::Kind::Volume) {
    // 0 (or no radius) asks for the radius whose ball has the volume.
    if (b.contains("radius") && !(is_finite_number(b["radius"]) && b["radius"].get<double>() == 0.0)) {
      out.radius = read_length(b["radius"], rptr);
    }
  } else {
    // Under a pressure the sphere of radius 2 / p balances it, and is unstable: the start
    // decides which way the bubble goes, so the client must choose it.
    out.radius = read_length(require_member(b, ptr, "radius", "a positive number (required with "
                                                               "\"pressure\")"),
                             rptr);
  }
  return out;
}

std::vector<engine::BodySpec> read_bodies(const json& value, const std::string& ptr) {
  if (!value.is_array()) fail(ptr, "expected an array of bodies");
  if (value.size() > static_cast<std::size_t>(kMaxBodies)) {
    fail(ptr, "expected at most " + std::to_string(kMaxBodies) + " bodies");
  }
  std::vector<engine::BodySpec> out;
  for (std::size_t i = 0; i < value.size(); ++i) out.push_back(read_body(value[i], child(ptr, i)));
  return out;
}

engine::Sweep read_sweep(const json& value, const std::string& ptr) {
  const json& doc = require_object(value, ptr);
  check_fields(doc, ptr, {"control", "from", "to", "steps", "at_branch_end"});
  engine::Sweep out;
  const std::size_t kind = read_enum(require_member(doc, ptr, "control", "\"t\", \"pressure\" or \"volume\""),
                                     child(ptr, "control"), {"t", "pressure", "volume"});
  out.control = kind == 0 ? engine::Sweep::Kind::T
                          : kind == 1 ? engine::Sweep::Kind::Pressure : engine::Sweep::Kind::Volume;
  const auto bounded = [&](const char* key) {
    const std::string kptr = child(ptr, key);
    const double v = read_finite(require_member(doc, ptr, key, "a number"), kptr);
    if (std::abs(v) > kMaxCoordinate) fail(kptr, "must be at most 1e9 in magnitude");
    if (kind == 2 && !(v > 0.0)) fail(kptr, "a volume must be positive");
    return v;
  };
  out.from = bounded("from");
  out.to = bounded("to");
  if (out.from == out.to) fail(child(ptr, "to"), "must differ from /sweep/from");
  out.steps = read_int(require_member(doc, ptr, "steps", "an integer"), child(ptr, "steps"), 1,
                       kMaxProcessSteps);
  if (doc.contains("at_branch_end")) {
    out.at_branch_end = read_enum(doc["at_branch_end"], child(ptr, "at_branch_end"), {"stop", "continue"}) == 0
                            ? engine::AtBranchEnd::Stop
                            : engine::AtBranchEnd::Continue;
  }
  return out;
}

engine::Units read_units(const json& value, const std::string& ptr) {
  const json& doc = require_object(value, ptr);
  check_fields(doc, ptr, {"length", "tension"});
  engine::Units out;
  if (doc.contains("length")) {
    out.length = read_enum(doc["length"], child(ptr, "length"), {"m", "mm"}) == 0
                     ? engine::Units::Length::Metre
                     : engine::Units::Length::Millimetre;
  }
  if (doc.contains("tension")) {
    out.tension = read_positive(doc["tension"], child(ptr, "tension"));
    if (out.tension > kMaxCoordinate) fail(child(ptr, "tension"), "must be at most 1e9");
  }
  return out;
}

const char* kind_name(int kind) {
  static const char* const kNames[] = {"circle", "polyline", "on_surface", "cable"};
  return kNames[kind];
}

// Boundaries that move (a process's "to", a set_boundaries message): circles and closed
// polylines, and {"type": "on_surface", "surface": ...} giving a support's new position.
// `expected`, when given: the kinds of the problem's boundaries, item by item (a mismatch is
// reported at the item's type before its fields are read).
Boundaries read_moved_items(const json& items, const std::string& to_ptr,
                            const std::vector<int>* expected = nullptr) {
  if (!items.is_array()) fail(to_ptr, "expected an array of boundaries");
  if (items.size() > static_cast<std::size_t>(kMaxBoundaries)) {
    fail(to_ptr, "expected at most " + std::to_string(kMaxBoundaries) + " boundaries");
  }
  Boundaries to;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string bptr = child(to_ptr, i);
    const json& b = require_object(items[i], bptr);
    const std::size_t type =
        read_enum(require_member(b, bptr, "type", "one of \"circle\", \"polyline\", \"on_surface\""),
                  child(bptr, "type"), {"circle", "polyline", "on_surface"});
    if (expected && i < expected->size() && (*expected)[i] != static_cast<int>(type)) {
      fail(child(bptr, "type"), std::string("expected \"") + kind_name((*expected)[i]) +
                                    "\", as /boundaries/" + std::to_string(i) + " is");
    }
    to.kind.push_back(static_cast<int>(type));
    if (type == 2) {
      check_fields(b, bptr, {"type", "surface"});
      to.surfaces.push_back({read_surface(require_member(b, bptr, "surface", "a surface object"),
                                          child(bptr, "surface")), {}, {}});
      to.sources.surfaces.push_back(static_cast<int>(i));
      continue;
    }
    to.curves.push_back(type == 0 ? read_circle(b, bptr) : read_polyline(b, bptr));
    if (!to.curves.back().closed()) {
      fail(child(bptr, "closed"), "expected true here: only closed curves move");
    }
    to.sources.curves.push_back(static_cast<int>(i));
  }
  detail::check_curves_apart(to.curves, to.sources.curves, to_ptr);
  return to;
}

// process.to: the boundaries at the end, one per item of /boundaries in the same order:
// circles and closed polylines for the curves, {"type": "on_surface", "surface": ...} for the
// supports of the contact lines (they move, their contact lines follow). Cables stay where they
// are, so a problem with cables has no process.
engine::BoundaryProcess read_process(const json& value, const std::string& ptr,
                                     const Boundaries& from, bool has_bodies) {
  const json& doc = require_object(value, ptr);
  check_fields(doc, ptr, {"to", "steps", "at_branch_end"});
  engine::BoundaryProcess out;
  if (doc.contains("at_branch_end")) {
    out.at_branch_end = read_enum(doc["at_branch_end"], child(ptr, "at_branch_end"), {"stop", "continue"}) == 0
                            ? engine::AtBranchEnd::Stop
                            : engine::AtBranchEnd::Continue;
  }
  const std::string to_ptr = child(ptr, "to");
  if (has_bodies) fail(ptr, "a process moves boundary curves, and a bubble cluster has none");
  for (std::size_t i = 0; i < from.kind.size(); ++i) {
    if (from.kind[i] == 3) {
      fail(ptr, std::string("a process moves circles, closed polylines and supports; /boundaries/") +
                    std::to_string(i) + " is a cable");
    }
  }
  if (from.kind.empty()) fail(ptr, "a process moves boundary curves and supports, and this problem has none");
  const Boundaries to = read_moved_items(
      require_member(doc, ptr, "to", "an array of circles, polylines and on_surface supports"), to_ptr,
      &from.kind);
  if (doc.contains("steps")) {
    out.steps = read_int(doc["steps"], child(ptr, "steps"), 1, kMaxProcessSteps);
  }
  if (to.kind.size() != from.kind.size()) {
    fail(to_ptr, "expected " + std::to_string(from.kind.size()) +
                     " boundaries, as /boundaries has, got " + std::to_string(to.kind.size()));
  }
  for (std::size_t i = 0; i < to.kind.size(); ++i) {
    if (to.kind[i] != from.kind[i]) {
      fail(child(child(to_ptr, i), "type"), std::string("expected \"") + kind_name(from.kind[i]) +
                                                "\", as /boundaries/" + std::to_string(i) + " is");
    }
  }
  for (std::size_t i = 0; i < to.curves.size(); ++i) {
    const std::string iptr = child(to_ptr, static_cast<std::size_t>(to.sources.curves[i]));
    const engine::Curve& a = from.curves[i];
    const engine::Curve& b = to.curves[i];
    const int item = from.sources.curves[i];
    if (a.kind() != b.kind()) {
      fail(child(iptr, "type"), std::string("expected \"") + kind_name(from.kind[item]) +
                                    "\", as /boundaries/" + std::to_string(item) + " is");
    }
    if (a.kind() == engine::Curve::Kind::Polyline && a.points().size() != b.points().size()) {
      fail(child(iptr, "points"), "expected " + std::to_string(a.points().size()) +
                                      " points, as /boundaries/" + std::to_string(item) +
                                      " has (the points move one to one)");
    }
    // Normals are interpolated linearly: opposite ones pass through zero half way.
    if (a.kind() == engine::Curve::Kind::Circle && a.normal().dot(b.normal()) < -1.0 + 1e-12) {
      fail(child(iptr, "normal"), "opposite to /boundaries/" + std::to_string(item) +
                                      "/normal; a ring cannot be turned over by 180 degrees");
    }
  }
  for (std::size_t k = 0; k < to.surfaces.size(); ++k) {
    const std::string sptr = child(child(to_ptr, static_cast<std::size_t>(to.sources.surfaces[k])), "surface");
    const engine::Surface& a = from.surfaces[k].surface;
    const engine::Surface& b = to.surfaces[k].surface;
    if (a.kind() != b.kind()) {
      fail(child(sptr, "type"), "expected the same kind of support as /boundaries/" +
                                    std::to_string(from.sources.surfaces[k]) + " has");
    }
    if (a.kind() != engine::Surface::Kind::Sphere && a.axis().dot(b.axis()) < -1.0 + 1e-12) {
      fail(child(sptr, a.kind() == engine::Surface::Kind::Plane ? "normal" : "axis"),
           "opposite to /boundaries/" + std::to_string(from.sources.surfaces[k]) +
               "; a support cannot be turned over by 180 degrees");
    }
    out.supports_to.push_back(b);
  }
  out.to = to.curves;
  return out;
}

// What the engine needs of the combination of boundaries, bodies, support, control and initial
// surface (initial/initial.cpp, initial/builders.hpp), checked before any work is queued.
void check_combination(const json& doc, const engine::Problem& p, const Boundaries& b) {
  const bool auto_initial = p.initial.kind == engine::InitialSpec::Kind::Auto;
  if (!p.bodies.empty()) {
    if (!b.kind.empty()) {
      fail("/boundaries", "expected no boundaries with bodies (a cluster may rest on /support)");
    }
    if (doc.contains("control")) {
      fail("/control", "not used with bodies: each body holds its own volume or pressure");
    }
    if (!auto_initial) fail("/initial/type", "expected \"auto\" with bodies");
  }
  if (p.support) {
    if (p.bodies.empty()) {
      fail("/support", "only used with bodies (a film resting on a surface is an on_surface "
                       "boundary)");
    }
    if (p.support->kind() != engine::Surface::Kind::Plane) {
      fail("/support/type", "expected \"plane\": a cluster rests on a plane");
    }
  }
  if (!b.surfaces.empty()) {
    // Contact lines with closed curves: a cap (one loop) or a tube (two loops).
    if (!b.cables.empty()) {
      fail("/boundaries/" + std::to_string(b.sources.cables[0]),
           "a cable cannot join on_surface boundaries: a film spans contact lines and closed "
           "curves, or one loop of open polylines and cables");
    }
    for (std::size_t c = 0; c < b.curves.size(); ++c) {
      if (!b.curves[c].closed()) {
        fail("/boundaries/" + std::to_string(b.sources.curves[c]) + "/closed",
             "an open polyline is only valid as part of a loop closed by cables");
      }
    }
    if (b.kind.size() > 2) {
      fail("/boundaries", "expected at most 2 loops with on_surface boundaries (one: a cap on "
                          "the support, two: a tube), got " + std::to_string(b.kind.size()));
    }
    if (!auto_initial) fail("/initial/type", "expected \"auto\" with an on_surface boundary");
    return;
  }
  bool open = false;
  for (std::size_t c = 0; c < b.curves.size() && !open; ++c) open = !b.curves[c].closed();
  if (open || !b.cables.empty()) {
    if (b.cables.empty()) {
      for (std::size_t c = 0; c < b.curves.size(); ++c) {
        if (!b.curves[c].closed()) {
          fail("/boundaries/" + std::to_string(b.sources.curves[c]) + "/closed",
               "an open polyline is only valid as part of a loop closed by cables");
        }
      }
    }
    if (!auto_initial) fail("/initial/type", "expected \"auto\" with cables");
    check_cable_loop(b, "/boundaries");
    return;
  }
  if (p.bodies.empty()) check_boundary_count(p);
}

json vec3_json(const Vec3& v) {
  return json::array({v.x(), v.y(), v.z()});
}

engine::Problem parse_problem_impl(const json& doc, BoundarySources& sources) {
  if (!doc.is_object()) fail("", "expected a JSON object");
  check_fields(doc, "",
               {"boundaries", "initial", "vertices", "edge_length", "control", "boundary_mode",
                "energy", "sampling", "max_iterations", "time_limit", "tolerance",
                "centroid_tolerance", "normal_tolerance", "seed", "polish", "bodies", "support", "process",
                "stability", "units", "sweep"});
  engine::Problem p;
  Boundaries b;
  if (doc.contains("boundaries")) b = read_boundary_items(doc["boundaries"], "/boundaries", true);
  p.boundaries = b.curves;
  p.surface_boundaries = b.surfaces;
  p.cables = b.cables;
  if (doc.contains("bodies")) p.bodies = read_bodies(doc["bodies"], "/bodies");
  if (doc.contains("support")) p.support = read_surface(doc["support"], "/support");


  if (doc.contains("initial")) p.initial = read_initial(doc["initial"], "/initial");
  if (doc.contains("vertices")) {
    p.vertices = read_int(doc["vertices"], "/vertices", kMinVertices, kMaxVertices);
    // Beside a mesh, the count the mesh is refined or coarsened to before the solve.
    if (p.initial.kind == engine::InitialSpec::Kind::Mesh) p.initial.mesh_vertices = p.vertices;
  }
  if (doc.contains("edge_length")) {
    // The target edge length held during the run (the count then follows the area).
    p.edge_length = read_length(doc["edge_length"], "/edge_length");
  }
  if (doc.contains("control")) p.control = read_control(doc["control"], "/control");
  if (doc.contains("boundary_mode")) {
    p.boundary_mode = read_enum(doc["boundary_mode"], "/boundary_mode", {"slide", "pin"}) == 0
                          ? engine::BoundaryMode::Slide
                          : engine::BoundaryMode::Pin;
  }
  if (doc.contains("energy")) {
    p.energy = read_enum(doc["energy"], "/energy", {"ecvt", "sqrt_ecvt"}) == 0
                   ? engine::EnergyForm::Ecvt
                   : engine::EnergyForm::SqrtEcvt;
  }
  if (doc.contains("sampling")) {
    p.sampling = read_enum(doc["sampling"], "/sampling", {"poisson", "random"}) == 0
                     ? engine::Sampling::Poisson
                     : engine::Sampling::Random;
  }
  if (doc.contains("max_iterations")) {
    p.max_iterations =
        read_int(doc["max_iterations"], "/max_iterations", 1, std::numeric_limits<int>::max());
  }
  if (doc.contains("time_limit")) {
    p.time_limit_seconds = read_positive(doc["time_limit"], "/time_limit");
  }
  if (doc.contains("tolerance")) p.tolerance = read_positive(doc["tolerance"], "/tolerance");
  if (doc.contains("centroid_tolerance")) {
    p.centroid_tolerance = read_positive(doc["centroid_tolerance"], "/centroid_tolerance");
  }
  if (doc.contains("normal_tolerance")) {
    p.normal_tolerance = read_positive(doc["normal_tolerance"], "/normal_tolerance");
  }
  if (doc.contains("seed")) p.seed = read_seed(doc["seed"], "/seed");
  if (doc.contains("polish")) p.polish = read_bool(doc["polish"], "/polish");
  if (doc.contains("process")) {
    p.process = read_process(doc["process"], "/process", b, !p.bodies.empty());
  }
  if (doc.contains("stability")) p.stability = read_bool(doc["stability"], "/stability");
  if (doc.contains("units")) p.units = read_units(doc["units"], "/units");
  if (doc.contains("sweep")) {
    p.sweep = read_sweep(doc["sweep"], "/sweep");
    if (p.process) fail("/sweep", "cannot be combined with \"process\"");
    if (!p.bodies.empty()) fail("/sweep", "is not available for bubble clusters (\"bodies\")");
  }
  check_combination(doc, p, b);
  sources = std::move(b.sources);
  return p;
}

}  // namespace

engine::Problem parse_problem(const json& doc) {
  BoundarySources sources;
  return parse_problem_impl(doc, sources);
}

engine::Problem parse_problem(const json& doc, BoundarySources& sources) {
  return parse_problem_impl(doc, sources);
}

engine::Problem parse_problem_text(const std::string& text) {
  return parse_problem(parse_json_strict(text));
}

engine::Problem parse_problem_text(const std::string& text, BoundarySources& sources) {
  return parse_problem(parse_json_strict(text), sources);
}

BoundarySources BoundarySources::canonical(const engine::Problem& problem) {
  BoundarySources out;
  int next = 0;
  for (std::size_t i = 0; i < problem.boundaries.size(); ++i) out.curves.push_back(next++);
  for (std::size_t i = 0; i < problem.surface_boundaries.size(); ++i) out.surfaces.push_back(next++);
  for (std::size_t i = 0; i < problem.cables.size(); ++i) out.cables.push_back(next++);
  return out;
}

std::string document_pointer(const std::string& field, const BoundarySources& sources) {
  // "/<name>/<index>[/rest]" with a mapped name: the index is replaced, the rest kept.
  const auto remap = [&field](const std::string& name,
                              const std::vector<int>& map) -> std::optional<std::string> {
    const std::string prefix = "/" + name + "/";
    if (field.rfind(prefix, 0) != 0) return std::nullopt;
    std::size_t end = prefix.size();
    while (end < field.size() && field[end] >= '0' && field[end] <= '9') ++end;
    if (end == prefix.size() || end - prefix.size() > 9) return std::nullopt;
    if (end < field.size() && field[end] != '/') return std::nullopt;
    const std::size_t k = std::stoul(field.substr(prefix.size(), end - prefix.size()));
    if (k >= map.size()) return std::nullopt;
    return "/boundaries/" + std::to_string(map[k]) + field.substr(end);
  };
  if (auto p = remap("surface_boundaries", sources.surfaces)) return *p;
  if (auto p = remap("cables", sources.cables)) return *p;
  // With no curves, "/boundaries/K" can only mean the on_surface boundary K.
  if (auto p = remap("boundaries", sources.curves.empty() ? sources.surfaces : sources.curves)) {
    return *p;
  }
  return field;
}

engine::InvalidInput in_document(const engine::InvalidInput& error,
                                 const BoundarySources& sources) {
  std::string message = error.what();
  const std::string prefix = error.field() + ": ";
  if (const auto* problem = dynamic_cast<const ProblemError*>(&error)) {
    message = problem->message();
  } else if (!error.field().empty() && message.rfind(prefix, 0) == 0) {
    message = message.substr(prefix.size());
  }
  const std::string field = document_pointer(error.field(), sources);
  if (field == error.field()) return error;
  return engine::InvalidInput(field, message);
}

engine::Surface parse_surface(const json& value, const std::string& pointer) {
  return read_surface(value, pointer);
}

json surface_to_json(const engine::Surface& surface) {
  switch (surface.kind()) {
    case engine::Surface::Kind::Plane:
      return {{"type", "plane"}, {"point", vec3_json(surface.point())},
              {"normal", vec3_json(surface.axis())}};
    case engine::Surface::Kind::Sphere:
      return {{"type", "sphere"}, {"center", vec3_json(surface.point())},
              {"radius", surface.radius()}};
    case engine::Surface::Kind::Cylinder:
      break;
  }
  return {{"type", "cylinder"}, {"point", vec3_json(surface.point())},
          {"axis", vec3_json(surface.axis())}, {"radius", surface.radius()}};
}

engine::BodyControl parse_body_control(const json& b, const std::string& ptr) {
  const bool by_volume = b.contains("volume");
  if (by_volume == b.contains("pressure")) {
    fail(ptr, "expected exactly one of \"volume\", \"pressure\"");
  }
  if (by_volume) {
    return {engine::BodyControl::Kind::Volume, read_volume(b["volume"], child(ptr, "volume"))};
  }
  const std::string pptr = child(ptr, "pressure");
  const double p = read_positive(b["pressure"], pptr);
  if (p > kMaxCoordinate) fail(pptr, "expected a positive number up to 1e9");
  return {engine::BodyControl::Kind::Pressure, p};
}

json body_control_to_json(const engine::BodyControl& control) {
  return control.kind == engine::BodyControl::Kind::Volume ? json{{"volume", control.value}}
                                                           : json{{"pressure", control.value}};
}

engine::Control parse_control(const json& value, const std::string& pointer) {
  return read_control(value, pointer);
}

std::vector<engine::Curve> parse_boundaries(const json& value, const std::string& pointer) {
  return read_boundaries(value, pointer);
}

std::vector<engine::Curve> parse_moved_boundaries(const json& value, const std::string& pointer,
                                                  std::vector<engine::Surface>& supports) {
  Boundaries b = read_moved_items(value, pointer);
  supports.clear();
  for (const engine::SurfaceBoundary& s : b.surfaces) supports.push_back(s.surface);
  return b.curves;
}

json control_to_json(const engine::Control& control) {
  switch (control.kind) {
    case engine::Control::Kind::T:
      return {{"t", control.value}};
    case engine::Control::Kind::TAuto:
      return {{"t", "auto"}};
    case engine::Control::Kind::Pressure:
      return {{"pressure", control.value}};
    case engine::Control::Kind::Volume:
      break;
  }
  return {{"volume", control.value}};
}

json boundaries_to_json(const std::vector<engine::Curve>& boundaries) {
  json out = json::array();
  for (const engine::Curve& c : boundaries) {
    if (c.kind() == engine::Curve::Kind::Circle) {
      out.push_back({{"type", "circle"},
                     {"center", vec3_json(c.center())},
                     {"normal", vec3_json(c.normal())},
                     {"radius", c.radius()}});
    } else {
      json points = json::array();
      for (const Vec3& q : c.points()) points.push_back(vec3_json(q));
      json item = {{"type", "polyline"}, {"points", std::move(points)}};
      if (!c.closed()) item["closed"] = false;
      out.push_back(std::move(item));
    }
  }
  return out;
}

json problem_to_json(const engine::Problem& problem) {
  json doc = json::object();

  doc["boundaries"] = boundaries_to_json(problem.boundaries);
  for (const engine::SurfaceBoundary& b : problem.surface_boundaries) {
    json item = {{"type", "on_surface"}, {"surface", surface_to_json(b.surface)}};
    if (b.center) item["center"] = vec3_json(*b.center);
    if (b.radius) item["radius"] = *b.radius;
    doc["boundaries"].push_back(std::move(item));
  }
  for (const engine::CableSpec& c : problem.cables) {
    doc["boundaries"].push_back({{"type", "cable"},
                                 {"from", vec3_json(c.from)},
                                 {"to", vec3_json(c.to)},
                                 {"length", c.length}});
  }
  if (!problem.bodies.empty()) {
    json bodies = json::array();
    for (const engine::BodySpec& b : problem.bodies) {
      json body = body_control_to_json(b.control);
      body["center"] = vec3_json(b.center);
      // Radius 0 means "from the volume", which the format expresses by leaving it out.
      if (b.radius > 0.0) body["radius"] = b.radius;
      bodies.push_back(std::move(body));
    }
    doc["bodies"] = std::move(bodies);
  }
  if (problem.support) doc["support"] = surface_to_json(*problem.support);
  if (problem.process) {
    json to = boundaries_to_json(problem.process->to);
    for (const engine::Surface& s : problem.process->supports_to)
      to.push_back({{"type", "on_surface"}, {"surface", surface_to_json(s)}});
    doc["process"] = {{"to", std::move(to)},
                      {"steps", problem.process->steps},
                      {"at_branch_end", problem.process->at_branch_end == engine::AtBranchEnd::Stop ? "stop" : "continue"}};
  }
  if (problem.sweep) {
    const engine::Sweep& sw = *problem.sweep;
    doc["sweep"] = {{"control", sw.control == engine::Sweep::Kind::T          ? "t"
                                : sw.control == engine::Sweep::Kind::Pressure ? "pressure"
                                                                              : "volume"},
                    {"from", sw.from},
                    {"to", sw.to},
                    {"steps", sw.steps},
                    {"at_branch_end", sw.at_branch_end == engine::AtBranchEnd::Stop ? "stop" : "continue"}};
  }
  if (problem.units) {
    doc["units"] = {{"length", problem.units->length == engine::Units::Length::Metre ? "m" : "mm"},
                    {"tension", problem.units->tension}};
  }

  using IKind = engine::InitialSpec::Kind;
  const engine::InitialSpec& init = problem.initial;
  switch (init.kind) {
    case IKind::Auto:
      doc["initial"] = {{"type", "auto"}};
      break;
    case IKind::Disk:
      doc["initial"] = {{"type", "disk"}};
      break;
    case IKind::Tube:
      doc["initial"] = {{"type", "tube"}};
      break;
    case IKind::Band:
      doc["initial"] = {{"type", "band"}};
      break;
    case IKind::Sphere:
      doc["initial"] = {{"type", "sphere"}, {"center", vec3_json(init.center)}};
      // Radius 0 means "choose for me", which the format expresses by leaving it out.
      if (init.radius > 0.0) doc["initial"]["radius"] = init.radius;
      break;
    case IKind::Mesh:
      doc["initial"] = {{"type", "mesh"},
                        {"format", "obj"},
                        {"data", engine::write_mesh_string(init.mesh, engine::MeshFormat::Obj)}};
      break;
  }

  // Beside a mesh, `vertices` asks for a resampling, so it is written only when one was asked.
  if (init.kind != IKind::Mesh)
    doc["vertices"] = problem.vertices;
  else if (init.mesh_vertices > 0)
    doc["vertices"] = init.mesh_vertices;
  // 0 means "hold the count", which the format expresses by leaving edge_length out.
  if (problem.edge_length > 0.0) doc["edge_length"] = problem.edge_length;
  // A cluster's bodies hold their own volumes or pressures: it takes no control.
  if (problem.bodies.empty()) doc["control"] = control_to_json(problem.control);
  doc["boundary_mode"] = problem.boundary_mode == engine::BoundaryMode::Slide ? "slide" : "pin";
  doc["energy"] = problem.energy == engine::EnergyForm::Ecvt ? "ecvt" : "sqrt_ecvt";
  doc["sampling"] = problem.sampling == engine::Sampling::Poisson ? "poisson" : "random";
  doc["max_iterations"] = problem.max_iterations;
  if (problem.time_limit_seconds > 0.0) doc["time_limit"] = problem.time_limit_seconds;
  if (problem.tolerance > 0.0) doc["tolerance"] = problem.tolerance;
  doc["centroid_tolerance"] = problem.centroid_tolerance;
  doc["normal_tolerance"] = problem.normal_tolerance;
  doc["seed"] = problem.seed;
  doc["polish"] = problem.polish;
  doc["stability"] = problem.stability;
  return doc;
}

}  // namespace plateau::protocol
