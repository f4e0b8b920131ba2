// libFuzzer harness: the problem parser (protocol/problem_json.cpp) on arbitrary bytes. Bad input
// must end in engine::InvalidInput (ProblemError is one) naming a field; any other exception,
// a crash or a sanitizer report is a finding.
#include "plateau/protocol/problem_json.hpp"

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    plateau::protocol::BoundarySources sources;
    const plateau::engine::Problem problem = plateau::protocol::parse_problem_text(text, sources);
    // A parsed problem writes back and parses again (the inverse the server relies on).
    const std::string again = plateau::protocol::problem_to_json(problem).dump();
    plateau::protocol::parse_problem_text(again);
  } catch (const plateau::engine::InvalidInput&) {
  }
  return 0;
}
