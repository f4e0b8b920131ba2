// JSON Schemas: the documents the C++ code writes validate against protocol/schema/
// (ajv, draft 2020-12, through tests/tools/validate_schema.mjs), the documents it rejects are
// rejected by the schemas too, and the problem schema names exactly the parser's fields.
#include "plateau/protocol/job_json.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/process.hpp"
#include "support/temp_dir.hpp"
#include "plateau/protocol/messages.hpp"
#include "plateau/protocol/problem_json.hpp"
#include "plateau/protocol/report_json.hpp"

#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
namespace pp = plateau::protocol;
using plateau::test::read_file;
using plateau::test::TempDir;
using nlohmann::json;
using plateau::engine::Control;
using plateau::engine::Curve;
using plateau::engine::Vec3;

const fs::path kSchemaDir = fs::path(PLATEAU_SOURCE_DIR) / "protocol" / "schema";

// Validates documents against one schema with ajv; `valid` says what every document must be.
// A failure names each document that did not meet the expectation, with ajv's errors.
void check_schema(const std::string& schema, const std::vector<json>& docs, bool valid) {
  REQUIRE_FALSE(docs.empty());
  TempDir dir("plateau-schema");
  {
    std::ofstream out(dir / "docs.jsonl");
    for (const json& d : docs) out << d.dump() << '\n';
  }
  const std::string command = "node '" PLATEAU_SOURCE_DIR "/tests/tools/validate_schema.mjs' '" +
                              schema + "' '" + (dir / "docs.jsonl").string() + "'" +
                              (valid ? "" : " --invalid") + " >'" + (dir / "out").string() +
                              "' 2>'" + (dir / "err").string() + "'";
  const int status = std::system(command.c_str());
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  const std::string out = read_file(dir / "out");
  const std::string err = read_file(dir / "err");
  CAPTURE(schema);
  CAPTURE(valid);
  INFO(err);
  // 3: web/node_modules is missing; that is a failure of the set-up, never a skip.
  REQUIRE_MESSAGE(code != 3, "ajv is not installed: run npm ci --prefix web");
  // Name the documents that did not meet the expectation.
  std::istringstream lines(out);
  std::string line;
  int reports = 0;
  while (std::getline(lines, line)) {
    const json r = json::parse(line);
    const std::size_t index = r["line"].get<std::size_t>() - 1;
    CAPTURE(docs.at(index).dump().substr(0, 400));
    CAPTURE(line);
    CHECK(r["valid"] == valid);
    ++reports;
  }
  CHECK(reports == static_cast<int>(docs.size()));
  CHECK(code == 0);
}

json parse_file(const fs::path& path) { return json::parse(read_file(path)); }

plateau::engine::Problem sample_problem() {
  plateau::engine::Problem p;
  p.boundaries = {Curve::circle(Vec3(0, 0, 0.6), Vec3::UnitZ(), 1.2),
                  Curve::polyline({Vec3(1, 0, -0.6), Vec3(0, 1, -0.5), Vec3(-1, 0, -0.6),
                                   Vec3(0, -1, -0.7)})};
  p.vertices = 1500;
  p.control = {Control::Kind::Volume, 2.5};
  p.time_limit_seconds = 30.0;
  p.seed = 18446744073709551615ULL;
  p.edge_length = 0.05;  // written only when set
  p.tolerance = 1e-6;     // written only when set (the old scaled-gradient test)
  p.polish = false;
  return p;
}

// Problems with every free-boundary, cable, cluster and process field. A cluster takes no control, so the fields of the
// sample problems together name every field the parser accepts.
std::vector<plateau::engine::Problem> free_boundary_problems() {
  using plateau::engine::Surface;
  std::vector<plateau::engine::Problem> out;
  plateau::engine::Problem bubble;
  bubble.surface_boundaries.push_back(
      {Surface::plane(Vec3(0, 0, 0), Vec3(0, 0, 1)), Vec3(0, 0, 0), 1.3});
  bubble.control = {Control::Kind::Volume, 2.0943951024};
  out.push_back(bubble);
  plateau::engine::Problem on_sphere;
  on_sphere.surface_boundaries.push_back({Surface::sphere(Vec3(0, 0, -2), 2.0), Vec3(0, 0, 0), 0.5});
  out.push_back(on_sphere);
  plateau::engine::Problem on_cylinder;
  on_cylinder.surface_boundaries.push_back(
      {Surface::cylinder(Vec3(0, 0, 0), Vec3(0, 1, 0), 0.5), Vec3(0, 0, 1), 0.3});
  out.push_back(on_cylinder);
  plateau::engine::Problem frame;
  frame.cables = {{Vec3(1, 1, 0), Vec3(0, 1, 0), 1.2}};
  frame.boundaries = {
      Curve::polyline({Vec3(0, 1, 0), Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(1, 1, 0)}, false)};
  out.push_back(frame);
  plateau::engine::Problem cluster;
  cluster.bodies = {{Vec3(-0.4, 0, 0), 0.0, {plateau::engine::BodyControl::Kind::Volume, 1.0}},
                    {Vec3(0.4, 0, 0), 0.7, {plateau::engine::BodyControl::Kind::Pressure, 3.0}}};
  cluster.support = Surface::plane(Vec3(0, 0, -0.3), Vec3(0, 0, 1));
  out.push_back(cluster);
  plateau::engine::Problem process;
  process.boundaries = {Curve::circle(Vec3(0, 0, 0.4), Vec3::UnitZ(), 1.0),
                        Curve::circle(Vec3(0, 0, -0.4), Vec3::UnitZ(), 1.0)};
  process.process = plateau::engine::BoundaryProcess{
      {Curve::circle(Vec3(0, 0, 0.6), Vec3::UnitZ(), 1.0),
       Curve::circle(Vec3(0, 0, -0.6), Vec3::UnitZ(), 1.0)},
      3};
  out.push_back(process);
  plateau::engine::Problem sweep;  // stability, forces in units and a sweep
  sweep.boundaries = {Curve::circle(Vec3(0, 0, 0), Vec3::UnitZ(), 1.0)};
  sweep.stability = true;
  sweep.units = plateau::engine::Units{plateau::engine::Units::Length::Millimetre, 0.07};
  sweep.sweep = plateau::engine::Sweep{plateau::engine::Sweep::Kind::Volume, 0.5, 4.0, 14,
                                       plateau::engine::AtBranchEnd::Continue};
  out.push_back(sweep);
  return out;
}

std::vector<pp::ClientMessage> sample_client_messages() {
  pp::StartMessage start;
  start.problem = sample_problem();
  start.options.frame_format = pp::FrameFormat::Glb;
  pp::StartMessage sphere;
  sphere.problem.initial.kind = plateau::engine::InitialSpec::Kind::Sphere;
  sphere.problem.initial.radius = 2.0;
  sphere.problem.control = {Control::Kind::TAuto, 0.0};
  pp::SetBoundariesMessage boundaries;
  boundaries.boundaries = sample_problem().boundaries;
  pp::StartMessage cluster;
  cluster.problem = free_boundary_problems()[4];
  pp::StartMessage frame;
  frame.problem = free_boundary_problems()[3];
  pp::StartMessage process;
  process.problem = free_boundary_problems()[5];
  return {start,
          sphere,
          cluster,
          frame,
          process,
          pp::SetControlMessage{Control{Control::Kind::T, -0.5}, {}, {}},
          pp::SetControlMessage{Control{Control::Kind::TAuto, 0.0}, {}, {}},
          pp::SetControlMessage{Control{Control::Kind::Pressure, 2.0}, {}, {}},
          pp::SetControlMessage{std::nullopt,
                                {{plateau::engine::BodyControl::Kind::Volume, 1.5},
                                 {plateau::engine::BodyControl::Kind::Pressure, 3.0}},
                                {}},
          pp::SetControlMessage{std::nullopt, {}, {1.25, 2.0}},
          boundaries,
          pp::SetVerticesMessage{20},
          pp::PauseMessage{},
          pp::ResumeMessage{},
          pp::StepMessage{5},
          pp::StopMessage{},
          pp::ExportMessage{pp::ExportFormat::Stl},
          pp::PingMessage{"abc"}};
}

json sample_report() {
  plateau::engine::SolveResult result;
  result.model = plateau::test::free_model(plateau::test::icosphere(2, 1.0));
  result.status.iteration = 50;
  result.status.area = 12.5;
  result.status.grad_norm = std::numeric_limits<double>::infinity();  // null in the report
  result.reason = plateau::engine::StopReason::Stalled;
  result.message = "line search stalled";
  result.status.splits = 7;
  result.status.collapses = 2;
  plateau::engine::PolishResult polish;
  polish.iterations = 40;
  polish.residual_before = 0.3;
  polish.residual = 2e-6;
  polish.scaled_residual = std::nan("");  // null in the report
  polish.message = "converged";
  result.polish = polish;
  result.status.orientable = false;
  result.bodies = {{1.0, 1.0, 4.1}, {0.5, 0.5, std::nan("")}};
  result.cables = {{1.2, 1.2, 0.61}};
  result.contacts = {{0, 90.1, 89.0, 91.0}};
  result.events = {{12, "the film became two-sided (orientable)",
                    plateau::engine::SolverEvent::Kind::Topology, 642, 642},
                   {30, "642 -> 700 vertices", plateau::engine::SolverEvent::Kind::VertexCount, 642, 700}};
  pp::ReportExtras extras;
  extras.version = "0.1.0";
  extras.mesh_file = "out.glb";
  extras.vertex_mean_curvature = true;
  return pp::make_report(result, extras);
}

// The report of a boundary process: every step's status, events with their step.
json sample_process_report() {
  plateau::engine::ProcessResult process;
  process.result.model = plateau::test::free_model(plateau::test::icosphere(1, 1.0));
  process.result.events = {{12, "the film became two-sided (orientable)",
                            plateau::engine::SolverEvent::Kind::Topology, 162, 162}};
  process.step_of_event = {2};
  process.steps_done = 3;
  process.per_step.resize(4);
  process.per_step[1].grad_norm = std::numeric_limits<double>::infinity();  // null
  process.per_step[0].orientable = false;
  return pp::make_report(process, 3);
}

}  // namespace

TEST_CASE("schema: every schema is draft 2020-12 with an id, and objects are closed") {
  int count = 0;
  for (const auto& entry : fs::directory_iterator(kSchemaDir)) {
    CAPTURE(entry.path().string());
    const json schema = parse_file(entry.path());
    CHECK(schema["$schema"] == "https://json-schema.org/draft/2020-12/schema");
    CHECK(schema["$id"].get<std::string>().find(entry.path().filename().string()) !=
          std::string::npos);
    ++count;
  }
  CHECK(count == 5);
  const json problem = parse_file(kSchemaDir / "problem.schema.json");
  CHECK(problem["additionalProperties"] == false);
}

TEST_CASE("schema: the problem schema names exactly the fields the parser accepts") {
  plateau::engine::Problem p = sample_problem();
  const json written = pp::problem_to_json(p);  // every field, time_limit included
  std::set<std::string> parser_fields;
  for (const auto& item : written.items()) parser_fields.insert(item.key());
  // bodies, support and process are written only by problems that have them.
  for (const plateau::engine::Problem& q : free_boundary_problems()) {
    const json doc = pp::problem_to_json(q);
    for (const auto& item : doc.items()) parser_fields.insert(item.key());
  }
  std::set<std::string> schema_fields;
  const json schema = parse_file(kSchemaDir / "problem.schema.json");
  for (const auto& item : schema["properties"].items()) schema_fields.insert(item.key());
  CHECK(schema_fields == parser_fields);
  // And the parser rejects a field the schema does not have.
  CHECK_THROWS_AS(pp::parse_problem(json{{"edge_lengths", 0.1}}), pp::ProblemError);
}

TEST_CASE("schema: example problems and written problems are valid") {
  std::vector<json> docs;
  for (const auto& entry : fs::directory_iterator(fs::path(PLATEAU_SOURCE_DIR) / "examples")) {
    if (entry.path().extension() != ".json") continue;
    const json doc = parse_file(entry.path());
    docs.push_back(doc);
  }
  REQUIRE(docs.size() >= 4);
  docs.push_back(pp::problem_to_json(sample_problem()));
  docs.push_back(pp::problem_to_json(plateau::engine::Problem{}));
  plateau::engine::Problem mesh_problem;
  mesh_problem.initial.kind = plateau::engine::InitialSpec::Kind::Mesh;
  mesh_problem.initial.mesh = plateau::test::hex_patch(2, 1.0);
  docs.push_back(pp::problem_to_json(mesh_problem));
  docs.push_back(json::object());
  for (const plateau::engine::Problem& q : free_boundary_problems()) docs.push_back(pp::problem_to_json(q));
  // Every document here must also parse in C++: the schema may not be stricter than the parser.
  for (const json& d : docs) CHECK_NOTHROW(pp::parse_problem(d));
  check_schema("problem.schema.json", docs, true);
}

TEST_CASE("schema: problems the parser rejects are rejected by the schema") {
  const json circle = {{"type", "circle"}, {"center", {0, 0, 0}}, {"normal", {0, 0, 1}},
                       {"radius", 1}};
  const auto with_boundary = [](const json& b) { return json{{"boundaries", json::array({b})}}; };
  const json plane = {{"type", "plane"}, {"point", {0, 0, 0}}, {"normal", {0, 0, 1}}};
  const json on_surface = {{"type", "on_surface"}, {"surface", plane}, {"center", {0, 0, 0}}, {"radius", 1.3}};
  const json open_sides = {{"type", "polyline"}, {"closed", false},
                           {"points", {{0, 1, 0}, {0, 0, 0}, {1, 0, 0}, {1, 1, 0}}}};
  const json cable = {{"type", "cable"}, {"from", {1, 1, 0}}, {"to", {0, 1, 0}}, {"length", 1.2}};
  json cable_extra = cable;
  cable_extra["tension"] = 1;
  const json body = {{"center", {0, 0, 0}}, {"volume", 1}};
  const auto patch = [&circle](const char* key, const json& value) {
    json b = circle;
    b[key] = value;
    return b;
  };
  const std::vector<json> docs = {
      json::array(),
      json{{"foo", 1}},
      json{{"vertices", 19}},
      json{{"vertices", 2000001}},
      json{{"vertices", 100.5}},
      json{{"vertices", "1000"}},
      json{{"boundaries", json::object()}},
      json{{"boundaries", json::array({1})}},
      with_boundary(json{{"type", "square"}}),
      with_boundary(patch("radius", 0)),
      with_boundary(patch("radius", -1)),
      with_boundary(patch("radius", 1e300)),
      with_boundary(patch("normal", {0, 0, 0})),
      with_boundary(patch("normal", {0, 1})),
      with_boundary(patch("center", {0, 0, 1e10})),
      with_boundary(patch("points", json::array())),
      with_boundary(json{{"type", "polyline"}, {"points", {{0, 0, 0}, {1, 0, 0}}}}),
      with_boundary(json{{"type", "polyline"}}),
      json{{"initial", "auto"}},
      json{{"initial", {{"type", "cube"}}}},
      json{{"initial", {{"type", "auto"}, {"radius", 1}}}},
      json{{"initial", {{"type", "sphere"}, {"radius", 0}}}},
      json{{"initial", {{"type", "mesh"}, {"format", "stl"}, {"data", ""}}}},
      json{{"initial", {{"type", "mesh"}, {"format", "obj"}}}},
      json{{"initial", {{"type", "disk"}}}},  // no boundary for the disk
      json{{"initial", {{"type", "tube"}}, {"boundaries", json::array({circle})}}},
      json{{"initial", {{"type", "sphere"}}, {"boundaries", json::array({circle})}}},
      json{{"boundaries", json::array({circle, circle, circle})}},  // auto spans at most 2
      json{{"control", json::object()}},
      json{{"control", {{"t", 1}, {"volume", 2}}}},
      json{{"control", {{"t", "fast"}}}},
      json{{"control", {{"volume", 0}}}},
      json{{"control", {{"volume", 1e30}}}},
      json{{"control", {{"pressure", -1e10}}}},
      json{{"boundary_mode", "glide"}},
      json{{"energy", "sqrt"}},
      json{{"sampling", "grid"}},
      json{{"max_iterations", 0}},
      json{{"max_iterations", 3000000000LL}},
      json{{"time_limit", 0}},
      json{{"tolerance", -1}},
      json{{"seed", -1}},
      json{{"seed", 1.5}},
      json{{"edge_length", 0}},
      json{{"edge_length", -0.1}},
      json{{"edge_length", "0.1"}},
      json{{"edge_length", 1e10}},
      json{{"polish", 1}},
      json{{"polish", "true"}},
      json{{"polish", nullptr}},
      // What the schema can express of the free-boundary, cable, cluster and process fields.
      with_boundary(json{{"type", "on_surface"}, {"center", {0, 0, 0}}, {"radius", 1}}),
      with_boundary(json{{"type", "on_surface"}, {"surface", {{"type", "torus"}}}, {"center", {0, 0, 0}}, {"radius", 1}}),
      with_boundary(json{{"type", "on_surface"}, {"surface", plane}, {"center", {0, 0, 0}}, {"radius", 0}}),
      with_boundary(json{{"type", "on_surface"},
                         {"surface", {{"type", "sphere"}, {"center", {0, 0, 0}}, {"radius", 1}, {"axis", {0, 0, 1}}}},
                         {"center", {0, 0, 0}}, {"radius", 1}}),
      with_boundary(json{{"type", "on_surface"},
                         {"surface", {{"type", "plane"}, {"point", {0, 0, 0}}, {"normal", {0, 0, 0}}}},
                         {"center", {0, 0, 0}}, {"radius", 1}}),
      json{{"boundaries", {circle, on_surface, on_surface}}},  // three loops
      json{{"boundaries", {on_surface}}, {"initial", {{"type", "disk"}}}},
      json{{"boundaries", {open_sides}}},                       // no cable closes it
      json{{"boundaries", {open_sides, cable, circle}}},        // a closed curve beside
      json{{"boundaries", {open_sides, cable}}, {"initial", {{"type", "tube"}}}},
      json{{"boundaries", {open_sides, cable_extra}}},
      json{{"boundaries", {{{"type", "polyline"}, {"closed", false}, {"points", {{0, 0, 0}}}}, cable}}},
      json{{"boundaries", {{{"type", "polyline"}, {"closed", "no"}, {"points", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}}}}}},
      json{{"bodies", json::object()}},
      json{{"bodies", {{{"volume", 1}}}}},
      json{{"bodies", {{{"center", {0, 0, 0}}}}}},
      json{{"bodies", {{{"center", {0, 0, 0}}, {"volume", 1}, {"pressure", 1}, {"radius", 1}}}}},
      json{{"bodies", {{{"center", {0, 0, 0}}, {"pressure", 1}}}}},
      json{{"bodies", {{{"center", {0, 0, 0}}, {"pressure", -1}, {"radius", 1}}}}},
      json{{"bodies", {{{"center", {0, 0, 0}}, {"volume", 0}}}}},
      json{{"bodies", {{{"center", {0, 0, 0}}, {"volume", 1}, {"radius", -1}}}}},
      json{{"bodies", {body}}, {"control", {{"t", 0}}}},
      json{{"bodies", {body}}, {"boundaries", {circle}}},
      json{{"bodies", {body}}, {"initial", {{"type", "sphere"}}}},
      json{{"support", plane}},
      json{{"bodies", {body}}, {"support", {{"type", "sphere"}, {"center", {0, 0, 0}}, {"radius", 1}}}},
      json{{"boundaries", {circle}}, {"process", {{"to", {circle}}, {"steps", 0}}}},
      json{{"boundaries", {circle}}, {"process", {{"to", {circle}}, {"steps", 10001}}}},
      json{{"boundaries", {circle}}, {"process", {{"steps", 2}}}},
      json{{"boundaries", {circle}}, {"process", {{"to", {circle}}, {"speed", 2}}}},
      json{{"boundaries", {circle}}, {"process", {{"to", {cable}}}}},
      json{{"boundaries", {circle}}, {"process", {{"to", {open_sides}}}}},
      json{{"boundaries", {open_sides, cable}}, {"process", {{"to", {circle, circle}}}}},
      json{{"bodies", {body}}, {"process", {{"to", {circle}}}}},
  };
  for (const json& d : docs) {
    CAPTURE(d.dump());
    CHECK_THROWS_AS(pp::parse_problem(d), pp::ProblemError);
  }
  check_schema("problem.schema.json", docs, false);
}

TEST_CASE("schema: every message the C++ code writes is valid") {
  std::vector<json> client;
  for (const pp::ClientMessage& m : sample_client_messages()) client.push_back(pp::to_json(m));
  check_schema("client_message.schema.json", client, true);

  pp::StatusMessage status;
  status.grad_norm = std::nan("");
  status.state = pp::SessionState::Paused;
  pp::StatusMessage process_status;
  process_status.orientable = false;
  process_status.step = 3;
  const std::vector<pp::ServerMessage> server = {
      status,
      process_status,
      pp::EventMessage{pp::kEventProcessStep, "step 1 of 3", {{"step", 1}, {"steps", 3}, {"iteration", 40}}},
      pp::DoneMessage{"converged", "", sample_process_report()},
      pp::make_status({}, plateau::test::icosphere(1, 1.0), pp::SessionState::Running),
      pp::EventMessage{pp::kEventTopologyChange, "split into 2 components", {{"components", 2}}},
      pp::EventMessage{pp::kEventVertexCountChange, "", json::object()},
      pp::ErrorMessage{pp::kErrorInvalidInput, "expected a positive number", "/control/volume"},
      pp::ErrorMessage{pp::kErrorInternal, "boom", ""},
      pp::DoneMessage{"stalled", "line search stalled", sample_report()},
      pp::make_export_result(plateau::test::icosphere(1, 1.0), pp::ExportFormat::Obj),
      pp::make_export_result(plateau::test::icosphere(1, 1.0), pp::ExportFormat::Glb),
      pp::make_export_result(plateau::test::icosphere(1, 1.0), pp::ExportFormat::Stl),
      pp::PongMessage{"abc"},
  };
  std::vector<json> docs;
  for (const pp::ServerMessage& m : server) docs.push_back(pp::to_json(m));
  check_schema("server_message.schema.json", docs, true);
}

TEST_CASE("schema: messages the parser rejects are rejected by the schema") {
  const auto msg = [](const char* type, json rest) {
    rest["protocol"] = 1;
    rest["type"] = type;
    return rest;
  };
  const std::vector<json> client = {
      json{{"type", "pause"}},
      json{{"protocol", 2}, {"type", "pause"}},
      json{{"protocol", 1}},
      json{{"protocol", 1}, {"type", "foo"}},
      msg("pause", {{"now", true}}),
      msg("start", json::object()),
      msg("start", {{"problem", {{"vertices", 5}}}}),
      msg("start", {{"problem", json::object()}, {"options", {{"frame_format", "png"}}}}),
      msg("start", {{"problem", json::object()}, {"options", {{"max_frame_rate", 0}}}}),
      msg("start", {{"problem", json::object()}, {"options", {{"fps", 1}}}}),
      msg("set_control", json::object()),
      msg("set_control", {{"control", {{"volume", -1}}}}),
      msg("set_control", {{"control", {{"t", 1}, {"pressure", 1}}}}),
      msg("set_control", {{"bodies", json::array()}}),
      msg("set_control", {{"bodies", {{{"volume", 1}, {"pressure", 2}}}}}),
      msg("set_control", {{"cables", {{{"length", 0}}}}}),
      msg("set_boundaries", json::object()),
      msg("set_boundaries", {{"boundaries", json::array()}, {"warm_start", "yes"}}),
      // set_boundaries carries fixed closed curves only.
      msg("set_boundaries", {{"boundaries", {{{"type", "cable"}, {"from", {0, 0, 0}}, {"to", {1, 0, 0}}, {"length", 2}}}}}),
      msg("set_boundaries", {{"boundaries", {{{"type", "polyline"}, {"closed", false}, {"points", {{0, 0, 0}, {1, 0, 0}}}}}}}),
      msg("set_vertices", {{"vertices", 10}}),
      msg("step", {{"count", 0}}),
      msg("step", {{"count", 2.5}}),
      msg("export", {{"format", "fbx"}}),
      msg("export", json::object()),
  };
  for (const json& d : client) {
    CAPTURE(d.dump());
    CHECK_THROWS_AS(pp::parse_client_message_json(d), pp::ProblemError);
  }
  check_schema("client_message.schema.json", client, false);

  json status = pp::to_json(pp::StatusMessage{});
  json no_area = status;
  no_area.erase("area");
  json bad_state = status;
  bad_state["state"] = "flying";
  json bad_step = status;
  bad_step["step"] = -1;
  json bad_orientable = status;
  bad_orientable["orientable"] = "yes";
  const std::vector<json> server = {
      no_area,
      bad_state,
      bad_step,
      bad_orientable,
      msg("event", {{"kind", "Bad Kind"}, {"message", ""}}),
      msg("error", {{"code", "internal"}, {"message", ""}, {"pointer", "control"}}),
      msg("done", {{"reason", "converged"}, {"message", ""}, {"report", "none"}}),
      msg("export_result", {{"format", "obj"}, {"encoding", "hex"}, {"data", ""}}),
  };
  for (const json& d : server) {
    CAPTURE(d.dump());
    CHECK_THROWS_AS(pp::parse_server_message_json(d), pp::ProblemError);
  }
  check_schema("server_message.schema.json", server, false);
}

TEST_CASE("schema: reports and job records are valid, malformed records are not") {
  check_schema("report.schema.json", {sample_report(), sample_process_report()}, true);

  using std::chrono::milliseconds;
  pp::JobRecord queued;
  queued.id = "7f3a";
  queued.created = std::chrono::system_clock::time_point(milliseconds(1714564800123));
  queued.updated = queued.created;
  queued.url = "/api/v1/jobs/7f3a";
  pp::JobRecord done = queued;
  done.state = pp::JobState::Done;
  done.progress = 1.0;
  done.report = sample_report();
  pp::JobRecord failed = queued;
  failed.state = pp::JobState::Failed;
  failed.error = pp::ErrorMessage{pp::kErrorInvalidInput, "expected a positive number",
                                  "/control/volume"};
  pp::JobRecord cancelled = queued;
  cancelled.state = pp::JobState::Cancelled;
  cancelled.url.clear();
  pp::JobRecord running = queued;
  running.state = pp::JobState::Running;
  running.progress = 0.4;
  running.status = plateau::engine::IterationStatus{};
  running.status->iteration = 800;
  running.status->energy = std::nan("");
  pp::JobRecord stepping = running;
  stepping.step = 2;
  stepping.status->orientable = false;
  pp::JobRecord process_done = done;
  process_done.report = sample_process_report();
  std::vector<json> good;
  for (const pp::JobRecord& j : {queued, running, done, failed, cancelled, stepping, process_done}) {
    good.push_back(pp::job_record_json(j));
  }
  check_schema("job.schema.json", good, true);

  const json base = pp::job_record_json(done);
  std::vector<json> bad;
  for (const auto& [key, value] : std::vector<std::pair<const char*, json>>{
           {"id", ""}, {"state", "paused"}, {"progress", 2}, {"created", "yesterday"},
           {"report", nullptr}, {"error", "oops"}, {"owner", "me"}, {"status", 5},
           {"status", json{{"iteration", 1}}},
           {"status", [&] {
              json st = pp::job_record_json(stepping)["status"];
              st["step"] = "two";
              return st;
            }()}}) {
    json d = base;
    d[key] = value;
    CAPTURE(d.dump().substr(0, 300));
    CHECK_THROWS_AS(pp::parse_job_record(d), pp::ProblemError);
    bad.push_back(d);
  }
  json failed_without_error = pp::job_record_json(failed);
  failed_without_error["error"] = nullptr;
  CHECK_THROWS_AS(pp::parse_job_record(failed_without_error), pp::ProblemError);
  bad.push_back(failed_without_error);
  check_schema("job.schema.json", bad, false);
}

TEST_CASE("schema: stability, forces and sweep fields are valid in problems and reports") {
  plateau::engine::Problem p;
  p.boundaries = {Curve::circle(Vec3(0, 0, 0), Vec3::UnitZ(), 1.0)};
  p.vertices = 300;
  p.stability = true;
  p.units = plateau::engine::Units{plateau::engine::Units::Length::Millimetre, 0.05};
  p.sweep = plateau::engine::Sweep{plateau::engine::Sweep::Kind::Pressure, 1.7, 2.3, 3,
                                   plateau::engine::AtBranchEnd::Stop};
  check_schema("problem.schema.json", {pp::problem_to_json(p)}, true);
  json bad = pp::problem_to_json(p);
  bad["sweep"]["control"] = "area";
  json bad_units = pp::problem_to_json(p);
  bad_units["units"]["tension"] = 0;
  check_schema("problem.schema.json", {bad, bad_units}, false);

  // A pressure sweep past the hemisphere: a branch end, stability per step, forces.
  const plateau::engine::ProcessResult r =
      plateau::engine::solve_sweep(plateau::engine::build_initial_model(p), p, {});
  const json report = pp::make_sweep_report(r, *p.sweep);
  CHECK(report["sweep"]["branch_end"] == true);
  json with_error = report;
  with_error["stability"] = {{"error", "is not available for bubble clusters"}};
  check_schema("report.schema.json", {report, with_error}, true);
}
