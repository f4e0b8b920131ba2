// The problem file format: round trips, defaults, and an error naming the field for every
// malformed value.
#include "plateau/protocol/problem_json.hpp"

#include "plateau/engine/errors.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

namespace {

using nlohmann::json;
using plateau::engine::Curve;
using plateau::engine::InvalidInput;
using plateau::engine::Problem;
using plateau::engine::Vec3;
using plateau::protocol::parse_problem;
using plateau::protocol::parse_problem_text;
using plateau::protocol::problem_to_json;
using plateau::protocol::ProblemError;

// The field() of the error parse_problem_text raises, or "<accepted>" when it raises none.
std::string error_field(const std::string& text) {
  try {
    parse_problem_text(text);
  } catch (const InvalidInput& e) {
    return e.field();
  }
  return "<accepted>";
}

std::string error_what(const std::string& text) {
  try {
    parse_problem_text(text);
  } catch (const InvalidInput& e) {
    return e.what();
  }
  return "<accepted>";
}

std::string doc_error_field(const json& doc) {
  try {
    parse_problem(doc);
  } catch (const InvalidInput& e) {
    return e.field();
  }
  return "<accepted>";
}

// A unit square as two triangles: an open disk the mesh validator accepts.
const char* const kSquareObj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n";

// Curve normals are renormalised on every parse, which may move the last bit.
void check_same_curve(const Curve& a, const Curve& b) {
  REQUIRE(a.kind() == b.kind());
  if (a.kind() == Curve::Kind::Circle) {
    CHECK(a.center() == b.center());
    CHECK((a.normal() - b.normal()).norm() <= 4e-16);
    CHECK(a.radius() == b.radius());
  } else {
    CHECK(a.points() == b.points());
  }
}

void check_same_problem(const Problem& a, const Problem& b) {
  REQUIRE(a.boundaries.size() == b.boundaries.size());
  for (std::size_t i = 0; i < a.boundaries.size(); ++i) {
    CAPTURE(i);
    check_same_curve(a.boundaries[i], b.boundaries[i]);
  }
  CHECK(a.initial.kind == b.initial.kind);
  CHECK(a.initial.center == b.initial.center);
  CHECK(a.initial.radius == b.initial.radius);
  CHECK(a.initial.mesh.x == b.initial.mesh.x);
  CHECK(a.initial.mesh.faces == b.initial.mesh.faces);
  CHECK(a.vertices == b.vertices);
  CHECK(a.control.kind == b.control.kind);
  CHECK(a.control.value == b.control.value);
  CHECK(a.boundary_mode == b.boundary_mode);
  CHECK(a.energy == b.energy);
  CHECK(a.sampling == b.sampling);
  CHECK(a.max_iterations == b.max_iterations);
  CHECK(a.time_limit_seconds == b.time_limit_seconds);
  CHECK(a.tolerance == b.tolerance);
  CHECK(a.seed == b.seed);
  CHECK(a.edge_length == b.edge_length);
  CHECK(a.polish == b.polish);
}

// parse -> to_json -> parse must give the same problem, and to_json must then be a fixed point.
void check_round_trip(const std::string& text) {
  CAPTURE(text);
  const Problem first = parse_problem_text(text);
  const json doc = problem_to_json(first);
  const Problem second = parse_problem(doc);
  check_same_problem(first, second);
  const Problem third = parse_problem_text(doc.dump());
  check_same_problem(first, third);
}

}  // namespace

TEST_CASE("protocol: an empty document gives the engine's defaults") {
  const Problem p = parse_problem_text("{}");
  const Problem defaults;
  check_same_problem(p, defaults);
  CHECK(p.control.kind == plateau::engine::Control::Kind::T);
  CHECK(p.control.value == 0.0);
}

TEST_CASE("protocol: problems round-trip through problem_to_json") {
  check_round_trip(R"({
    "boundaries": [
      {"type": "circle", "center": [0, 0, 0.6], "normal": [0, 0, 1], "radius": 1.1854652182},
      {"type": "circle", "center": [0.1, -2e-3, -0.6], "normal": [0.3, 0.4, 1.2], "radius": 1.25}
    ],
    "initial": {"type": "tube"}, "vertices": 1000, "control": {"t": -0.25},
    "boundary_mode": "pin", "energy": "sqrt_ecvt", "sampling": "random",
    "max_iterations": 123, "time_limit": 2.5, "tolerance": 3e-9,
    "seed": 18446744073709551615})");
  check_round_trip(R"({"boundaries": [{"type": "circle", "center": [0, 0, 0],
    "normal": [0, 0, 1], "radius": 1}], "edge_length": 0.0731, "polish": false})");
  check_round_trip(R"({"boundaries": [{"type": "polyline",
    "points": [[1, 0, 0], [0, 1, 0.2], [-1, 0, 0], [0, -1, -0.2]]}],
    "initial": {"type": "disk"}, "control": {"volume": 2.0943951023931953}})");
  check_round_trip(R"({"initial": {"type": "sphere", "center": [1, 2, 3], "radius": 0.5},
                       "control": {"pressure": -4}})");
  check_round_trip(R"({"initial": {"type": "sphere"}, "control": {"t": "auto"}})");
  check_round_trip(R"({"boundaries": [], "initial": {"type": "auto"}, "seed": 0})");
  check_round_trip(
      json{{"initial", {{"type", "mesh"}, {"format", "obj"}, {"data", kSquareObj}}}}.dump());
}

TEST_CASE("protocol: edge_length and polish reach the problem, and absent the count is held and polished") {
  const Problem held = parse_problem_text(R"({"vertices": 640})");
  CHECK(held.vertices == 640);
  CHECK(held.edge_length == 0.0);  // 0: hold the count (problem.hpp)
  CHECK(held.polish);              // on by default, for batch work
  const Problem sized = parse_problem_text(R"({"edge_length": 0.08, "polish": false})");
  CHECK(sized.edge_length == 0.08);
  CHECK_FALSE(sized.polish);
  CHECK(parse_problem_text(R"({"polish": true})").polish);
  // Written back: edge_length only when set, polish always.
  CHECK_FALSE(problem_to_json(held).contains("edge_length"));
  CHECK(problem_to_json(held)["polish"] == true);
  CHECK(problem_to_json(sized)["edge_length"] == 0.08);
  CHECK(problem_to_json(sized)["polish"] == false);
}

TEST_CASE("protocol: parsed values reach the problem") {
  const Problem p = parse_problem_text(R"({
    "boundaries": [{"type": "circle", "center": [1, 2, 3], "normal": [0, 0, 2], "radius": 1.5},
                   {"type": "polyline", "points": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}],
    "initial": {"type": "auto"}, "vertices": 1e3, "control": {"volume": 2.0944},
    "boundary_mode": "pin", "max_iterations": 50.0, "time_limit": 10, "tolerance": 1e-6,
    "seed": 42})");
  REQUIRE(p.boundaries.size() == 2);
  CHECK(p.boundaries[0].kind() == Curve::Kind::Circle);
  CHECK(p.boundaries[0].center() == Vec3(1, 2, 3));
  CHECK(p.boundaries[0].normal() == Vec3(0, 0, 1));  // normalised
  CHECK(p.boundaries[0].radius() == 1.5);
  CHECK(p.boundaries[1].kind() == Curve::Kind::Polyline);
  CHECK(p.boundaries[1].points().size() == 3);
  CHECK(p.vertices == 1000);  // 1e3 is an integer, as in JSON Schema
  CHECK(p.control.kind == plateau::engine::Control::Kind::Volume);
  CHECK(p.control.value == 2.0944);
  CHECK(p.boundary_mode == plateau::engine::BoundaryMode::Pin);
  CHECK(p.max_iterations == 50);
  CHECK(p.time_limit_seconds == 10.0);
  CHECK(p.tolerance == 1e-6);
  CHECK(p.seed == 42);
}

TEST_CASE("protocol: every malformed field is reported at its JSON pointer") {
  struct Case {
    const char* text;
    const char* field;
  };
  // One circle and one polyline that are valid, for cases that break something else.
  const std::vector<Case> cases = {
      // the document
      {"[]", ""},
      {"42", ""},
      {"{\"foo\": 1}", "/foo"},
      {"{\"a/b~c\": 1}", "/a~1b~0c"},
      // vertices
      {"{\"vertices\": 19}", "/vertices"},
      {"{\"vertices\": 2000001}", "/vertices"},
      {"{\"vertices\": 100.5}", "/vertices"},
      {"{\"vertices\": \"1000\"}", "/vertices"},
      {"{\"vertices\": true}", "/vertices"},
      {"{\"vertices\": null}", "/vertices"},
      // boundaries
      {"{\"boundaries\": {}}", "/boundaries"},
      {"{\"boundaries\": [1]}", "/boundaries/0"},
      {"{\"boundaries\": [{}]}", "/boundaries/0/type"},
      {"{\"boundaries\": [{\"type\": \"square\"}]}", "/boundaries/0/type"},
      {"{\"boundaries\": [{\"type\": 1}]}", "/boundaries/0/type"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,0], \"normal\": [0,0,1]}]}",
       "/boundaries/0/radius"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"normal\": [0,0,1], \"radius\": 1}]}",
       "/boundaries/0/center"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,0], \"radius\": 1}]}",
       "/boundaries/0/normal"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,0], \"normal\": [0,0,1], "
       "\"radius\": 0}]}",
       "/boundaries/0/radius"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,0], \"normal\": [0,0,1], "
       "\"radius\": -1}]}",
       "/boundaries/0/radius"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,0], \"normal\": [0,0,1], "
       "\"radius\": \"1\"}]}",
       "/boundaries/0/radius"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,0], \"normal\": [0,0,1], "
       "\"radius\": 1e300}]}",
       "/boundaries/0/radius"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,0], \"normal\": [0,0,0], "
       "\"radius\": 1}]}",
       "/boundaries/0/normal"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,0], \"normal\": [0,1], "
       "\"radius\": 1}]}",
       "/boundaries/0/normal"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,\"a\"], \"normal\": [0,0,1], "
       "\"radius\": 1}]}",
       "/boundaries/0/center"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,1e308], \"normal\": [0,0,1], "
       "\"radius\": 1}]}",
       "/boundaries/0/center"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,0], \"normal\": [0,0,1], "
       "\"radius\": 1, \"points\": []}]}",
       "/boundaries/0/points"},
      {"{\"boundaries\": [{\"type\": \"polyline\"}]}", "/boundaries/0/points"},
      {"{\"boundaries\": [{\"type\": \"polyline\", \"points\": []}]}", "/boundaries/0/points"},
      {"{\"boundaries\": [{\"type\": \"polyline\", \"points\": [[0,0,0],[1,0,0]]}]}",
       "/boundaries/0/points"},
      {"{\"boundaries\": [{\"type\": \"polyline\", \"points\": {\"0\": [0,0,0]}}]}",
       "/boundaries/0/points"},
      {"{\"boundaries\": [{\"type\": \"polyline\", \"points\": "
       "[[0,0,0],[1,0,0],[1,0,0],[0,1,0]]}]}",
       "/boundaries/0/points/2"},
      {"{\"boundaries\": [{\"type\": \"polyline\", \"points\": "
       "[[0,0,0],[1,0,0],[0,1,0],[0,0,0]]}]}",
       "/boundaries/0/points/3"},
      {"{\"boundaries\": [{\"type\": \"polyline\", \"points\": [[0,0,0],[1,0,0],[2,0,0]]}]}",
       "/boundaries/0/points"},
      {"{\"boundaries\": [{\"type\": \"polyline\", \"points\": [[0,0,0],[1,2],[0,1,0]]}]}",
       "/boundaries/0/points/1"},
      {"{\"boundaries\": [{\"type\": \"polyline\", \"points\": [[0,0,0],null,[0,1,0]]}]}",
       "/boundaries/0/points/1"},
      {"{\"boundaries\": [{\"type\": \"polyline\", \"points\": [[0,0,0],[1,0,0],[0,1,0,0]]}]}",
       "/boundaries/0/points/2"},
      {"{\"boundaries\": [{\"type\": \"polyline\", \"points\": [[0,0,0],[1,0,0],[0,1,0]], "
       "\"radius\": 1}]}",
       "/boundaries/0/radius"},
      {"{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,0], \"normal\": [0,0,1], "
       "\"radius\": 1}, {\"type\": \"polyline\", \"points\": [[0,0,0],[1,0,0],[0,1,0],"
       "[1,1,\"x\"]]}]}",
       "/boundaries/1/points/3"},
      // initial
      {"{\"initial\": \"auto\"}", "/initial"},
      {"{\"initial\": {}}", "/initial/type"},
      {"{\"initial\": {\"type\": \"cube\"}}", "/initial/type"},
      {"{\"initial\": {\"type\": \"auto\", \"radius\": 1}}", "/initial/radius"},
      {"{\"initial\": {\"type\": \"sphere\", \"radius\": 0}}", "/initial/radius"},
      {"{\"initial\": {\"type\": \"sphere\", \"radus\": 1}}", "/initial/radus"},
      {"{\"initial\": {\"type\": \"sphere\", \"center\": [0, 0]}}", "/initial/center"},
      {"{\"initial\": {\"type\": \"mesh\", \"data\": \"\"}}", "/initial/format"},
      {"{\"initial\": {\"type\": \"mesh\", \"format\": \"stl\", \"data\": \"\"}}",
       "/initial/format"},
      {"{\"initial\": {\"type\": \"mesh\", \"format\": \"obj\"}}", "/initial/data"},
      {"{\"initial\": {\"type\": \"mesh\", \"format\": \"obj\", \"data\": 5}}", "/initial/data"},
      // control
      {"{\"control\": 1}", "/control"},
      {"{\"control\": {}}", "/control"},
      {"{\"control\": {\"t\": 1, \"volume\": 2}}", "/control"},
      {"{\"control\": {\"x\": 1}}", "/control/x"},
      {"{\"control\": {\"t\": \"fast\"}}", "/control/t"},
      {"{\"control\": {\"t\": null}}", "/control/t"},
      {"{\"control\": {\"pressure\": \"1\"}}", "/control/pressure"},
      {"{\"control\": {\"volume\": 0}}", "/control/volume"},
      {"{\"control\": {\"volume\": -2}}", "/control/volume"},
      {"{\"control\": {\"volume\": 1e-30}}", "/control/volume"},
      {"{\"control\": {\"volume\": 1e30}}", "/control/volume"},
      {"{\"control\": {\"pressure\": -1e10}}", "/control/pressure"},
      {"{\"control\": {\"t\": 1e10}}", "/control/t"},
      {"{\"initial\": {\"type\": \"sphere\", \"radius\": 1e-300}}", "/initial/radius"},
      // options
      {"{\"boundary_mode\": \"glide\"}", "/boundary_mode"},
      {"{\"boundary_mode\": 0}", "/boundary_mode"},
      {"{\"energy\": \"sqrt\"}", "/energy"},
      {"{\"sampling\": \"grid\"}", "/sampling"},
      {"{\"max_iterations\": 0}", "/max_iterations"},
      {"{\"max_iterations\": 3000000000}", "/max_iterations"},
      {"{\"time_limit\": 0}", "/time_limit"},
      {"{\"time_limit\": -1}", "/time_limit"},
      {"{\"tolerance\": 0}", "/tolerance"},
      {"{\"tolerance\": \"1e-7\"}", "/tolerance"},
      {"{\"seed\": -1}", "/seed"},
      {"{\"seed\": 1.5}", "/seed"},
      {"{\"seed\": 18446744073709551616}", "/seed"},
      // density and polish
      {"{\"edge_length\": 0}", "/edge_length"},
      {"{\"edge_length\": -0.1}", "/edge_length"},
      {"{\"edge_length\": 1e10}", "/edge_length"},
      {"{\"edge_length\": \"0.1\"}", "/edge_length"},
      {"{\"edge_length\": null}", "/edge_length"},
      {"{\"polish\": 1}", "/polish"},
      {"{\"polish\": \"yes\"}", "/polish"},
      {"{\"polish\": null}", "/polish"},
      // how many boundaries each initial surface spans
      {"{\"initial\": {\"type\": \"disk\"}}", "/boundaries"},
      {"{\"initial\": {\"type\": \"tube\"}, \"boundaries\": [{\"type\": \"circle\", "
       "\"center\": [0,0,0], \"normal\": [0,0,1], \"radius\": 1}]}",
       "/boundaries"},
      {"{\"initial\": {\"type\": \"sphere\"}, \"boundaries\": [{\"type\": \"circle\", "
       "\"center\": [0,0,0], \"normal\": [0,0,1], \"radius\": 1}]}",
       "/boundaries"},
      // syntax: the document as a whole
      {"", ""},
      {"{\"vertices\": }", ""},
      {"{\"vertices\": 100,}", ""},
      {"{\"seed\": 1e400}", ""},
      {"{\"vertices\": 100} x", ""},
      {"{\"vertices\": 100, \"vertices\": 200}", "/vertices"},
      {"{\"control\": {\"t\": 1, \"t\": 2}}", "/control/t"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.text);
    CHECK(error_field(c.text) == c.field);
  }
}

TEST_CASE("protocol: errors are ProblemErrors whose message says what was expected") {
  CHECK(error_what("{\"control\": {\"volume\": -1}}") ==
        "/control/volume: expected a positive number");
  CHECK(error_what("{\"boundaries\": [{\"type\": \"circle\", \"center\": [0,0,0], \"normal\": "
                   "[0,0,1], \"radius\": 1}, {\"type\": \"polyline\", \"points\": [[0,0,0],"
                   "[1,0,0],[0,1,0],[1,1]]}]}") ==
        "/boundaries/1/points/3: expected an array of 3 finite numbers");
  CHECK(error_what("{\"vertices\": 5}") == "/vertices: expected an integer between 20 and 2000000");
  CHECK(error_what("{\"foo\": 1}") == "/foo: unknown field");
  CHECK(error_what("{\"boundary_mode\": \"x\"}") ==
        "/boundary_mode: expected \"slide\" or \"pin\"");
  CHECK(error_what("{\"sampling\": 1}") == "/sampling: expected \"poisson\" or \"random\"");
  CHECK(error_what("{\"initial\": {\"type\": \"x\"}}") ==
        "/initial/type: expected one of \"auto\", \"disk\", \"tube\", \"sphere\", \"mesh\", \"band\"");
  CHECK(error_what("{\"control\": {}}") ==
        "/control: expected exactly one of \"t\", \"pressure\", \"volume\"");
  CHECK(error_what("{\"control\": {\"t\": []}}") ==
        "/control/t: expected a finite number or \"auto\"");
  try {
    parse_problem_text("{\"tolerance\": -1}");
    FAIL("accepted a negative tolerance");
  } catch (const ProblemError& e) {
    CHECK(e.field() == "/tolerance");
    CHECK(e.message() == "expected a positive number");
  }
}

TEST_CASE("protocol: malformed JSON names the byte where parsing stopped") {
  // The position is nlohmann's count of bytes read: 12, `{"seed": 1,x`, when `x` fails to start
  // a key.
  const std::string what = error_what("{\"seed\": 1,x}");
  CHECK(what.rfind("malformed JSON at byte 12: ", 0) == 0);
  // Number overflow is reported by nlohmann without a position; ours still has one.
  CHECK(error_what("{\"seed\": 1e400}").find("malformed JSON at byte ") == 0);
  CHECK(error_what("{\"seed\": 1e400}").find("1e400") != std::string::npos);
}

TEST_CASE("protocol: non-finite numbers in a document built in code are rejected") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const json circle = {{"type", "circle"}, {"normal", {0, 0, 1}}, {"radius", 1}};
  json c1 = circle;
  c1["center"] = {0.0, nan, 0.0};
  CHECK(doc_error_field(json{{"boundaries", json::array({c1})}}) == "/boundaries/0/center");
  json c2 = circle;
  c2["center"] = {0, 0, 0};
  c2["radius"] = inf;
  CHECK(doc_error_field(json{{"boundaries", json::array({c2})}}) == "/boundaries/0/radius");
  CHECK(doc_error_field(json{{"control", {{"volume", nan}}}}) == "/control/volume");
  CHECK(doc_error_field(json{{"control", {{"t", -inf}}}}) == "/control/t");
  CHECK(doc_error_field(json{{"control", {{"pressure", nan}}}}) == "/control/pressure");
  CHECK(doc_error_field(json{{"tolerance", inf}}) == "/tolerance");
  CHECK(doc_error_field(json{{"time_limit", nan}}) == "/time_limit");
  CHECK(doc_error_field(json{{"vertices", nan}}) == "/vertices");
  CHECK(doc_error_field(json{{"seed", inf}}) == "/seed");
}

TEST_CASE("protocol: a tiny but non-zero circle normal is normalised, not rejected") {
  const Problem p = parse_problem_text(R"({"boundaries": [{"type": "circle", "center": [0,0,0],
      "normal": [0, 1e-200, 0], "radius": 1}]})");
  CHECK(p.boundaries[0].normal() == Vec3(0, 1, 0));
}

TEST_CASE("protocol: a mesh initial surface is read, validated and written back as OBJ") {
  const std::string off = "OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n";
  const std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\n"
      "property double z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n";
  const std::vector<std::pair<const char*, std::string>> inputs = {
      {"obj", kSquareObj}, {"off", off}, {"ply", ply}};
  for (const auto& [format, data] : inputs) {
    CAPTURE(format);
    const Problem p =
        parse_problem(json{{"initial", {{"type", "mesh"}, {"format", format}, {"data", data}}}});
    CHECK(p.initial.kind == plateau::engine::InitialSpec::Kind::Mesh);
    CHECK(p.initial.mesh.num_vertices() == 4);
    CHECK(p.initial.mesh.num_faces() == 2);
    const json back = problem_to_json(p);
    CHECK(back["initial"]["format"] == "obj");
    const Problem again = parse_problem(back);
    CHECK(again.initial.mesh.x == p.initial.mesh.x);
    CHECK(again.initial.mesh.faces == p.initial.mesh.faces);
  }
}

TEST_CASE("protocol: vertices beside a mesh asks for a resampling, and round-trips") {
  const json mesh = {{"type", "mesh"}, {"format", "obj"}, {"data", kSquareObj}};
  const Problem kept = parse_problem(json{{"initial", mesh}});
  CHECK(kept.initial.mesh_vertices == 0);
  CHECK_FALSE(problem_to_json(kept).contains("vertices"));
  CHECK(parse_problem(problem_to_json(kept)).initial.mesh_vertices == 0);
  const Problem resampled = parse_problem(json{{"initial", mesh}, {"vertices", 500}});
  CHECK(resampled.initial.mesh_vertices == 500);
  CHECK(problem_to_json(resampled)["vertices"] == 500);
  CHECK(parse_problem(problem_to_json(resampled)).initial.mesh_vertices == 500);
  // A generated surface's count is not a resampling.
  CHECK(parse_problem(json{{"vertices", 500}}).initial.mesh_vertices == 0);
}

TEST_CASE("protocol: bad mesh data is reported under /initial/data") {
  const std::vector<std::pair<const char*, std::string>> cases = {
      {"obj", ""},
      {"obj", "this is not a mesh\n"},
      {"obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n"},                    // index out of range
      {"obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n"},           // zero-area face
      {"obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nf 1 2 3\n"},  // unused vertex
      {"off", "OFF\n3 1 0\n0 0 0\n1 0 0\n"},
      {"ply", "ply\nformat ascii 1.0\nend_header\n"},
  };
  for (const auto& [format, data] : cases) {
    CAPTURE(format);
    CAPTURE(data);
    const std::string field =
        doc_error_field(json{{"initial", {{"type", "mesh"}, {"format", format}, {"data", data}}}});
    CHECK(field.rfind("/initial/data", 0) == 0);
  }
  CHECK(
      doc_error_field(json{{"initial", {{"type", "mesh"}, {"format", "obj"}, {"data", kSquareObj}}},
                           {"boundaries", json::array({{{"type", "circle"},
                                                        {"center", {0, 0, 0}},
                                                        {"normal", {0, 0, 1}},
                                                        {"radius", 1}}})}}) == "/boundaries");
}

TEST_CASE("protocol: the limits of the format are accepted at their edges") {
  CHECK(parse_problem_text("{\"vertices\": 20}").vertices == 20);
  CHECK(parse_problem_text("{\"vertices\": 2000000}").vertices == 2000000);
  CHECK(parse_problem_text("{\"max_iterations\": 1}").max_iterations == 1);
  CHECK(parse_problem_text("{\"seed\": 0}").seed == 0);
  const double pi = std::acos(-1.0);
  json many = json::array();
  for (int i = 0; i < plateau::protocol::kMaxPolylinePoints; ++i) {
    const double s = 2 * pi * i / plateau::protocol::kMaxPolylinePoints;
    many.push_back({std::cos(s), std::sin(s), 0.0});
  }
  const auto polyline = [](const json& points) {
    return json{{"boundaries", json::array({{{"type", "polyline"}, {"points", points}}})}};
  };
  CHECK(parse_problem(polyline(many)).boundaries[0].points().size() ==
        static_cast<std::size_t>(plateau::protocol::kMaxPolylinePoints));
  many.push_back({0.5, 0.5, 0.0});
  CHECK(doc_error_field(polyline(many)) == "/boundaries/0/points");
}

TEST_CASE("protocol: every example problem parses") {
  const std::filesystem::path dir = std::filesystem::path(PLATEAU_SOURCE_DIR) / "examples";
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".json") continue;
    CAPTURE(entry.path().string());
    std::ifstream in(entry.path());
    std::stringstream text;
    text << in.rdbuf();
    ++count;
    CHECK_NOTHROW(parse_problem_text(text.str()));
  }
  CHECK(count >= 4);

  // The catenoid example is the one docs/METHOD.md section 6 measures: rings of radius cosh(0.6).
  std::ifstream in(dir / "catenoid.json");
  std::stringstream text;
  text << in.rdbuf();
  const Problem p = parse_problem_text(text.str());
  REQUIRE(p.boundaries.size() == 2);
  for (const Curve& c : p.boundaries) {
    CHECK(c.radius() == doctest::Approx(std::cosh(0.6)).epsilon(1e-10));
    CHECK(std::abs(c.center().z()) == doctest::Approx(0.6));
  }
}
