// Session messages: strict parsing into typed structs, and their JSON.
#include "plateau/protocol/messages.hpp"

#include "json_read.hpp"
#include "plateau/engine/errors.hpp"
#include "plateau/engine/io.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/protocol/frame.hpp"

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <utility>

namespace plateau::protocol {
namespace {

using json = nlohmann::json;
using detail::check_fields;
using detail::child;
using detail::fail;
using detail::read_bool;
using detail::read_enum;
using detail::read_int;
using detail::read_name;
using detail::read_number_or_null;
using detail::read_positive;
using detail::read_string;
using detail::require_member;
using detail::require_object;

// Non-finite metrics (a stalled run's infinite gradient norm) become null, never NaN text.
json number(double x) {
  return std::isfinite(x) ? json(x) : json(nullptr);
}

json envelope(const char* type) {
  return {{"protocol", kProtocolVersion}, {"type", type}};
}

// "protocol" is checked before "type" so that a client of another protocol version hears about
// the version rather than about a message type it may legitimately know.
std::string read_envelope(const json& doc) {
  if (!doc.is_object()) fail("", "expected a JSON object");
  const json& version = require_member(doc, "", "protocol", "1");
  if (!version.is_number_integer() || version.get<std::int64_t>() != kProtocolVersion) {
    fail("/protocol", "expected " + std::to_string(kProtocolVersion));
  }
  const json& type = require_member(doc, "", "type", "a message type string");
  if (!type.is_string()) fail("/type", "expected a message type string");
  return type.get<std::string>();
}

SessionOptions read_options(const json& value, const std::string& ptr) {
  const json& options = require_object(value, ptr);
  check_fields(options, ptr, {"frame_format", "max_frame_rate", "normals"});
  SessionOptions out;
  if (options.contains("frame_format")) {
    out.frame_format = parse_frame_format(options["frame_format"], child(ptr, "frame_format"));
  }
  if (options.contains("max_frame_rate")) {
    const std::string rptr = child(ptr, "max_frame_rate");
    out.max_frame_rate = read_positive(options["max_frame_rate"], rptr);
    if (out.max_frame_rate > kMaxFrameRate) fail(rptr, "expected a positive number up to 240");
  }
  if (options.contains("normals")) {
    if (!options["normals"].is_boolean()) fail(child(ptr, "normals"), "expected true or false");
    out.normals = options["normals"].get<bool>();
  }
  return out;
}

std::string read_token(const json& value) {
  std::string token = read_string(value, "/token");
  if (token.size() > kMaxPingToken) fail("/token", "expected a string of at most 256 characters");
  return token;
}

ClientMessage read_client(const json& doc, const std::string& type) {
  if (type == "start") {
    check_fields(doc, "", {"protocol", "type", "problem", "options"});
    StartMessage m;
    const json& problem = require_member(doc, "", "problem", "a problem object");
    try {
      m.problem = parse_problem(problem, m.sources);
    } catch (const ProblemError& e) {
      throw ProblemError("/problem" + e.field(), e.message());
    } catch (const engine::InvalidInput& e) {
      throw ProblemError("/problem/initial/data", e.what());
    }
    if (doc.contains("options")) m.options = read_options(doc["options"], "/options");
    return m;
  }
  if (type == "set_control") {
    check_fields(doc, "", {"protocol", "type", "control", "bodies", "cables"});
    SetControlMessage m;
    if (!doc.contains("control") && !doc.contains("bodies") && !doc.contains("cables")) {
      fail("/control", "missing: expected \"control\" (a film's control), \"bodies\" (a "
                       "cluster's) or \"cables\" (cable lengths)");
    }
    if (doc.contains("control")) m.control = parse_control(doc["control"], "/control");
    if (doc.contains("bodies")) {
      const json& bodies = doc["bodies"];
      if (!bodies.is_array() || bodies.empty() || bodies.size() > static_cast<std::size_t>(kMaxBodies))
        fail("/bodies", "expected an array of 1 to " + std::to_string(kMaxBodies) +
                            " body controls ({\"volume\": V} or {\"pressure\": p}), one per body");
      for (std::size_t i = 0; i < bodies.size(); ++i) {
        const std::string ptr = child("/bodies", i);
        const json& b = require_object(bodies[i], ptr);
        check_fields(b, ptr, {"volume", "pressure"});
        m.bodies.push_back(parse_body_control(b, ptr));
      }
    }
    if (doc.contains("cables")) {
      const json& cables = doc["cables"];
      if (!cables.is_array() || cables.empty() || cables.size() > 1000)
        fail("/cables", "expected an array of 1 to 1000 cable lengths ({\"length\": L}), one per cable");
      for (std::size_t i = 0; i < cables.size(); ++i) {
        const std::string ptr = child("/cables", i);
        const json& c = require_object(cables[i], ptr);
        check_fields(c, ptr, {"length"});
        m.cable_lengths.push_back(detail::read_length(
            require_member(c, ptr, "length", "a positive number"), child(ptr, "length")));
      }
    }
    return m;
  }
  if (type == "set_boundaries") {
    check_fields(doc, "", {"protocol", "type", "boundaries", "warm_start"});
    SetBoundariesMessage m;
    m.boundaries = parse_moved_boundaries(
        require_member(doc, "", "boundaries", "an array of boundaries"), "/boundaries", m.supports);
    if (doc.contains("warm_start")) m.warm_start = read_bool(doc["warm_start"], "/warm_start");
    return m;
  }
  if (type == "set_vertices") {
    check_fields(doc, "", {"protocol", "type", "vertices"});
    return SetVerticesMessage{
        read_int(require_member(doc, "", "vertices", "an integer"), "/vertices", kMinVertices,
                 kMaxVertices)};
  }
  if (type == "pause" || type == "resume" || type == "stop") {
    check_fields(doc, "", {"protocol", "type"});
    if (type == "pause") return PauseMessage{};
    if (type == "resume") return ResumeMessage{};
    return StopMessage{};
  }
  if (type == "step") {
    check_fields(doc, "", {"protocol", "type", "count"});
    StepMessage m;
    if (doc.contains("count")) m.count = read_int(doc["count"], "/count", 1, kMaxStepCount);
    return m;
  }
  if (type == "export") {
    check_fields(doc, "", {"protocol", "type", "format"});
    return ExportMessage{
        parse_export_format(require_member(doc, "", "format", "a mesh format"), "/format")};
  }
  if (type == "ping") {
    check_fields(doc, "", {"protocol", "type", "token"});
    PingMessage m;
    if (doc.contains("token")) m.token = read_token(doc["token"]);
    return m;
  }
  fail("/type", "unknown message type " + json(type).dump());
}

int read_count(const json& doc, const char* name) {
  return read_int(require_member(doc, "", name, "a non-negative integer"),
                  child("", name), 0, std::numeric_limits<int>::max());
}

double read_metric(const json& doc, const char* name) {
  return read_number_or_null(require_member(doc, "", name, "a number or null"), child("", name));
}

StatusMessage read_status(const json& doc) {
  check_fields(doc, "",
               {"protocol", "type", "iteration", "energy", "ecvt", "area", "volume", "t",
                "pressure", "grad_norm", "min_angle_deg", "frac_min_angle_below_30",
                "vertices", "faces", "components", "flips", "converged", "state", "seconds",
                "orientable", "step"});
  StatusMessage m;
  m.iteration = read_count(doc, "iteration");
  m.energy = read_metric(doc, "energy");
  m.ecvt = read_metric(doc, "ecvt");
  m.area = read_metric(doc, "area");
  m.volume = read_metric(doc, "volume");
  m.t = read_metric(doc, "t");
  m.pressure = read_metric(doc, "pressure");
  m.grad_norm = read_metric(doc, "grad_norm");
  m.min_angle_deg = read_metric(doc, "min_angle_deg");
  m.frac_min_angle_below_30 = read_metric(doc, "frac_min_angle_below_30");
  m.vertices = read_count(doc, "vertices");
  m.faces = read_count(doc, "faces");
  m.components = read_count(doc, "components");
  m.flips = read_count(doc, "flips");
  m.converged = read_bool(require_member(doc, "", "converged", "true or false"), "/converged");
  m.state = parse_session_state(require_member(doc, "", "state", "a session state"), "/state");
  m.seconds = read_metric(doc, "seconds");
  if (doc.contains("orientable")) m.orientable = read_bool(doc["orientable"], "/orientable");
  if (doc.contains("step")) {
    m.step = read_int(doc["step"], "/step", 0, std::numeric_limits<int>::max());
  }
  return m;
}

ServerMessage read_server(const json& doc, const std::string& type) {
  if (type == "status") return read_status(doc);
  if (type == "event") {
    check_fields(doc, "", {"protocol", "type", "kind", "message", "data"});
    EventMessage m;
    m.kind = read_name(require_member(doc, "", "kind", "an event kind"), "/kind");
    m.message = read_string(require_member(doc, "", "message", "a string"), "/message");
    if (doc.contains("data")) m.data = require_object(doc["data"], "/data");
    return m;
  }
  if (type == "error") {
    check_fields(doc, "", {"protocol", "type", "code", "message", "pointer"});
    ErrorMessage m;
    m.code = read_name(require_member(doc, "", "code", "an error code"), "/code");
    m.message = read_string(require_member(doc, "", "message", "a string"), "/message");
    m.pointer = read_string(require_member(doc, "", "pointer", "a JSON pointer"), "/pointer");
    if (!m.pointer.empty() && m.pointer[0] != '/') {
      fail("/pointer", "expected a JSON pointer (\"\" or starting with \"/\")");
    }
    return m;
  }
  if (type == "done") {
    check_fields(doc, "", {"protocol", "type", "reason", "message", "report"});
    DoneMessage m;
    m.reason = read_name(require_member(doc, "", "reason", "a stop reason"), "/reason");
    m.message = read_string(require_member(doc, "", "message", "a string"), "/message");
    m.report = require_object(require_member(doc, "", "report", "a report object"), "/report");
    return m;
  }
  if (type == "export_result") {
    check_fields(doc, "", {"protocol", "type", "format", "encoding", "data"});
    ExportResultMessage m;
    m.format = parse_export_format(require_member(doc, "", "format", "a mesh format"), "/format");
    m.encoding = read_enum(require_member(doc, "", "encoding", "\"utf8\" or \"base64\""),
                           "/encoding", {"utf8", "base64"}) == 0
                     ? "utf8"
                     : "base64";
    m.data = read_string(require_member(doc, "", "data", "a string"), "/data");
    return m;
  }
  if (type == "pong") {
    check_fields(doc, "", {"protocol", "type", "token"});
    return PongMessage{read_token(require_member(doc, "", "token", "a string"))};
  }
  fail("/type", "unknown message type " + json(type).dump());
}

json status_json(const StatusMessage& m) {
  json doc = envelope("status");
  doc["iteration"] = m.iteration;
  doc["energy"] = number(m.energy);
  doc["ecvt"] = number(m.ecvt);
  doc["area"] = number(m.area);
  doc["volume"] = number(m.volume);
  doc["t"] = number(m.t);
  doc["pressure"] = number(m.pressure);
  doc["grad_norm"] = number(m.grad_norm);
  doc["min_angle_deg"] = number(m.min_angle_deg);
  doc["frac_min_angle_below_30"] = number(m.frac_min_angle_below_30);
  doc["vertices"] = m.vertices;
  doc["faces"] = m.faces;
  doc["components"] = m.components;
  doc["flips"] = m.flips;
  doc["converged"] = m.converged;
  doc["state"] = to_string(m.state);
  doc["seconds"] = number(m.seconds);
  doc["orientable"] = m.orientable;
  if (m.step >= 0) doc["step"] = m.step;
  return doc;
}

// One overload per alternative, so a new message type fails to compile until it is serialised.
json message_json(const StartMessage& m) {
  json doc = envelope("start");
  doc["problem"] = problem_to_json(m.problem);
  doc["options"] = {{"frame_format", to_string(m.options.frame_format)},
                    {"max_frame_rate", m.options.max_frame_rate},
                    {"normals", m.options.normals}};
  return doc;
}
json message_json(const SetControlMessage& m) {
  json doc = envelope("set_control");
  if (m.control) doc["control"] = control_to_json(*m.control);
  if (!m.bodies.empty()) {
    doc["bodies"] = json::array();
    for (const engine::BodyControl& b : m.bodies) doc["bodies"].push_back(body_control_to_json(b));
  }
  if (!m.cable_lengths.empty()) {
    doc["cables"] = json::array();
    for (double length : m.cable_lengths) doc["cables"].push_back({{"length", length}});
  }
  return doc;
}
json message_json(const SetBoundariesMessage& m) {
  json doc = envelope("set_boundaries");
  doc["boundaries"] = boundaries_to_json(m.boundaries);
  for (const engine::Surface& s : m.supports)
    doc["boundaries"].push_back({{"type", "on_surface"}, {"surface", surface_to_json(s)}});
  doc["warm_start"] = m.warm_start;
  return doc;
}
json message_json(const SetVerticesMessage& m) {
  json doc = envelope("set_vertices");
  doc["vertices"] = m.vertices;
  return doc;
}
json message_json(const PauseMessage&) { return envelope("pause"); }
json message_json(const ResumeMessage&) { return envelope("resume"); }
json message_json(const StepMessage& m) {
  json doc = envelope("step");
  doc["count"] = m.count;
  return doc;
}
json message_json(const StopMessage&) { return envelope("stop"); }
json message_json(const ExportMessage& m) {
  json doc = envelope("export");
  doc["format"] = to_string(m.format);
  return doc;
}
json message_json(const PingMessage& m) {
  json doc = envelope("ping");
  if (!m.token.empty()) doc["token"] = m.token;
  return doc;
}
json message_json(const StatusMessage& m) { return status_json(m); }
json message_json(const EventMessage& m) {
  json doc = envelope("event");
  doc["kind"] = m.kind;
  doc["message"] = m.message;
  doc["data"] = m.data.is_object() ? m.data : json::object();
  return doc;
}
json message_json(const ErrorMessage& m) {
  json doc = envelope("error");
  doc["code"] = m.code;
  doc["message"] = m.message;
  doc["pointer"] = m.pointer;
  return doc;
}
json message_json(const DoneMessage& m) {
  json doc = envelope("done");
  doc["reason"] = m.reason;
  doc["message"] = m.message;
  doc["report"] = m.report.is_object() ? m.report : json::object();
  return doc;
}
json message_json(const PongMessage& m) {
  json doc = envelope("pong");
  doc["token"] = m.token;
  return doc;
}
json message_json(const ExportResultMessage& m) {
  json doc = envelope("export_result");
  doc["format"] = to_string(m.format);
  doc["encoding"] = m.encoding;
  doc["data"] = m.data;
  return doc;
}

template <typename T>
struct TypeName;
template <> struct TypeName<StartMessage> { static constexpr const char* value = "start"; };
template <> struct TypeName<SetControlMessage> {
  static constexpr const char* value = "set_control";
};
template <> struct TypeName<SetBoundariesMessage> {
  static constexpr const char* value = "set_boundaries";
};
template <> struct TypeName<SetVerticesMessage> {
  static constexpr const char* value = "set_vertices";
};
template <> struct TypeName<PauseMessage> { static constexpr const char* value = "pause"; };
template <> struct TypeName<ResumeMessage> { static constexpr const char* value = "resume"; };
template <> struct TypeName<StepMessage> { static constexpr const char* value = "step"; };
template <> struct TypeName<StopMessage> { static constexpr const char* value = "stop"; };
template <> struct TypeName<ExportMessage> { static constexpr const char* value = "export"; };
template <> struct TypeName<PingMessage> { static constexpr const char* value = "ping"; };
template <> struct TypeName<PongMessage> { static constexpr const char* value = "pong"; };
template <> struct TypeName<StatusMessage> { static constexpr const char* value = "status"; };
template <> struct TypeName<EventMessage> { static constexpr const char* value = "event"; };
template <> struct TypeName<ErrorMessage> { static constexpr const char* value = "error"; };
template <> struct TypeName<DoneMessage> { static constexpr const char* value = "done"; };
template <> struct TypeName<ExportResultMessage> {
  static constexpr const char* value = "export_result";
};

void check_size(const std::string& text) {
  if (text.size() > kMaxMessageBytes) {
    fail("", "message of " + std::to_string(text.size()) + " bytes; expected at most " +
                 std::to_string(kMaxMessageBytes >> 20) + " MiB");
  }
}

constexpr char kBase64Alphabet[] =
    "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

}  // namespace

const char* to_string(FrameFormat format) {
  return format == FrameFormat::Draco ? "draco" : "glb";
}

const char* to_string(ExportFormat format) {
  switch (format) {
    case ExportFormat::Glb: return "glb";
    case ExportFormat::Obj: return "obj";
    case ExportFormat::Off: return "off";
    case ExportFormat::Ply: return "ply";
    case ExportFormat::Stl: return "stl";
  }
  return "glb";
}

const char* to_string(SessionState state) {
  switch (state) {
    case SessionState::Running: return "running";
    case SessionState::Paused: return "paused";
    case SessionState::Converged: return "converged";
    case SessionState::Stopped: return "stopped";
  }
  return "running";
}

FrameFormat parse_frame_format(const json& value, const std::string& pointer) {
  return read_enum(value, pointer, {"draco", "glb"}) == 0 ? FrameFormat::Draco : FrameFormat::Glb;
}

ExportFormat parse_export_format(const json& value, const std::string& pointer) {
  static constexpr std::array<ExportFormat, 5> kFormats = {
      ExportFormat::Glb, ExportFormat::Obj, ExportFormat::Off, ExportFormat::Ply,
      ExportFormat::Stl};
  return kFormats[read_enum(value, pointer, {"glb", "obj", "off", "ply", "stl"})];
}

SessionState parse_session_state(const json& value, const std::string& pointer) {
  static constexpr std::array<SessionState, 4> kStates = {
      SessionState::Running, SessionState::Paused, SessionState::Converged,
      SessionState::Stopped};
  return kStates[read_enum(value, pointer, {"running", "paused", "converged", "stopped"})];
}

ClientMessage parse_client_message(const std::string& text) {
  check_size(text);
  return parse_client_message_json(parse_json_strict(text));
}

ClientMessage parse_client_message_json(const json& doc) {
  const std::string type = read_envelope(doc);
  return read_client(doc, type);
}

ServerMessage parse_server_message(const std::string& text) {
  check_size(text);
  return parse_server_message_json(parse_json_strict(text));
}

ServerMessage parse_server_message_json(const json& doc) {
  const std::string type = read_envelope(doc);
  return read_server(doc, type);
}

const char* message_type(const ClientMessage& message) {
  return std::visit(
      [](const auto& m) { return TypeName<std::decay_t<decltype(m)>>::value; }, message);
}

const char* message_type(const ServerMessage& message) {
  return std::visit(
      [](const auto& m) { return TypeName<std::decay_t<decltype(m)>>::value; }, message);
}

json to_json(const ClientMessage& message) {
  return std::visit([](const auto& m) { return message_json(m); }, message);
}

json to_json(const ServerMessage& message) {
  return std::visit([](const auto& m) { return message_json(m); }, message);
}

StatusMessage make_status(const engine::IterationStatus& status, const engine::Mesh& mesh,
                          SessionState state) {
  const engine::AngleStats angles = engine::angle_stats(mesh);
  StatusMessage m;
  m.iteration = status.iteration;
  m.energy = status.energy;
  m.ecvt = status.ecvt;
  m.area = status.area;
  m.volume = status.volume;
  m.t = status.t;
  m.pressure = status.pressure;
  m.grad_norm = status.grad_norm;
  m.min_angle_deg = angles.min_angle_deg;
  m.frac_min_angle_below_30 = angles.frac_min_angle_below_30;
  m.vertices = mesh.num_vertices();
  m.faces = mesh.num_faces();
  m.components = engine::build_topology(mesh).components;
  m.flips = status.flips;
  m.converged = state == SessionState::Converged;
  m.state = state;
  m.seconds = status.seconds;
  m.orientable = status.orientable;
  return m;
}

ErrorMessage make_error(const std::exception& error) {
  if (const auto* problem = dynamic_cast<const ProblemError*>(&error)) {
    return {kErrorInvalidInput, problem->message(), problem->field()};
  }
  if (const auto* invalid = dynamic_cast<const engine::InvalidInput*>(&error)) {
    // Engine fields are JSON pointers only when they start with "/"; "vertex 12" is not one.
    const std::string& field = invalid->field();
    if (field.empty() || field[0] == '/') return {kErrorInvalidInput, invalid->what(), field};
    return {kErrorInvalidInput, invalid->what(), ""};
  }
  return {kErrorInternal, error.what(), ""};
}

ExportResultMessage make_export_result(const engine::Mesh& mesh, ExportFormat format) {
  ExportResultMessage m;
  m.format = format;
  switch (format) {
    case ExportFormat::Glb: {
      FrameOptions options;
      options.format = FrameFormat::Glb;  // an export is a file: no decoder should be needed
      m.encoding = "base64";
      m.data = base64_encode(encode_mesh_glb(mesh, options));
      break;
    }
    case ExportFormat::Stl:
      m.encoding = "base64";
      m.data = base64_encode(engine::write_mesh_string(mesh, engine::MeshFormat::Stl));
      break;
    case ExportFormat::Obj:
    case ExportFormat::Off:
    case ExportFormat::Ply: {
      const engine::MeshFormat mf = format == ExportFormat::Obj   ? engine::MeshFormat::Obj
                                    : format == ExportFormat::Off ? engine::MeshFormat::Off
                                                                  : engine::MeshFormat::Ply;
      m.encoding = "utf8";
      m.data = engine::write_mesh_string(mesh, mf);
      break;
    }
  }
  return m;
}

std::string base64_encode(const std::string& bytes) {
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const std::uint32_t v = (std::uint32_t{static_cast<unsigned char>(bytes[i])} << 16) |
                            (std::uint32_t{static_cast<unsigned char>(bytes[i + 1])} << 8) |
                            std::uint32_t{static_cast<unsigned char>(bytes[i + 2])};
    out += kBase64Alphabet[(v >> 18) & 63];
    out += kBase64Alphabet[(v >> 12) & 63];
    out += kBase64Alphabet[(v >> 6) & 63];
    out += kBase64Alphabet[v & 63];
  }
  const std::size_t rest = bytes.size() - i;
  if (rest > 0) {
    std::uint32_t v = std::uint32_t{static_cast<unsigned char>(bytes[i])} << 16;
    if (rest == 2) v |= std::uint32_t{static_cast<unsigned char>(bytes[i + 1])} << 8;
    out += kBase64Alphabet[(v >> 18) & 63];
    out += kBase64Alphabet[(v >> 12) & 63];
    out += rest == 2 ? kBase64Alphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string base64_decode(const std::string& text) {
  std::array<int, 256> value;
  value.fill(-1);
  for (int k = 0; k < 64; ++k) value[static_cast<unsigned char>(kBase64Alphabet[k])] = k;
  if (text.size() % 4 != 0) fail("", "expected base64 text (a multiple of 4 characters)");
  std::string out;
  out.reserve(text.size() / 4 * 3);
  for (std::size_t i = 0; i < text.size(); i += 4) {
    const bool last = i + 4 == text.size();
    int pad = 0;
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < 4; ++k) {
      const char c = text[i + k];
      if (c == '=' && last && k >= 2) {
        ++pad;
        v <<= 6;
        continue;
      }
      const int d = value[static_cast<unsigned char>(c)];
      if (d < 0 || pad > 0) {
        fail("", "invalid base64 character at offset " + std::to_string(i + k));
      }
      v = (v << 6) | static_cast<std::uint32_t>(d);
    }
    out += static_cast<char>((v >> 16) & 0xff);
    if (pad < 2) out += static_cast<char>((v >> 8) & 0xff);
    if (pad < 1) out += static_cast<char>(v & 0xff);
  }
  return out;
}

}  // namespace plateau::protocol
