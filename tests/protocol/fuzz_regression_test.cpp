// Inputs that crashed a parser, kept as named regression tests (their files are also in the
// fuzzers' seed corpus, tests/fuzz/corpus, which every fuzz run replays first). Each must now
// end in engine::InvalidInput naming what is wrong, with no crash, hang or sanitizer report.
#include "plateau/engine/errors.hpp"
#include "plateau/protocol/frame.hpp"
#include "support/temp_dir.hpp"

#include <doctest/doctest.h>

#include <filesystem>
#include <string>

namespace {

std::string corpus_file(const std::string& fuzzer, const std::string& name) {
  const std::filesystem::path path =
      std::filesystem::path(PLATEAU_SOURCE_DIR) / "tests" / "fuzz" / "corpus" / fuzzer / name;
  const std::string bytes = plateau::test::read_file(path);
  INFO(path);
  REQUIRE_FALSE(bytes.empty());
  return bytes;
}

// The decoder's message for `name`, which must be refused.
std::string frame_refusal(const std::string& name) {
  const std::string glb = corpus_file("frame_decode", name);
  try {
    plateau::protocol::decode_frame_glb(glb);
  } catch (const plateau::engine::InvalidInput& e) {
    CHECK(e.field() == "frame");
    return e.what();
  }
  FAIL(name << " decoded");
  return "";
}

}  // namespace

// The plain frame of a 29-vertex cap with accessor 0's count set to 2^62: count * 12 bytes
// wrapped to 0, passed the bounds check, and the decoder allocated 2^64 floats (bad_alloc, an
// exception the callers do not expect).
TEST_CASE("fuzz regression: frame_decode accessor count overflow is refused") {
  CHECK(frame_refusal("regression_accessor_count_overflow.glb").find("accessor exceeds its bufferView") !=
        std::string::npos);
}

// byteOffset 2^64 - 1 on bufferView 0: offset + length wrapped past the BIN chunk's size and
// substr threw std::out_of_range.
TEST_CASE("fuzz regression: frame_decode bufferView offset overflow is refused") {
  CHECK(frame_refusal("regression_view_offset_overflow.glb").find("bufferView exceeds the BIN chunk") !=
        std::string::npos);
}

// An accessor byteOffset of 2^64 - 8: the sum wrapped, and memcpy read far outside the view
// (ASan: unknown-crash / SEGV).
TEST_CASE("fuzz regression: frame_decode accessor offset overflow is refused") {
  CHECK(frame_refusal("regression_accessor_offset_overflow.glb").find("accessor exceeds its bufferView") !=
        std::string::npos);
}

// "count": 1e300: converting the double to size_t was undefined behaviour (UBSan
// float-cast-overflow).
TEST_CASE("fuzz regression: frame_decode non-integer count is refused") {
  CHECK(frame_refusal("regression_float_count.glb").find("expected a non-negative integer") !=
        std::string::npos);
}
