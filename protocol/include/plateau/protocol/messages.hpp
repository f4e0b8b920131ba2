// Session messages: the JSON a client and the server exchange over a WebSocket.
//
// Every message is one JSON object {"protocol": 1, "type": "...", ...}; frames (the mesh) travel
// separately as binary .glb messages (frame.hpp). Parsing is strict like the problem file's:
// unknown fields are rejected and every error is a ProblemError naming the JSON pointer of the
// offending value ("/control/volume: expected a positive number"). The JSON Schemas in
// protocol/schema/ describe the same documents.
#pragma once
#include "plateau/engine/curve.hpp"
#include "plateau/engine/mesh.hpp"
#include "plateau/engine/problem.hpp"
#include "plateau/engine/solver.hpp"
#include "plateau/protocol/problem_json.hpp"

#include <nlohmann/json.hpp>

#include <cstddef>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace plateau::protocol {

/// The value of "protocol" on every message; a message with another value is rejected.
inline constexpr int kProtocolVersion = 1;
/// Largest message text accepted: a problem may embed a 64 MiB mesh (kMaxMeshDataBytes), and
/// JSON escaping plus the rest of the document need room beside it.
inline constexpr std::size_t kMaxMessageBytes = std::size_t{80} << 20;  // 80 MiB
/// Bounds of step.count and start.options.max_frame_rate (frames per second).
inline constexpr int kMaxStepCount = 1000000;
inline constexpr double kMaxFrameRate = 240.0;
inline constexpr double kDefaultFrameRate = 30.0;

/// How frames are encoded: Draco-compressed .glb (KHR_draco_mesh_compression) or plain .glb.
enum class FrameFormat { Draco, Glb };
/// Formats of an export: binary glTF, or the engine's mesh files.
enum class ExportFormat { Glb, Obj, Off, Ply, Stl };
/// What a session is doing, as reported in status messages.
enum class SessionState { Running, Paused, Converged, Stopped };

/// "draco" | "glb", and back; the parse functions throw ProblemError(pointer, ...) otherwise.
const char* to_string(FrameFormat format);
/// "glb" | "obj" | "off" | "ply" | "stl".
const char* to_string(ExportFormat format);
/// "running" | "paused" | "converged" | "stopped".
const char* to_string(SessionState state);
FrameFormat parse_frame_format(const nlohmann::json& value, const std::string& pointer);
ExportFormat parse_export_format(const nlohmann::json& value, const std::string& pointer);
SessionState parse_session_state(const nlohmann::json& value, const std::string& pointer);

// ---------------------------------------------------------------------------------------------
// Client -> server.

/// Options of a session, fixed at start.
struct SessionOptions {
  FrameFormat frame_format = FrameFormat::Draco;
  double max_frame_rate = kDefaultFrameRate;  ///< frames per second, in (0, kMaxFrameRate]
  bool normals = false;  ///< frames carry NORMAL (otherwise the client computes normals)
};

/// Starts (or restarts) the session's solver on a problem. JSON: {"problem": {...problem file},
/// "options": {"frame_format": "draco", "max_frame_rate": 30}}; options and its fields optional.
struct StartMessage {
  engine::Problem problem;
  SessionOptions options;
  /// Where the problem's boundaries came from in the document (for engine errors' pointers).
  BoundarySources sources;
};
/// Changes the shape controls mid-run, continuing from the current surface. JSON: any of
/// {"control": {"t": 0.5}} (a film's control, as in the problem file), {"bodies": [{"volume": 1},
/// {"pressure": 3}]} (a cluster: one entry per body, in order) and {"cables": [{"length": 2.5}]}
/// (one entry per cable, in the order of the problem's cable boundaries); at least one.
struct SetControlMessage {
  std::optional<engine::Control> control;
  std::vector<engine::BodyControl> bodies;
  std::vector<double> cable_lengths;
};
/// Replaces the boundary curves (circles and closed polylines only). JSON: {"boundaries": [...],
/// "warm_start": true}; with warm_start
/// the solver continues from its current mesh (same curve count), otherwise it rebuilds the
/// initial surface. warm_start is optional, default true.
struct SetBoundariesMessage {
  std::vector<engine::Curve> boundaries;
  /// New positions of the on_surface boundaries' supports ({"type": "on_surface", "surface":
  /// {...}} items, in order; empty: they stay). The contact lines follow their supports.
  std::vector<engine::Surface> supports;
  bool warm_start = true;
};
/// Asks for a new vertex count. JSON: {"vertices": 2000}, within [kMinVertices, kMaxVertices].
struct SetVerticesMessage {
  int vertices = 1000;
};
/// Suspends the solver between iterations. JSON: no fields.
struct PauseMessage {};
/// Continues a paused solver. JSON: no fields.
struct ResumeMessage {};
/// Runs `count` iterations of a paused solver, then pauses again. JSON: {"count": 1} (optional).
struct StepMessage {
  int count = 1;  ///< in [1, kMaxStepCount]
};
/// Stops the solver for good; the server answers with done. JSON: no fields.
struct StopMessage {};
/// Asks for the current surface as a file; answered by export_result. JSON: {"format": "obj"}.
struct ExportMessage {
  ExportFormat format = ExportFormat::Glb;
};

/// Asks for a pong, at any time (a liveness check). JSON: {"token": "..."} (optional, at most
/// kMaxPingToken characters), echoed in the pong.
struct PingMessage {
  std::string token;
};
inline constexpr std::size_t kMaxPingToken = 256;

using ClientMessage =
    std::variant<StartMessage, SetControlMessage, SetBoundariesMessage, SetVerticesMessage,
                 PauseMessage, ResumeMessage, StepMessage, StopMessage, ExportMessage,
                 PingMessage>;

// ---------------------------------------------------------------------------------------------
// Server -> client.

/// Metrics of the session's current state (sent with, or instead of, a frame). Non-finite
/// numbers travel as null and come back as NaN.
struct StatusMessage {
  int iteration = 0;
  double energy = 0.0;
  double ecvt = 0.0;
  double area = 0.0;
  double volume = 0.0;
  double t = 0.0;
  double pressure = 0.0;
  double grad_norm = 0.0;
  double min_angle_deg = 0.0;
  double frac_min_angle_below_30 = 0.0;
  int vertices = 0;
  int faces = 0;
  int components = 0;
  int flips = 0;
  bool converged = false;
  SessionState state = SessionState::Running;
  double seconds = 0.0;  ///< wall time since start
  bool orientable = true;  ///< false while the film is one-sided; optional in JSON (default true)
  /// A boundary process's step (0 = the first solve); -1 (absent in JSON) outside a process.
  int step = -1;
};

/// Event kinds the server sends; the field is an open set of snake_case names, these are the
/// ones clients should recognise.
inline constexpr const char* kEventTopologyChange = "topology_change";
inline constexpr const char* kEventVertexCountChange = "vertex_count_change";
inline constexpr const char* kEventConverged = "converged";
inline constexpr const char* kEventWarmStart = "warm_start";
inline constexpr const char* kEventStarted = "started";
/// A boundary process started a step: data {"step", "steps", "iteration"} (step 0 = the first
/// solve).
inline constexpr const char* kEventProcessStep = "process_step";
/// The server is shutting down (a drain): the connection closes next with 1001; data
/// {"reconnect": true}. A client reconnects, behind a proxy to another replica.
inline constexpr const char* kEventGoingAway = "going_away";

/// Something happened that a client may show ("split into 2 components"). data is an object
/// with kind-specific members ({"components": 2}).
struct EventMessage {
  std::string kind;  ///< snake_case, e.g. kEventTopologyChange
  std::string message;
  nlohmann::json data = nlohmann::json::object();
};

/// Error codes; like event kinds an open set of snake_case names.
inline constexpr const char* kErrorInvalidInput = "invalid_input";  ///< bad message or problem
inline constexpr const char* kErrorBadState = "bad_state";          ///< e.g. resume before start
inline constexpr const char* kErrorTooLarge = "too_large";          ///< over a size limit
inline constexpr const char* kErrorLimit = "limit";                 ///< sessions/jobs cap reached
inline constexpr const char* kErrorNotFound = "not_found";          ///< unknown job or route
inline constexpr const char* kErrorInternal = "internal";           ///< a bug or numerical failure
inline constexpr const char* kErrorStorage = "storage";  ///< the data directory refused a write (disk full, read-only)

/// A request could not be honoured. pointer is the JSON pointer of the offending value in the
/// client's message ("" when the message as a whole is at fault). Also the body of REST errors.
struct ErrorMessage {
  std::string code;  ///< snake_case, e.g. kErrorInvalidInput
  std::string message;
  std::string pointer;
};

/// The run ended. reason is engine::to_string(StopReason) ("converged", "cancelled", ...);
/// report is make_report's JSON (report_json.hpp).
struct DoneMessage {
  std::string reason;
  std::string message;
  nlohmann::json report = nlohmann::json::object();
};

/// The answer to export: the file's bytes, as text (obj, off, ply: "utf8") or base64 (glb, stl).
struct ExportResultMessage {
  ExportFormat format = ExportFormat::Glb;
  std::string encoding;  ///< "utf8" | "base64"
  std::string data;      ///< the file's text, or its bytes in base64
};

/// The answer to ping, with its token.
struct PongMessage {
  std::string token;
};

using ServerMessage = std::variant<StatusMessage, EventMessage, ErrorMessage, DoneMessage,
                                   ExportResultMessage, PongMessage>;

// ---------------------------------------------------------------------------------------------
// Parsing and serialisation.

/// Parses a client message from text: size limit, strict JSON (duplicate keys rejected),
/// "protocol": 1, a known "type", no unknown fields. Throws ProblemError naming the pointer
/// ("/type: unknown message type \"foo\"", "/protocol: expected 1").
ClientMessage parse_client_message(const std::string& text);
/// As above on a parsed document (no size check).
ClientMessage parse_client_message_json(const nlohmann::json& doc);
/// Parses a server message (for round trips and C++ test clients); same rules and errors.
ServerMessage parse_server_message(const std::string& text);
ServerMessage parse_server_message_json(const nlohmann::json& doc);

/// The message's "type" value ("start", "status", ...).
const char* message_type(const ClientMessage& message);
const char* message_type(const ServerMessage& message);

/// The JSON documents the parse functions read back into equal messages ("protocol" and "type"
/// included).
nlohmann::json to_json(const ClientMessage& message);
nlohmann::json to_json(const ServerMessage& message);

// ---------------------------------------------------------------------------------------------
// Builders for the server.

/// A status message from the solver's metrics and the mesh (angles and components are measured
/// here, O(N)).
StatusMessage make_status(const engine::IterationStatus& status, const engine::Mesh& mesh,
                          SessionState state);
/// The error message for an exception from parsing: a ProblemError or engine::InvalidInput
/// keeps its field as the pointer (code invalid_input); anything else is code "internal".
ErrorMessage make_error(const std::exception& error);
/// The export_result for the mesh in `format` (glb through encode_mesh_glb, uncompressed).
ExportResultMessage make_export_result(const engine::Mesh& mesh, ExportFormat format);

/// RFC 4648 base64 with padding, and its inverse (throws ProblemError("", ...) on bad input).
std::string base64_encode(const std::string& bytes);
std::string base64_decode(const std::string& text);

}  // namespace plateau::protocol
