// A request the server refuses: an HTTP status plus the protocol's error body.
#pragma once
#include "plateau/engine/problem.hpp"
#include "plateau/protocol/messages.hpp"

#include <nlohmann/json.hpp>

#include <stdexcept>
#include <string>

namespace plateau::server {

/// Thrown by the job manager and the sessions' checks; HTTP routes turn it into `status` with
/// the JSON body {code, message, pointer}, sessions into an error message.
class ApiError : public std::runtime_error {
 public:
  ApiError(int status, std::string code, const std::string& message, std::string pointer = "")
      : std::runtime_error(message),
        status_(status),
        error_{std::move(code), message, std::move(pointer)} {}

  int status() const { return status_; }
  const protocol::ErrorMessage& error() const { return error_; }

 private:
  int status_;
  protocol::ErrorMessage error_;
};

/// Throws ApiError(413, too_large) when the problem asks for more than `max_vertices` vertices
/// (its "vertices", or a user mesh's vertex count). `prefix` is the problem's JSON pointer in
/// the enclosing document ("" for a bare problem, "/problem" inside a message or envelope).
void check_vertex_limit(const engine::Problem& problem, int max_vertices,
                        const std::string& prefix);

/// Compact JSON text that never throws on invalid UTF-8: error messages quote client input (an
/// HTTP body is not UTF-8-checked, a parse error can stop inside a multi-byte character), and
/// such bytes become U+FFFD instead of turning an answer into an exception.
std::string dump_json(const nlohmann::json& doc);

/// The error with its pointer moved under `prefix` (a problem error inside an envelope).
protocol::ErrorMessage prefixed(protocol::ErrorMessage error, const std::string& prefix);

}  // namespace plateau::server
