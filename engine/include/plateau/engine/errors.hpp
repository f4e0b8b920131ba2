// Exceptions raised at the engine's API boundary. Messages name the field or element at fault.
#pragma once
#include <stdexcept>
#include <string>

namespace plateau::engine {

/// Base of every error the engine reports to its callers.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The caller's input cannot be used. `field` is a JSON-pointer-like path ("/boundaries/0/radius")
/// or the name of the mesh element at fault ("vertex 12"); `what()` is "field: message".
class InvalidInput : public Error {
 public:
  InvalidInput(std::string field, const std::string& message)
      : Error(field.empty() ? message : field + ": " + message), field_(std::move(field)) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

/// A computation produced a non-finite or otherwise unusable result.
class NumericalFailure : public Error {
 public:
  using Error::Error;
};

}  // namespace plateau::engine
