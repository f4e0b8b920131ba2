// Strict readers for the protocol's JSON documents (problem file, session messages, job
// records): each checks one value and throws ProblemError naming its JSON pointer.
#pragma once
#include "plateau/engine/mesh.hpp"
#include "plateau/protocol/problem_json.hpp"

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <string>

namespace plateau::protocol::detail {

/// RFC 6901 token escaping ("a/b" -> "a~1b"), so any key is reported unambiguously.
std::string escape_token(const std::string& key);
/// The pointer of member `key` or element `index` below `ptr`.
std::string child(const std::string& ptr, const std::string& key);
std::string child(const std::string& ptr, std::size_t index);

/// Throws ProblemError(ptr, message).
[[noreturn]] void fail(const std::string& ptr, const std::string& message);

/// Rejects any member not in `allowed`, so a misspelt option never passes silently.
void check_fields(const nlohmann::json& object, const std::string& ptr,
                  std::initializer_list<const char*> allowed);
/// The value itself if it is an object.
const nlohmann::json& require_object(const nlohmann::json& value, const std::string& ptr);
/// The member, or a "missing; expected ..." error at the member's pointer.
const nlohmann::json& require_member(const nlohmann::json& object, const std::string& ptr,
                                     const char* name, const std::string& expected);

/// A json built in code (not parsed) may hold NaN or infinity; is_number() alone accepts them.
bool is_finite_number(const nlohmann::json& value);
double read_finite(const nlohmann::json& value, const std::string& ptr);
double read_positive(const nlohmann::json& value, const std::string& ptr);
/// A positive number in [1/kMaxCoordinate, kMaxCoordinate].
double read_length(const nlohmann::json& value, const std::string& ptr);
/// A finite number with |x| <= bound; `message` is the error otherwise.
double read_bounded(const nlohmann::json& value, const std::string& ptr, double bound,
                    const char* message);
/// A finite number, or null (read as NaN): metrics that may be undefined.
double read_number_or_null(const nlohmann::json& value, const std::string& ptr);
/// An array of 3 finite numbers of magnitude at most kMaxCoordinate.
engine::Vec3 read_vec3(const nlohmann::json& value, const std::string& ptr);
/// An integer in [lo, hi]; 1000, 1e3 and 1000.0 all count as integers (as in JSON Schema).
int read_int(const nlohmann::json& value, const std::string& ptr, int lo, int hi);
/// A non-negative integer below 2^64.
std::uint64_t read_seed(const nlohmann::json& value, const std::string& ptr);
bool read_bool(const nlohmann::json& value, const std::string& ptr);
const std::string& read_string(const nlohmann::json& value, const std::string& ptr);
/// A snake_case name of at most 64 characters: open vocabularies (event kinds, error codes)
/// stay easy for clients to switch on.
const std::string& read_name(const nlohmann::json& value, const std::string& ptr);
/// Matches a string against its allowed spellings; returns the index of the match.
std::size_t read_enum(const nlohmann::json& value, const std::string& ptr,
                      std::initializer_list<const char*> names);

/// nlohmann's messages start with "[json.exception.parse_error.101] "; the tag helps nobody.
std::string strip_exception_tag(const std::string& what);

}  // namespace plateau::protocol::detail
