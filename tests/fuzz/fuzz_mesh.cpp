// libFuzzer harness: the mesh readers (engine/io.cpp), one binary per format (PLATEAU_FUZZ_FORMAT
// is Obj, Off or Ply). Bad input must end in engine::InvalidInput; a mesh that reads must write
// back in the same format and read again.
#include "plateau/engine/errors.hpp"
#include "plateau/engine/io.hpp"

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using plateau::engine::MeshFormat;
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const plateau::engine::Mesh mesh =
        plateau::engine::read_mesh_string(text, MeshFormat::PLATEAU_FUZZ_FORMAT, "data");
    const std::string again = plateau::engine::write_mesh_string(mesh, MeshFormat::PLATEAU_FUZZ_FORMAT);
    plateau::engine::read_mesh_string(again, MeshFormat::PLATEAU_FUZZ_FORMAT, "again");
  } catch (const plateau::engine::InvalidInput&) {
  }
  return 0;
}
