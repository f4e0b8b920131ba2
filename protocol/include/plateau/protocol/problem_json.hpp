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
inline constexpr std::size_t kMaxMeshDataBytes = std::size_t{64} << 20;  // 64 MiB
/// Bound on |coordinate| and lengths; lengths are at least 1/kMaxCoordinate, volumes lie in
/// [kMaxCoordinate^-3, kMaxCoordinate^3], |t| and |pressure| at most kMaxCoordinate.
inline constexpr double kMaxCoordinate = 1e9;

/// Parses a problem document. Unknown fields are rejected at every level. Throws ProblemError
/// (or engine::InvalidInput from the mesh reader, field "/initial/data") naming the field.
engine::Problem parse_problem(const nlohmann::json& doc);

/// Parses problem text. Malformed JSON or a duplicate key gives a ProblemError: field "" and the
/// count of bytes read when the syntax error was found, or the duplicate key's pointer.
engine::Problem parse_problem_text(const std::string& text);

/// The document parse_problem reads back into an equal problem; every field is written out
/// (a mesh initial surface as OBJ text). time_limit is omitted when there is none.
nlohmann::json problem_to_json(const engine::Problem& problem);

/// Parses JSON text like json::parse, but a duplicate key or a syntax error is a ProblemError
/// (the duplicate's pointer, or "" with the byte offset). Shared by every document we read.
nlohmann::json parse_json_strict(const std::string& text);

/// The "control" object of a problem file at `pointer` ({"t": x | "auto"}, {"pressure": p},
/// {"volume": V}); throws ProblemError below `pointer`.
engine::Control parse_control(const nlohmann::json& value, const std::string& pointer);
/// The "boundaries" array of a problem file at `pointer`; throws ProblemError below `pointer`.
std::vector<engine::Curve> parse_boundaries(const nlohmann::json& value,
                                            const std::string& pointer);
/// The inverses of parse_control and parse_boundaries.
nlohmann::json control_to_json(const engine::Control& control);
nlohmann::json boundaries_to_json(const std::vector<engine::Curve>& boundaries);

}  // namespace plateau::protocol
