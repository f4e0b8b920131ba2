// libFuzzer harness: the WebSocket client-message parser (protocol/messages.cpp). Bad input must
// end in engine::InvalidInput with a pointer; anything else is a finding.
#include "plateau/protocol/messages.hpp"

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    plateau::protocol::parse_client_message(text);
  } catch (const plateau::engine::InvalidInput&) {
  }
  return 0;
}
