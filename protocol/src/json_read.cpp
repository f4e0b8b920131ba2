// Strict JSON readers shared by the problem file, the session messages and job records.
#include "json_read.hpp"

#include <cmath>
#include <utility>
#include <vector>

namespace plateau::protocol {
namespace detail {

using json = nlohmann::json;
using engine::Vec3;

std::string escape_token(const std::string& key) {
  std::string out;
  out.reserve(key.size());
  for (char c : key) {
    if (c == '~') {
      out += "~0";
    } else if (c == '/') {
      out += "~1";
    } else {
      out += c;
    }
  }
  return out;
}

std::string child(const std::string& ptr, const std::string& key) {
  return ptr + "/" + escape_token(key);
}

std::string child(const std::string& ptr, std::size_t index) {
  return ptr + "/" + std::to_string(index);
}

void fail(const std::string& ptr, const std::string& message) {
  throw ProblemError(ptr, message);
}

void check_fields(const json& object, const std::string& ptr,
                  std::initializer_list<const char*> allowed) {
  for (const auto& item : object.items()) {
    bool known = false;
    for (const char* name : allowed) known = known || item.key() == name;
    if (!known) fail(child(ptr, item.key()), "unknown field");
  }
}

const json& require_object(const json& value, const std::string& ptr) {
  if (!value.is_object()) fail(ptr, "expected an object");
  return value;
}

const json& require_member(const json& object, const std::string& ptr, const char* name,
                           const std::string& expected) {
  const auto it = object.find(name);
  if (it == object.end()) fail(child(ptr, name), "missing; expected " + expected);
  return *it;
}

bool is_finite_number(const json& value) {
  return value.is_number() && std::isfinite(value.get<double>());
}

double read_finite(const json& value, const std::string& ptr) {
  if (!is_finite_number(value)) fail(ptr, "expected a finite number");
  return value.get<double>();
}

double read_positive(const json& value, const std::string& ptr) {
  if (!is_finite_number(value) || !(value.get<double>() > 0.0)) {
    fail(ptr, "expected a positive number");
  }
  return value.get<double>();
}

// Lengths, and volumes and 1/length quantities below, stay within the coordinate scale so that
// squares and cubes in the engine neither overflow nor underflow.
double read_length(const json& value, const std::string& ptr) {
  const double length = read_positive(value, ptr);
  if (length < 1.0 / kMaxCoordinate || length > kMaxCoordinate) {
    fail(ptr, "expected a positive number between 1e-9 and 1e9");
  }
  return length;
}

double read_bounded(const json& value, const std::string& ptr, double bound, const char* message) {
  const double x = read_finite(value, ptr);
  if (std::abs(x) > bound) fail(ptr, message);
  return x;
}

Vec3 read_vec3(const json& value, const std::string& ptr) {
  static const char* const kExpected = "expected an array of 3 finite numbers";
  if (!value.is_array() || value.size() != 3) fail(ptr, kExpected);
  Vec3 out;
  for (int i = 0; i < 3; ++i) {
    if (!is_finite_number(value[i])) fail(ptr, kExpected);
    out[i] = value[i].get<double>();
  }
  if (out.cwiseAbs().maxCoeff() > kMaxCoordinate) {
    fail(ptr, "expected an array of 3 numbers of magnitude at most 1e9");
  }
  return out;
}

namespace {

// Integers may be written 1000 or 1e3 or 1000.0: JSON Schema's "integer" accepts all three.
bool integral_value(const json& value, long double* out) {
  if (value.is_number_unsigned()) {
    *out = static_cast<long double>(value.get<std::uint64_t>());
  } else if (value.is_number_integer()) {
    *out = static_cast<long double>(value.get<std::int64_t>());
  } else if (is_finite_number(value)) {
    const double x = value.get<double>();
    if (std::floor(x) != x) return false;
    *out = x;
  } else {
    return false;
  }
  return true;
}

}  // namespace

int read_int(const json& value, const std::string& ptr, int lo, int hi) {
  long double x = 0;
  if (!integral_value(value, &x) || x < lo || x > hi) {
    fail(ptr, "expected an integer between " + std::to_string(lo) + " and " + std::to_string(hi));
  }
  return static_cast<int>(x);
}

std::uint64_t read_seed(const json& value, const std::string& ptr) {
  static const char* const kExpected = "expected a non-negative integer below 2^64";
  if (value.is_number_unsigned()) return value.get<std::uint64_t>();
  long double x = 0;
  // 2^64 as a long double is exact; any integral double below it fits in uint64_t.
  if (!integral_value(value, &x) || x < 0 || x >= 18446744073709551616.0L) fail(ptr, kExpected);
  return static_cast<std::uint64_t>(x);
}

std::size_t read_enum(const json& value, const std::string& ptr,
                      std::initializer_list<const char*> names) {
  if (value.is_string()) {
    std::size_t index = 0;
    for (const char* name : names) {
      if (value.get_ref<const std::string&>() == name) return index;
      ++index;
    }
  }
  std::string expected = names.size() == 2 ? "expected " : "expected one of ";
  std::size_t index = 0;
  for (const char* name : names) {
    if (index > 0) expected += (names.size() == 2) ? " or " : ", ";
    expected += std::string("\"") + name + "\"";
    ++index;
  }
  fail(ptr, expected);
}

double read_number_or_null(const json& value, const std::string& ptr) {
  if (value.is_null()) return std::nan("");
  if (!is_finite_number(value)) fail(ptr, "expected a finite number or null");
  return value.get<double>();
}

bool read_bool(const json& value, const std::string& ptr) {
  if (!value.is_boolean()) fail(ptr, "expected true or false");
  return value.get<bool>();
}

const std::string& read_string(const json& value, const std::string& ptr) {
  if (!value.is_string()) fail(ptr, "expected a string");
  return value.get_ref<const std::string&>();
}

const std::string& read_name(const json& value, const std::string& ptr) {
  static const char* const kExpected = "expected a snake_case name ([a-z][a-z0-9_]*, at most 64)";
  if (!value.is_string()) fail(ptr, kExpected);
  const std::string& s = value.get_ref<const std::string&>();
  bool ok = !s.empty() && s.size() <= 64 && s[0] >= 'a' && s[0] <= 'z';
  for (char c : s) ok = ok && ((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_');
  if (!ok) fail(ptr, kExpected);
  return s;
}

// nlohmann's messages start with "[json.exception.parse_error.101] "; the tag helps nobody.
std::string strip_exception_tag(const std::string& what) {
  if (!what.empty() && what[0] == '[') {
    const auto end = what.find("] ");
    if (end != std::string::npos) return what.substr(end + 2);
  }
  return what;
}

}  // namespace detail

namespace {

using json = nlohmann::json;
using detail::child;
using detail::escape_token;
using detail::fail;
using detail::strip_exception_tag;

// Builds the DOM like json::parse, but rejects duplicate keys (json::parse silently keeps the
// last one, which hides typos in hand-written files) and reports the byte offset of every
// syntax error, including number overflow, which json::parse reports without a position.
class StrictDomBuilder final : public json::json_sax_t {
 public:
  explicit StrictDomBuilder(json& root) : root_(root) {}

  bool null() override { return add(nullptr) != nullptr; }
  bool boolean(bool value) override { return add(value) != nullptr; }
  bool number_integer(number_integer_t value) override { return add(value) != nullptr; }
  bool number_unsigned(number_unsigned_t value) override { return add(value) != nullptr; }
  bool number_float(number_float_t value, const string_t& /*text*/) override {
    return add(value) != nullptr;
  }
  bool string(string_t& value) override { return add(std::move(value)) != nullptr; }
  // Only the binary formats (CBOR, MessagePack...) produce these; JSON text never does.
  bool binary(binary_t& /*value*/) override { fail(pointer(), "unexpected binary value"); }

  bool start_object(std::size_t /*size*/) override { return open(json::object()); }
  bool start_array(std::size_t /*size*/) override { return open(json::array()); }
  bool end_object() override { return close(); }
  bool end_array() override { return close(); }

  bool key(string_t& name) override {
    const json& object = *stack_.back().value;
    if (object.contains(name)) fail(child(pointer(), name), "duplicate field");
    key_ = std::move(name);
    return true;
  }

  bool parse_error(std::size_t position, const std::string& /*last_token*/,
                   const json::exception& error) override {
    fail("", "malformed JSON at byte " + std::to_string(position) + ": " +
                 strip_exception_tag(error.what()));
  }

 private:
  struct Frame {
    json* value;
    std::string token;  // this container's pointer token in its parent
  };

  std::string pointer() const {
    std::string out;
    for (std::size_t i = 1; i < stack_.size(); ++i) out += "/" + stack_[i].token;
    return out;
  }

  // Pointers into a parent array stay valid while a child is open: the parent only grows after
  // the child is closed and popped.
  json* add(json value) {
    if (stack_.empty()) {
      root_ = std::move(value);
      return &root_;
    }
    json& parent = *stack_.back().value;
    if (parent.is_array()) {
      parent.push_back(std::move(value));
      return &parent.back();
    }
    json& slot = parent[key_];
    slot = std::move(value);
    return &slot;
  }

  bool open(json container) {
    std::string token;
    if (!stack_.empty()) {
      const json& parent = *stack_.back().value;
      token = parent.is_array() ? std::to_string(parent.size()) : escape_token(key_);
    }
    json* value = add(std::move(container));
    stack_.push_back({value, std::move(token)});
    return true;
  }

  bool close() {
    stack_.pop_back();
    return true;
  }

  json& root_;
  std::vector<Frame> stack_;
  std::string key_;
};

}  // namespace

json parse_json_strict(const std::string& text) {
  json doc;
  StrictDomBuilder builder(doc);
  if (!json::sax_parse(text, &builder)) fail("", "malformed JSON");
  return doc;
}

}  // namespace plateau::protocol
