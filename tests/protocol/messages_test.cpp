// Session messages: round trips of every message type, an error naming the JSON
// pointer for every kind of malformed message, and the helpers the server builds messages with.
#include "plateau/protocol/messages.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/io.hpp"
#include "plateau/protocol/frame.hpp"
#include "plateau/protocol/job_json.hpp"
#include "support/test_meshes.hpp"

#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <random>
#include <string>
#include <vector>

namespace {

using nlohmann::json;
using plateau::engine::Control;
using plateau::engine::Curve;
using plateau::engine::Vec3;
namespace pp = plateau::protocol;

struct Failure {
  std::string field = "<accepted>";
  std::string message;
};

Failure client_failure(const std::string& text) {
  Failure f;
  try {
    pp::parse_client_message(text);
  } catch (const pp::ProblemError& e) {
    f.field = e.field();
    f.message = e.message();
  }
  return f;
}

Failure server_failure(const std::string& text) {
  Failure f;
  try {
    pp::parse_server_message(text);
  } catch (const pp::ProblemError& e) {
    f.field = e.field();
    f.message = e.message();
  }
  return f;
}

// to_json -> text -> parse -> to_json must be a fixed point: to_json writes every field, so
// equal JSON means equal messages. The message type must survive too.
void check_client_round_trip(const pp::ClientMessage& message) {
  const json first = pp::to_json(message);
  CAPTURE(first.dump());
  CHECK(first.at("protocol") == 1);
  CHECK(first.at("type") == pp::message_type(message));
  const pp::ClientMessage back = pp::parse_client_message(first.dump());
  CHECK(back.index() == message.index());
  CHECK(pp::to_json(back) == first);
}

void check_server_round_trip(const pp::ServerMessage& message) {
  const json first = pp::to_json(message);
  CAPTURE(first.dump());
  CHECK(first.at("protocol") == 1);
  CHECK(first.at("type") == pp::message_type(message));
  const pp::ServerMessage back = pp::parse_server_message(first.dump());
  CHECK(back.index() == message.index());
  CHECK(pp::to_json(back) == first);
}

std::string with_envelope(const std::string& type, const std::string& rest) {
  return R"({"protocol": 1, "type": ")" + type + "\"" + (rest.empty() ? "" : ", " + rest) + "}";
}

const char* const kCircle =
    R"({"type": "circle", "center": [0, 0, 0.5], "normal": [0, 0, 1], "radius": 1})";

}  // namespace

TEST_CASE("protocol: every client message type round-trips") {
  pp::StartMessage start;
  start.problem.boundaries = {Curve::circle(Vec3(0, 0, 0.6), Vec3::UnitZ(), 1.2),
                              Curve::circle(Vec3(0, 0, -0.6), Vec3(0.1, 0, 1).normalized(), 1.3)};
  start.problem.vertices = 2500;
  start.problem.control = {Control::Kind::Pressure, -0.75};
  start.problem.time_limit_seconds = 12.5;
  start.problem.seed = 7;
  start.options.frame_format = pp::FrameFormat::Glb;
  start.options.max_frame_rate = 12.5;
  start.options.normals = true;
  check_client_round_trip(start);
  {
    const auto back = std::get<pp::StartMessage>(pp::parse_client_message(pp::to_json(start).dump()));
    CHECK(back.problem.vertices == 2500);
    CHECK(back.problem.boundaries.size() == 2);
    CHECK(back.problem.control.kind == Control::Kind::Pressure);
    CHECK(back.problem.control.value == -0.75);
    CHECK(back.options.frame_format == pp::FrameFormat::Glb);
    CHECK(back.options.max_frame_rate == 12.5);
    CHECK(back.options.normals);
  }

  for (const Control& c : {Control{Control::Kind::T, 0.25}, Control{Control::Kind::TAuto, 0.0},
                           Control{Control::Kind::Pressure, 2.0},
                           Control{Control::Kind::Volume, 4.18879}}) {
    check_client_round_trip(pp::SetControlMessage{c, {}, {}});
    const auto back = std::get<pp::SetControlMessage>(
        pp::parse_client_message(pp::to_json(pp::SetControlMessage{c, {}, {}}).dump()));
    REQUIRE(back.control);
    CHECK(back.control->kind == c.kind);
    CHECK(back.control->value == c.value);
  }
  {  // A cluster's body controls and cable lengths, each in order.
    using plateau::engine::BodyControl;
    const pp::SetControlMessage m{std::nullopt,
                                  {{BodyControl::Kind::Volume, 1.5}, {BodyControl::Kind::Pressure, 3.0}},
                                  {1.25}};
    check_client_round_trip(m);
    const auto back = std::get<pp::SetControlMessage>(pp::parse_client_message(pp::to_json(m).dump()));
    CHECK_FALSE(back.control);
    REQUIRE(back.bodies.size() == 2);
    CHECK(back.bodies[0].kind == BodyControl::Kind::Volume);
    CHECK(back.bodies[0].value == 1.5);
    CHECK(back.bodies[1].kind == BodyControl::Kind::Pressure);
    CHECK(back.bodies[1].value == 3.0);
    CHECK(back.cable_lengths == std::vector<double>{1.25});
  }

  pp::SetBoundariesMessage boundaries;
  boundaries.boundaries = {
      Curve::circle(Vec3(0, 0, 1), Vec3::UnitZ(), 1.0),
      Curve::polyline({Vec3(1, 0, 0), Vec3(0, 1, 0.25), Vec3(-1, 0, 0), Vec3(0, -1, -0.25)})};
  boundaries.warm_start = false;
  check_client_round_trip(boundaries);
  {
    const auto back = std::get<pp::SetBoundariesMessage>(
        pp::parse_client_message(pp::to_json(boundaries).dump()));
    REQUIRE(back.boundaries.size() == 2);
    CHECK(back.boundaries[1].points() == boundaries.boundaries[1].points());
    CHECK_FALSE(back.warm_start);
  }

  check_client_round_trip(pp::SetVerticesMessage{4321});
  check_client_round_trip(pp::PauseMessage{});
  check_client_round_trip(pp::ResumeMessage{});
  check_client_round_trip(pp::StepMessage{17});
  check_client_round_trip(pp::StopMessage{});
  check_client_round_trip(pp::PingMessage{});
  check_client_round_trip(pp::PingMessage{"t-17"});
  for (pp::ExportFormat f : {pp::ExportFormat::Glb, pp::ExportFormat::Obj, pp::ExportFormat::Off,
                             pp::ExportFormat::Ply, pp::ExportFormat::Stl}) {
    check_client_round_trip(pp::ExportMessage{f});
    CHECK(std::get<pp::ExportMessage>(
              pp::parse_client_message(pp::to_json(pp::ExportMessage{f}).dump()))
              .format == f);
  }
}

TEST_CASE("protocol: optional client fields take their defaults") {
  const auto start = std::get<pp::StartMessage>(
      pp::parse_client_message(with_envelope("start", R"("problem": {})")));
  CHECK(start.options.frame_format == pp::FrameFormat::Draco);
  CHECK(start.options.max_frame_rate == pp::kDefaultFrameRate);
  CHECK_FALSE(start.options.normals);  // the client computes normals unless it asks
  CHECK(start.problem.vertices == 1000);
  CHECK(std::get<pp::StepMessage>(pp::parse_client_message(with_envelope("step", ""))).count == 1);
  CHECK(std::get<pp::SetBoundariesMessage>(
            pp::parse_client_message(with_envelope("set_boundaries", R"("boundaries": [])")))
            .warm_start);
  CHECK(std::holds_alternative<pp::PauseMessage>(
      pp::parse_client_message(R"({"type": "pause", "protocol": 1})")));
  CHECK(std::holds_alternative<pp::ResumeMessage>(
      pp::parse_client_message(with_envelope("resume", ""))));
  CHECK(std::holds_alternative<pp::StopMessage>(pp::parse_client_message(with_envelope("stop", ""))));
}

TEST_CASE("protocol: every server message type round-trips") {
  pp::StatusMessage status;
  status.iteration = 1234;
  status.energy = 1.5;
  status.ecvt = 2.5;
  status.area = 7.1;
  status.volume = -0.25;
  status.t = 0.125;
  status.pressure = 0.5;
  status.grad_norm = 3e-8;
  status.min_angle_deg = 34.5;
  status.frac_min_angle_below_30 = 0.0;
  status.vertices = 1000;
  status.faces = 1900;
  status.components = 2;
  status.flips = 77;
  status.converged = true;
  status.state = pp::SessionState::Converged;
  status.seconds = 1.75;
  check_server_round_trip(status);
  for (pp::SessionState s : {pp::SessionState::Running, pp::SessionState::Paused,
                             pp::SessionState::Stopped}) {
    status.state = s;
    check_server_round_trip(status);
  }

  // A stalled run can report an infinite gradient norm: it travels as null and comes back NaN.
  status.grad_norm = std::numeric_limits<double>::infinity();
  status.energy = std::nan("");
  const json doc = pp::to_json(status);
  CHECK(doc["grad_norm"].is_null());
  CHECK(doc["energy"].is_null());
  CHECK(doc.dump().find("nan") == std::string::npos);
  check_server_round_trip(status);
  const auto back = std::get<pp::StatusMessage>(pp::parse_server_message(doc.dump()));
  CHECK(std::isnan(back.grad_norm));
  CHECK(back.area == 7.1);

  check_server_round_trip(pp::EventMessage{pp::kEventTopologyChange, "split into 2 components",
                                           json{{"components", 2}, {"before", 1}}});
  check_server_round_trip(pp::EventMessage{pp::kEventWarmStart, "boundaries moved", json::object()});
  check_server_round_trip(pp::ErrorMessage{pp::kErrorInvalidInput, "expected a positive number",
                                           "/control/volume"});
  check_server_round_trip(pp::ErrorMessage{pp::kErrorBadState, "no session started", ""});
  check_server_round_trip(
      pp::DoneMessage{"converged", "gradient below tolerance", json{{"area", 1.0}, {"vertices", 9}}});
  check_server_round_trip(pp::ExportResultMessage{pp::ExportFormat::Obj, "utf8", "v 0 0 0\n"});
  check_server_round_trip(
      pp::ExportResultMessage{pp::ExportFormat::Glb, "base64", pp::base64_encode("glTF\x02")});
  check_server_round_trip(pp::PongMessage{""});
  check_server_round_trip(pp::PongMessage{"t-17"});
}

TEST_CASE("protocol: ping takes an optional short token, and nothing else") {
  CHECK(std::get<pp::PingMessage>(pp::parse_client_message(R"({"protocol": 1, "type": "ping"})"))
            .token.empty());
  CHECK(std::get<pp::PingMessage>(
            pp::parse_client_message(R"({"protocol": 1, "type": "ping", "token": "abc"})"))
            .token == "abc");
  const auto pointer_of = [](const std::string& text) {
    try {
      pp::parse_client_message(text);
    } catch (const pp::ProblemError& e) {
      return e.field();
    }
    return std::string("(accepted)");
  };
  CHECK(pointer_of(R"({"protocol": 1, "type": "ping", "token": 5})") == "/token");
  const std::string long_token =
      json{{"protocol", 1}, {"type", "ping"}, {"token", std::string(257, 'x')}}.dump();
  CHECK(pointer_of(long_token) == "/token");
  CHECK(pointer_of(R"({"protocol": 1, "type": "ping", "count": 1})") == "/count");
  CHECK(pointer_of(R"({"protocol": 1, "type": "pong", "token": ""})") == "/type");
}

TEST_CASE("protocol: every malformed client message is reported at its JSON pointer") {
  struct Case {
    std::string text;
    const char* field;
    const char* message;  // a substring of the message; "" to check only the field
  };
  const std::string circle = kCircle;
  const std::vector<Case> cases = {
      // the envelope
      {"", "", "malformed JSON"},
      {"{\"protocol\": 1,", "", "malformed JSON"},
      {"[]", "", "expected a JSON object"},
      {"\"pause\"", "", "expected a JSON object"},
      {R"({"type": "pause"})", "/protocol", "missing"},
      {R"({"protocol": 2, "type": "pause"})", "/protocol", "expected 1"},
      {R"({"protocol": "1", "type": "pause"})", "/protocol", "expected 1"},
      {R"({"protocol": 1.5, "type": "pause"})", "/protocol", "expected 1"},
      {R"({"protocol": 1})", "/type", "missing"},
      {R"({"protocol": 1, "type": 3})", "/type", "expected a message type string"},
      {R"({"protocol": 1, "type": "foo"})", "/type", "unknown message type \"foo\""},
      {R"({"protocol": 1, "type": "status"})", "/type", "unknown message type \"status\""},
      {R"({"protocol": 1, "type": "pause", "type": "stop"})", "/type", "duplicate field"},
      {with_envelope("pause", R"("now": true)"), "/now", "unknown field"},
      {with_envelope("stop", R"("a/b": 1)"), "/a~1b", "unknown field"},
      // start
      {with_envelope("start", ""), "/problem", "missing"},
      {with_envelope("start", R"("problem": [])"), "/problem", "expected a JSON object"},
      {with_envelope("start", R"("problem": {"vertices": 5})"), "/problem/vertices",
       "expected an integer between 20 and 2000000"},
      {with_envelope("start", R"("problem": {"colour": "red"})"), "/problem/colour",
       "unknown field"},
      {with_envelope("start", R"("problem": {"control": {"volume": -1}})"),
       "/problem/control/volume", "expected a positive number"},
      {with_envelope("start",
                     R"("problem": {"boundaries": [{"type": "circle", "center": [0,0,0],
                         "normal": [0,0,1], "radius": 0}]})"),
       "/problem/boundaries/0/radius", "expected a positive number"},
      {with_envelope("start", R"("problem": {"initial": {"type": "mesh", "format": "obj",
                                              "data": "v 0 0 0\nf 1 2 3\n"}})"),
       "/problem/initial/data", ""},
      {with_envelope("start", R"("problem": {}, "options": 1)"), "/options",
       "expected an object"},
      {with_envelope("start", R"("problem": {}, "options": {"fps": 30})"), "/options/fps",
       "unknown field"},
      {with_envelope("start", R"("problem": {}, "options": {"frame_format": "png"})"),
       "/options/frame_format", "expected \"draco\" or \"glb\""},
      {with_envelope("start", R"("problem": {}, "options": {"max_frame_rate": 0})"),
       "/options/max_frame_rate", "expected a positive number"},
      {with_envelope("start", R"("problem": {}, "options": {"max_frame_rate": 1000})"),
       "/options/max_frame_rate", "up to 240"},
      {with_envelope("start", R"("problem": {}, "options": {"normals": "yes"})"),
       "/options/normals", "expected true or false"},
      // set_control: the problem file's control parser, below /control
      {with_envelope("set_control", ""), "/control", "missing"},
      {with_envelope("set_control", R"("control": {"volume": -1})"), "/control/volume",
       "expected a positive number"},
      {with_envelope("set_control", R"("control": {"volume": 0})"), "/control/volume",
       "expected a positive number"},
      {with_envelope("set_control", R"("control": {"t": "fast"})"), "/control/t",
       "expected a finite number or \"auto\""},
      {with_envelope("set_control", R"("control": {"pressure": 1e10})"), "/control/pressure",
       "between -1e9 and 1e9"},
      {with_envelope("set_control", R"("control": {"t": 1, "pressure": 2})"), "/control",
       "exactly one"},
      {with_envelope("set_control", R"("control": {"volumen": 2})"), "/control/volumen",
       "unknown field"},
      {with_envelope("set_control", R"("control": 0.5)"), "/control", "expected an object"},
      {with_envelope("set_control", R"("bodies": [])"), "/bodies", "one per body"},
      {with_envelope("set_control", R"("bodies": [{"volume": 1, "pressure": 2}])"), "/bodies/0",
       "exactly one of"},
      {with_envelope("set_control", R"("bodies": [{"volume": 1}, {"pressure": 2e9}])"),
       "/bodies/1/pressure", "up to 1e9"},
      {with_envelope("set_control", R"("bodies": [{"volume": 1, "center": [0,0,0]}])"),
       "/bodies/0/center", "unknown field"},
      {with_envelope("set_control", R"("cables": [{"length": -2}])"), "/cables/0/length",
       "expected a positive number"},
      {with_envelope("set_control", R"("cables": [{}])"), "/cables/0/length", "missing"},
      {with_envelope("set_control", R"("cables": 1.5)"), "/cables", "one per cable"},
      // set_boundaries
      {with_envelope("set_boundaries", ""), "/boundaries", "missing"},
      {with_envelope("set_boundaries", R"("boundaries": {})"), "/boundaries",
       "expected an array"},
      {with_envelope("set_boundaries", R"("boundaries": [)" + circle +
                                           R"(, {"type": "polyline", "points": [[0,0,0],
                                           [1,0,0], [1,0,0]]}])"),
       "/boundaries/1/points/2", "equal to the previous point"},
      {with_envelope("set_boundaries", R"("boundaries": [{"type": "ellipse"}])"),
       "/boundaries/0/type", ""},
      {with_envelope("set_boundaries", R"("boundaries": [], "warm_start": "yes")"),
       "/warm_start", "expected true or false"},
      // set_vertices
      {with_envelope("set_vertices", ""), "/vertices", "missing"},
      {with_envelope("set_vertices", R"("vertices": 10)"), "/vertices",
       "expected an integer between 20 and 2000000"},
      {with_envelope("set_vertices", R"("vertices": "1000")"), "/vertices", ""},
      {with_envelope("set_vertices", R"("vertices": 1000.5)"), "/vertices", ""},
      // step
      {with_envelope("step", R"("count": 0)"), "/count", "between 1 and 1000000"},
      {with_envelope("step", R"("count": 2.5)"), "/count", ""},
      {with_envelope("step", R"("count": null)"), "/count", ""},
      {with_envelope("step", R"("counts": 2)"), "/counts", "unknown field"},
      // export
      {with_envelope("export", ""), "/format", "missing"},
      {with_envelope("export", R"("format": "fbx")"), "/format",
       "expected one of \"glb\", \"obj\", \"off\", \"ply\", \"stl\""},
      {with_envelope("export", R"("format": "OBJ")"), "/format", ""},
  };
  for (const Case& c : cases) {
    CAPTURE(c.text);
    const Failure f = client_failure(c.text);
    CHECK(f.field == c.field);
    CAPTURE(f.message);
    CHECK(f.message.find(c.message) != std::string::npos);
  }
}

TEST_CASE("protocol: a message over the size limit is rejected before parsing") {
  std::string text = with_envelope("pause", "");
  text.append(pp::kMaxMessageBytes + 1 - text.size(), ' ');  // valid JSON, one byte too long
  const Failure f = client_failure(text);
  CHECK(f.field == "");
  CHECK(f.message.find("at most 80 MiB") != std::string::npos);
  text.pop_back();
  CHECK(std::holds_alternative<pp::PauseMessage>(pp::parse_client_message(text)));
}

TEST_CASE("protocol: every malformed server message is reported at its JSON pointer") {
  json status = pp::to_json(pp::StatusMessage{});
  const auto without = [](json doc, const char* key) {
    doc.erase(key);
    return doc.dump();
  };
  const auto with = [](json doc, const char* key, const json& value) {
    doc[key] = value;
    return doc.dump();
  };
  struct Case {
    std::string text;
    const char* field;
  };
  const json event = pp::to_json(pp::EventMessage{"converged", "done", json::object()});
  const json error = pp::to_json(pp::ErrorMessage{"internal", "oops", ""});
  const json done = pp::to_json(pp::DoneMessage{"converged", "", json::object()});
  const json result = pp::to_json(pp::ExportResultMessage{pp::ExportFormat::Off, "utf8", "OFF"});
  const std::vector<Case> cases = {
      {R"({"protocol": 1, "type": "start"})", "/type"},
      {without(status, "protocol"), "/protocol"},
      {without(status, "area"), "/area"},
      {without(status, "converged"), "/converged"},
      {with(status, "area", "big"), "/area"},
      {with(status, "iteration", -1), "/iteration"},
      {with(status, "state", "flying"), "/state"},
      {with(status, "converged", 1), "/converged"},
      {with(status, "extra", 1), "/extra"},
      {with(event, "kind", "Split Event"), "/kind"},
      {with(event, "kind", ""), "/kind"},
      {with(event, "data", json::array()), "/data"},
      {without(event, "message"), "/message"},
      {with(error, "pointer", "control/volume"), "/pointer"},
      {with(error, "code", 5), "/code"},
      {with(done, "report", "none"), "/report"},
      {without(done, "reason"), "/reason"},
      {with(result, "encoding", "hex"), "/encoding"},
      {with(result, "format", "dxf"), "/format"},
      {with(result, "data", 5), "/data"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.text);
    CHECK(server_failure(c.text).field == c.field);
  }
}

TEST_CASE("protocol: make_error keeps the pointer of invalid input") {
  try {
    pp::parse_client_message(with_envelope("set_control", R"("control": {"volume": -1})"));
    FAIL("accepted a negative volume");
  } catch (const std::exception& e) {
    const pp::ErrorMessage m = pp::make_error(e);
    CHECK(m.code == pp::kErrorInvalidInput);
    CHECK(m.pointer == "/control/volume");
    CHECK(m.message == "expected a positive number");
  }
  const pp::ErrorMessage element =
      pp::make_error(plateau::engine::InvalidInput("vertex 12", "not finite"));
  CHECK(element.code == pp::kErrorInvalidInput);
  CHECK(element.pointer == "");  // "vertex 12" is no JSON pointer
  CHECK(element.message == "vertex 12: not finite");
  const pp::ErrorMessage internal = pp::make_error(std::runtime_error("boom"));
  CHECK(internal.code == pp::kErrorInternal);
  CHECK(internal.message == "boom");
  check_server_round_trip(internal);
}

TEST_CASE("protocol: base64 round-trips every length and rejects bad text") {
  std::mt19937 rng(4);
  for (int length = 0; length < 40; ++length) {
    std::string bytes(static_cast<std::size_t>(length), '\0');
    for (char& c : bytes) c = static_cast<char>(rng() & 0xff);
    CAPTURE(length);
    const std::string text = pp::base64_encode(bytes);
    CHECK(text.size() == (bytes.size() + 2) / 3 * 4);
    CHECK(pp::base64_decode(text) == bytes);
  }
  // RFC 4648 section 10 test vectors.
  CHECK(pp::base64_encode("foobar") == "Zm9vYmFy");
  CHECK(pp::base64_encode("fooba") == "Zm9vYmE=");
  CHECK(pp::base64_encode("foob") == "Zm9vYg==");
  for (const char* bad : {"Zm9", "Zm9v!mFy", "Z===", "Zm=v", "Zm9vYg==Zm9v"}) {
    CAPTURE(bad);
    CHECK_THROWS_AS(pp::base64_decode(bad), pp::ProblemError);
  }
}

TEST_CASE("protocol: export results carry each format's bytes") {
  const plateau::engine::Mesh mesh = plateau::test::icosphere(2, 1.0);
  for (pp::ExportFormat f : {pp::ExportFormat::Obj, pp::ExportFormat::Off, pp::ExportFormat::Ply,
                             pp::ExportFormat::Stl}) {
    const pp::ExportResultMessage m = pp::make_export_result(mesh, f);
    CAPTURE(pp::to_string(f));
    check_server_round_trip(m);
    CHECK(m.encoding == (f == pp::ExportFormat::Stl ? "base64" : "utf8"));
    const std::string bytes = m.encoding == "base64" ? pp::base64_decode(m.data) : m.data;
    const plateau::engine::MeshFormat mf = plateau::engine::parse_mesh_format(pp::to_string(f), "");
    const plateau::engine::Mesh back = plateau::engine::read_mesh_string(bytes, mf, "export");
    CHECK(back.num_vertices() == mesh.num_vertices());
    CHECK(back.num_faces() == mesh.num_faces());
  }
  const pp::ExportResultMessage glb = pp::make_export_result(mesh, pp::ExportFormat::Glb);
  CHECK(glb.encoding == "base64");
  const pp::DecodedFrame frame = pp::decode_frame_glb(pp::base64_decode(glb.data));
  CHECK_FALSE(frame.draco);  // an exported file needs no decoder
  CHECK(frame.positions.size() == static_cast<std::size_t>(3 * mesh.num_vertices()));
}

TEST_CASE("protocol: make_status measures the mesh") {
  const plateau::engine::Mesh mesh = plateau::test::icosphere(2, 1.0);
  plateau::engine::IterationStatus s;
  s.iteration = 9;
  s.area = 12.5;
  s.flips = 4;
  const pp::StatusMessage m = pp::make_status(s, mesh, pp::SessionState::Paused);
  CHECK(m.iteration == 9);
  CHECK(m.area == 12.5);
  CHECK(m.flips == 4);
  CHECK(m.vertices == mesh.num_vertices());
  CHECK(m.faces == mesh.num_faces());
  CHECK(m.components == 1);
  CHECK(m.min_angle_deg > 30.0);
  CHECK(m.min_angle_deg < 60.0);
  CHECK_FALSE(m.converged);
  CHECK(m.state == pp::SessionState::Paused);
  CHECK(pp::make_status(s, mesh, pp::SessionState::Converged).converged);
  check_server_round_trip(m);
}

TEST_CASE("protocol: job records round-trip and name the offending field") {
  using std::chrono::milliseconds;
  using std::chrono::system_clock;
  pp::JobRecord job;
  job.id = "job-42_a";
  job.state = pp::JobState::Failed;
  job.progress = 0.25;
  job.created = system_clock::time_point(milliseconds(1714564800123));  // 2024-05-01T12:00:00.123Z
  job.updated = job.created + milliseconds(61001);
  job.url = "/api/v1/jobs/job-42_a";
  job.error = pp::ErrorMessage{"invalid_input", "expected a positive number", "/control/volume"};
  const json doc = pp::job_record_json(job);
  CHECK(doc["created"] == "2024-05-01T12:00:00.123Z");
  CHECK(doc["updated"] == "2024-05-01T12:01:01.124Z");
  CHECK(doc["report"].is_null());
  CHECK(doc["status"].is_null());
  const pp::JobRecord back = pp::parse_job_record(json::parse(doc.dump()));
  CHECK(pp::job_record_json(back) == doc);
  CHECK(back.created == job.created);

  pp::JobRecord running = job;
  running.state = pp::JobState::Running;
  running.error.reset();
  running.status = plateau::engine::IterationStatus{};
  running.status->iteration = 40;
  running.status->grad_norm = std::numeric_limits<double>::infinity();
  const json live = pp::job_record_json(running);
  CHECK(live["status"]["iteration"] == 40);
  CHECK(live["status"]["grad_norm"].is_null());
  const pp::JobRecord live_back = pp::parse_job_record(live);
  REQUIRE(live_back.status);
  CHECK(std::isnan(live_back.status->grad_norm));
  CHECK(pp::job_record_json(live_back) == live);

  job.state = pp::JobState::Done;
  job.progress = 1.0;
  job.error.reset();
  job.report = json{{"area", 6.28}, {"converged", true}};
  job.url.clear();
  const json done = pp::job_record_json(job);
  CHECK_FALSE(done.contains("url"));
  CHECK(done["error"].is_null());
  CHECK(pp::job_record_json(pp::parse_job_record(done)) == done);

  // Times written with an offset or a finer fraction read back to the same instant.
  CHECK(pp::parse_time("2024-05-01T14:00:00.123456+02:00", "") == job.created);
  CHECK(pp::parse_time("1969-12-31T23:59:59.500Z", "") ==
        system_clock::time_point(milliseconds(-500)));
  CHECK(pp::format_time(system_clock::time_point(milliseconds(-500))) ==
        "1969-12-31T23:59:59.500Z");

  struct Case {
    const char* key;
    json value;
    const char* field;
  };
  const std::vector<Case> cases = {
      {"id", "", "/id"},
      {"id", "a/b", "/id"},
      {"state", "paused", "/state"},
      {"progress", 1.5, "/progress"},
      {"created", "2024-05-01 12:00:00", "/created"},
      {"created", "2024-02-30T12:00:00Z", "/created"},
      {"updated", "2024-05-01T12:00:00", "/updated"},
      {"report", "none", "/report"},
      {"report", nullptr, "/report"},  // done without a report
      {"error", json{{"code", "Bad"}, {"message", ""}, {"pointer", ""}}, "/error/code"},
      {"error", json{{"code", "x"}, {"message", ""}}, "/error/pointer"},
      {"owner", "me", "/owner"},
      {"status", json::array(), "/status"},
      {"status", json{{"iteration", 1}}, "/status/round"},
  };
  for (const Case& c : cases) {
    json bad = done;
    bad[c.key] = c.value;
    CAPTURE(bad.dump());
    std::string field = "<accepted>";
    try {
      pp::parse_job_record(bad);
    } catch (const pp::ProblemError& e) {
      field = e.field();
    }
    CHECK(field == c.field);
  }
}
