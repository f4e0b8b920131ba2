// The problem file format (issue 3): strict parsing with JSON-pointer errors, and its inverse.
#include "plateau/protocol/problem_json.hpp"

#include "json_read.hpp"

#include "plateau/engine/io.hpp"

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <limits>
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
  check_fields(b, ptr, {"type", "points"});
  const std::string points_ptr = child(ptr, "points");
  const json& points = require_member(b, ptr, "points", "an array of points");
  if (!points.is_array() || points.size() < static_cast<std::size_t>(kMinPolylinePoints) ||
      points.size() > static_cast<std::size_t>(kMaxPolylinePoints)) {
    fail(points_ptr, "expected an array of " + std::to_string(kMinPolylinePoints) + " to " +
                         std::to_string(kMaxPolylinePoints) + " points");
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

std::vector<engine::Curve> read_boundaries(const json& value, const std::string& ptr) {
  if (!value.is_array()) fail(ptr, "expected an array of boundaries");
  if (value.size() > static_cast<std::size_t>(kMaxBoundaries)) {
    fail(ptr, "expected at most " + std::to_string(kMaxBoundaries) + " boundaries");
  }
  std::vector<engine::Curve> curves;
  for (std::size_t i = 0; i < value.size(); ++i) {
    const std::string bptr = child(ptr, i);
    const json& b = require_object(value[i], bptr);
    const std::size_t type =
        read_enum(require_member(b, bptr, "type", "\"circle\" or \"polyline\""),
                  child(bptr, "type"), {"circle", "polyline"});
    curves.push_back(type == 0 ? read_circle(b, bptr) : read_polyline(b, bptr));
  }
  return curves;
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
                               "one of \"auto\", \"disk\", \"tube\", \"sphere\", \"mesh\""),
                child(ptr, "type"), {"auto", "disk", "tube", "sphere", "mesh"});
  engine::InitialSpec spec;
  switch (type) {
    case 0:
    case 1:
    case 2:
      check_fields(init, ptr, {"type"});
      spec.kind = type == 0 ? Kind::Auto : type == 1 ? Kind::Disk : Kind::Tube;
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

json vec3_json(const Vec3& v) {
  return json::array({v.x(), v.y(), v.z()});
}

}  // namespace

engine::Problem parse_problem(const json& doc) {
  if (!doc.is_object()) fail("", "expected a JSON object");
  check_fields(doc, "",
               {"boundaries", "initial", "vertices", "edge_length", "control", "boundary_mode",
                "energy", "sampling", "max_iterations", "time_limit", "tolerance", "seed",
                "polish"});
  engine::Problem p;
  if (doc.contains("boundaries")) p.boundaries = read_boundaries(doc["boundaries"], "/boundaries");
  if (doc.contains("initial")) p.initial = read_initial(doc["initial"], "/initial");
  if (doc.contains("vertices")) {
    p.vertices = read_int(doc["vertices"], "/vertices", kMinVertices, kMaxVertices);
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
  if (doc.contains("seed")) p.seed = read_seed(doc["seed"], "/seed");
  if (doc.contains("polish")) p.polish = read_bool(doc["polish"], "/polish");
  check_boundary_count(p);
  return p;
}

engine::Problem parse_problem_text(const std::string& text) {
  return parse_problem(parse_json_strict(text));
}

engine::Control parse_control(const json& value, const std::string& pointer) {
  return read_control(value, pointer);
}

std::vector<engine::Curve> parse_boundaries(const json& value, const std::string& pointer) {
  return read_boundaries(value, pointer);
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
      out.push_back({{"type", "polyline"}, {"points", std::move(points)}});
    }
  }
  return out;
}

json problem_to_json(const engine::Problem& problem) {
  json doc = json::object();

  doc["boundaries"] = boundaries_to_json(problem.boundaries);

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

  doc["vertices"] = problem.vertices;
  // 0 means "hold the count", which the format expresses by leaving edge_length out.
  if (problem.edge_length > 0.0) doc["edge_length"] = problem.edge_length;
  doc["control"] = control_to_json(problem.control);
  doc["boundary_mode"] = problem.boundary_mode == engine::BoundaryMode::Slide ? "slide" : "pin";
  doc["energy"] = problem.energy == engine::EnergyForm::Ecvt ? "ecvt" : "sqrt_ecvt";
  doc["sampling"] = problem.sampling == engine::Sampling::Poisson ? "poisson" : "random";
  doc["max_iterations"] = problem.max_iterations;
  if (problem.time_limit_seconds > 0.0) doc["time_limit"] = problem.time_limit_seconds;
  doc["tolerance"] = problem.tolerance;
  doc["seed"] = problem.seed;
  doc["polish"] = problem.polish;
  return doc;
}

}  // namespace plateau::protocol
