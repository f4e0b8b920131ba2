// libFuzzer harness: the frame decoder (protocol/frame_decode.cpp): the GLB container read by
// hand, then the glTF JSON, the accessors and the Draco buffer. Bad input must end in
// engine::InvalidInput. Two shapes of input, so that mutations reach past the container's length
// checks: bytes starting with "glTF" are decoded as they are; anything else is a glTF JSON text,
// a NUL byte and the BIN chunk's bytes, which the harness wraps in a well-formed GLB container.
#include "plateau/engine/errors.hpp"
#include "plateau/protocol/frame.hpp"

#include <cstddef>
#include <cstdint>
#include <string>

namespace {

void put_u32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out += static_cast<char>((v >> (8 * i)) & 0xFF);
}

std::string wrap_glb(const std::string& input) {
  const std::size_t nul = input.find('\0');
  std::string json = input.substr(0, nul);
  std::string bin = nul == std::string::npos ? std::string() : input.substr(nul + 1);
  while (json.size() % 4) json += ' ';
  while (bin.size() % 4) bin += '\0';
  std::string glb;
  const std::size_t total = 12 + 8 + json.size() + (bin.empty() ? 0 : 8 + bin.size());
  put_u32(glb, 0x46546C67);
  put_u32(glb, 2);
  put_u32(glb, static_cast<std::uint32_t>(total));
  put_u32(glb, static_cast<std::uint32_t>(json.size()));
  put_u32(glb, 0x4E4F534A);
  glb += json;
  if (!bin.empty()) {
    put_u32(glb, static_cast<std::uint32_t>(bin.size()));
    put_u32(glb, 0x004E4942);
    glb += bin;
  }
  return glb;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  const std::string glb = input.rfind("glTF", 0) == 0 ? input : wrap_glb(input);
  try {
    plateau::protocol::decode_frame_glb(glb);
  } catch (const plateau::engine::InvalidInput&) {
  }
  return 0;
}
