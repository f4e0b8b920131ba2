// The problem file: JSON <-> engine::Problem, with errors that name the offending field.
#pragma once
#include "plateau/engine/errors.hpp"
#include "plateau/engine/problem.hpp"

#include <nlohmann/json.hpp>

#include <cstddef>
#include <string>
#include <vector>

namespace plateau::protocol {

/// A problem document that cannot be used. field() is the JSON pointer of the offending value
/// ("/boundaries/1/points/3", "" for the document itself); message() says what was expected.
class ProblemError : public engine::InvalidInput {
 public:
  ProblemError(std::string field, std::string message)
      : engine::InvalidInput(field, message), message_(std::move(message)) {}
  /// The message without the field prefix (what() is "field: message").
  const std::string& message() const { return message_; }

 private:
  std::string message_;
};

/// Limits of the problem format (also quoted in error messages).
inline constexpr int kMinVertices = 20;
inline constexpr int kMaxVertices = 2000000;
inline constexpr int kMinPolylinePoints = 3;
inline constexpr int kMaxPolylinePoints = 100000;
inline constexpr int kMaxBoundaries = 1000;
/// An open polyline (a fixed stretch of a loop closed by cables) has at least 2 points.
inline constexpr int kMinOpenPolylinePoints = 2;
/// Bodies of a bubble cluster, at most.
inline constexpr int kMaxBodies = 100;
/// Steps of a boundary process ("process": {"steps": N}), at most; the default is 10.
inline constexpr int kMaxProcessSteps = 10000;
inline constexpr std::size_t kMaxMeshDataBytes = std::size_t{64} << 20;  // 64 MiB
/// Bound on |coordinate| and lengths; lengths are at least 1/kMaxCoordinate, volumes lie in
/// [kMaxCoordinate^-3, kMaxCoordinate^3], |t| and |pressure| at most kMaxCoordinate.
inline constexpr double kMaxCoordinate = 1e9;

/// Where each engine boundary came from in the document's "boundaries" array. The document
/// mixes circles, polylines, on_surface boundaries and cables in one array; engine::Problem keeps
/// them in three vectors (boundaries, surface_boundaries, cables). Entry k of each vector here
/// is the document index of element k of the matching engine vector.
struct BoundarySources {
  std::vector<int> curves;    ///< Problem::boundaries (circles and polylines)
  std::vector<int> surfaces;  ///< Problem::surface_boundaries (on_surface)
  std::vector<int> cables;    ///< Problem::cables
  /// The order problem_to_json writes: curves, then on_surface boundaries, then cables.
  static BoundarySources canonical(const engine::Problem& problem);
};

/// Parses a problem document. Unknown fields are rejected at every level. Throws ProblemError
/// (or engine::InvalidInput from the mesh reader, field "/initial/data") naming the field.
/// Besides the types of each value it checks what the engine needs of their combination, so a
/// server can refuse a problem before queueing it: open polylines and cables form one closed
/// loop end to end (and nothing else is a boundary then); an on_surface boundary is the only
/// boundary; "bodies" take no "boundaries" and no "control"; "support" only with bodies, a
/// plane; "process" moves circles and closed polylines into curves of the same kinds.
engine::Problem parse_problem(const nlohmann::json& doc);
/// As above, also saying where each engine boundary came from.
engine::Problem parse_problem(const nlohmann::json& doc, BoundarySources& sources);

/// Parses problem text. Malformed JSON or a duplicate key gives a ProblemError: field "" and the
/// count of bytes read when the syntax error was found, or the duplicate key's pointer.
engine::Problem parse_problem_text(const std::string& text);
engine::Problem parse_problem_text(const std::string& text, BoundarySources& sources);

/// The document's pointer for a field the engine named in its own terms: "/boundaries/K..."
/// (engine curve K; with no curves, on_surface boundary K), "/surface_boundaries/K..." and
/// "/cables/K..." become "/boundaries/<document index>...". Other fields ("/bodies/1/volume",
/// "/support/normal", "/process/to/0", "vertex 12") come back unchanged, as do indices the
/// sources do not cover.
std::string document_pointer(const std::string& engine_field, const BoundarySources& sources);
/// `error` with its field translated by document_pointer (the message kept).
engine::InvalidInput in_document(const engine::InvalidInput& error,
                                 const BoundarySources& sources);

/// The document parse_problem reads back into an equal problem; every field is written out
/// (a mesh initial surface as OBJ text). time_limit is omitted when there is none; bodies,
/// support and process when the problem has none. Boundaries are written in the order of
/// BoundarySources::canonical.
nlohmann::json problem_to_json(const engine::Problem& problem);

/// Parses JSON text like json::parse, but a duplicate key or a syntax error is a ProblemError
/// (the duplicate's pointer, or "" with the byte offset). Shared by every document we read.
nlohmann::json parse_json_strict(const std::string& text);

/// The "control" object of a problem file at `pointer` ({"t": x | "auto"}, {"pressure": p},
/// {"volume": V}); throws ProblemError below `pointer`.
engine::Control parse_control(const nlohmann::json& value, const std::string& pointer);
/// What holds one body, from an object at `pointer` with exactly one of "volume" (a positive
/// volume) and "pressure" (a positive p = 2H up to 1e9); the object's other members are the
/// caller's to check. Throws ProblemError below `pointer`.
engine::BodyControl parse_body_control(const nlohmann::json& object, const std::string& pointer);
nlohmann::json body_control_to_json(const engine::BodyControl& control);
/// An array of fixed closed curves (circles and closed polylines) at `pointer`, as a
/// set_boundaries message and a process's "to" carry them; throws ProblemError below `pointer`
/// (on_surface boundaries, cables and open polylines are refused: they need a problem).
std::vector<engine::Curve> parse_boundaries(const nlohmann::json& value,
                                            const std::string& pointer);
/// An array of boundaries that move (a set_boundaries message): circles and closed polylines,
/// returned in order, and {"type": "on_surface", "surface": {...}} items giving the new position
/// of the on_surface boundaries' supports, in order, into `supports`. Throws ProblemError below
/// `pointer`.
std::vector<engine::Curve> parse_moved_boundaries(const nlohmann::json& value,
                                                  const std::string& pointer,
                                                  std::vector<engine::Surface>& supports);
/// A support surface {"type": "plane", "point", "normal"} | {"type": "sphere", "center",
/// "radius"} | {"type": "cylinder", "point", "axis", "radius"} at `pointer`, and its inverse.
engine::Surface parse_surface(const nlohmann::json& value, const std::string& pointer);
nlohmann::json surface_to_json(const engine::Surface& surface);
/// The inverses of parse_control and parse_boundaries (open polylines get "closed": false).
nlohmann::json control_to_json(const engine::Control& control);
nlohmann::json boundaries_to_json(const std::vector<engine::Curve>& boundaries);

}  // namespace plateau::protocol
