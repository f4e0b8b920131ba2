// Reading frames back: the GLB container by hand (independent of the writer's
// library, so tests check the bytes, not tinygltf against itself) and the Draco buffer with
// draco::Decoder.
#include "plateau/engine/errors.hpp"
#include "plateau/protocol/frame.hpp"

#include <draco/compression/decode.h>
#include <draco/core/decoder_buffer.h>
#include <draco/mesh/mesh.h>

#include <cstring>
#include <limits>
#include <memory>

namespace plateau::protocol {
namespace {

using json = nlohmann::json;

constexpr std::uint32_t kGlbMagic = 0x46546C67;  // "glTF"
constexpr std::uint32_t kChunkJson = 0x4E4F534A;
constexpr std::uint32_t kChunkBin = 0x004E4942;
constexpr int kFloat = 5126;
constexpr int kUnsignedShort = 5123;
constexpr int kUnsignedInt = 5125;

[[noreturn]] void bad(const std::string& message) {
  throw engine::InvalidInput("frame", message);
}

std::uint32_t read_u32(const std::string& data, std::size_t offset) {
  if (offset + 4 > data.size()) bad("truncated GLB");
  const auto* p = reinterpret_cast<const unsigned char*>(data.data() + offset);
  return std::uint32_t{p[0]} | (std::uint32_t{p[1]} << 8) | (std::uint32_t{p[2]} << 16) |
         (std::uint32_t{p[3]} << 24);
}

// A glTF count, offset or length: a non-negative integer (a float or a negative number would
// convert with undefined behaviour).
std::size_t size_of(const json& v) {
  if (!v.is_number_integer() || (!v.is_number_unsigned() && v.get<std::int64_t>() < 0)) {
    bad("expected a non-negative integer in the glTF JSON, got " + v.dump());
  }
  return static_cast<std::size_t>(v.get<std::uint64_t>());
}

// A glTF index or enum value: a non-negative integer that fits an int.
int index_of(const json& v) {
  const std::size_t n = size_of(v);
  if (n > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
    bad("a glTF index is out of range: " + v.dump());
  }
  return static_cast<int>(n);
}

struct Glb {
  json gltf;
  std::string bin;
};

Glb split_glb(const std::string& glb) {
  if (glb.size() < 20 || read_u32(glb, 0) != kGlbMagic) bad("not a GLB (magic \"glTF\" missing)");
  if (read_u32(glb, 4) != 2) bad("GLB version is not 2");
  if (read_u32(glb, 8) != glb.size()) bad("GLB length field does not match the data size");
  const std::uint32_t json_length = read_u32(glb, 12);
  if (read_u32(glb, 16) != kChunkJson || 20 + std::size_t{json_length} > glb.size() ||
      json_length % 4 != 0) {
    bad("the first GLB chunk is not a valid JSON chunk");
  }
  Glb out;
  try {
    out.gltf = json::parse(glb.substr(20, json_length));
  } catch (const json::exception& e) {
    bad(std::string("the JSON chunk does not parse: ") + e.what());
  }
  const std::size_t bin_at = 20 + std::size_t{json_length};
  if (bin_at < glb.size()) {
    const std::uint32_t bin_length = read_u32(glb, bin_at);
    if (read_u32(glb, bin_at + 4) != kChunkBin || bin_at + 8 + bin_length != glb.size() ||
        bin_length % 4 != 0) {
      bad("the second GLB chunk is not a valid BIN chunk");
    }
    out.bin = glb.substr(bin_at + 8, bin_length);
  }
  return out;
}

// The bytes of bufferView `index`, bounds-checked against the BIN chunk.
std::string view_bytes(const Glb& glb, int index) {
  const json& views = glb.gltf.at("bufferViews");
  if (index < 0 || static_cast<std::size_t>(index) >= views.size()) bad("bad bufferView index");
  const json& view = views[static_cast<std::size_t>(index)];
  if (!view.contains("buffer") || size_of(view["buffer"]) != 0) {
    bad("bufferView does not use the GLB buffer");
  }
  const std::size_t offset = view.contains("byteOffset") ? size_of(view["byteOffset"]) : 0;
  const std::size_t length = size_of(view.at("byteLength"));
  // Written so that no sum can wrap around (a fuzzed offset near 2^64 once did).
  if (offset > glb.bin.size() || length > glb.bin.size() - offset) {
    bad("bufferView exceeds the BIN chunk");
  }
  return glb.bin.substr(offset, length);
}

template <typename T>
std::vector<T> read_accessor(const Glb& glb, int index, int component_type, std::size_t width) {
  const json& acc = glb.gltf.at("accessors").at(static_cast<std::size_t>(index));
  if (index_of(acc.at("componentType")) != component_type) bad("unexpected component type");
  const std::size_t count = size_of(acc.at("count"));
  const std::string bytes = view_bytes(glb, index_of(acc.at("bufferView")));
  const std::size_t offset = acc.contains("byteOffset") ? size_of(acc["byteOffset"]) : 0;
  // No product or sum can wrap around (a fuzzed count of 2^62 once made count * 12 zero).
  if (offset > bytes.size() || count > (bytes.size() - offset) / (width * sizeof(T))) {
    bad("accessor exceeds its bufferView");
  }
  std::vector<T> out(count * width);
  std::memcpy(out.data(), bytes.data() + offset, out.size() * sizeof(T));
  return out;
}

std::vector<float> draco_floats(const draco::Mesh& mesh, int unique_id, int width) {
  const draco::PointAttribute* att = mesh.GetAttributeByUniqueId(static_cast<std::uint32_t>(unique_id));
  if (att == nullptr) bad("Draco attribute " + std::to_string(unique_id) + " is missing");
  if (att->num_components() != width) bad("Draco attribute has the wrong component count");
  std::vector<float> out(mesh.num_points() * static_cast<std::size_t>(width));
  float value[4];
  for (draco::PointIndex i(0); i < mesh.num_points(); ++i) {
    if (!att->ConvertValue<float>(att->mapped_index(i), static_cast<std::int8_t>(width), value)) {
      bad("Draco attribute values cannot be read as floats");
    }
    for (int c = 0; c < width; ++c) out[i.value() * static_cast<std::size_t>(width) + c] = value[c];
  }
  return out;
}

}  // namespace

std::string extract_draco_buffer(const std::string& glb) {
  const Glb g = split_glb(glb);
  const json& prim = g.gltf.at("meshes").at(0).at("primitives").at(0);
  if (!prim.contains("extensions") || !prim["extensions"].contains("KHR_draco_mesh_compression")) {
    bad("the primitive is not Draco-compressed");
  }
  return view_bytes(g, index_of(prim["extensions"]["KHR_draco_mesh_compression"].at("bufferView")));
}

DecodedFrame decode_frame_glb(const std::string& glb) {
  const Glb g = split_glb(glb);
  DecodedFrame out;
  out.gltf = g.gltf;
  try {
    const std::size_t scene = g.gltf.contains("scene") ? size_of(g.gltf["scene"]) : 0;
    const json& s = g.gltf.at("scenes").at(scene);
    out.extras = s.contains("extras") ? s["extras"] : json(nullptr);
    const json& prim = g.gltf.at("meshes").at(0).at("primitives").at(0);
    const json& attributes = prim.at("attributes");
    if (prim.contains("extensions") && prim["extensions"].contains("KHR_draco_mesh_compression")) {
      out.draco = true;
      const json& ext = prim["extensions"]["KHR_draco_mesh_compression"];
      const std::string bytes = view_bytes(g, index_of(ext.at("bufferView")));
      draco::DecoderBuffer buffer;
      buffer.Init(bytes.data(), bytes.size());
      draco::Decoder decoder;
      auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
      if (!decoded.ok()) bad("Draco decoding failed: " + decoded.status().error_msg_string());
      const std::unique_ptr<draco::Mesh> mesh = std::move(decoded).value();
      const json& ids = ext.at("attributes");
      out.positions = draco_floats(*mesh, index_of(ids.at("POSITION")), 3);
      if (ids.contains("NORMAL")) out.normals = draco_floats(*mesh, index_of(ids["NORMAL"]), 3);
      if (ids.contains("_CURVATURE")) {
        out.curvature = draco_floats(*mesh, index_of(ids["_CURVATURE"]), 1);
      }
      if (ids.contains("_MODE")) out.mode = draco_floats(*mesh, index_of(ids["_MODE"]), 1);
      out.indices.reserve(3 * mesh->num_faces());
      for (draco::FaceIndex f(0); f < mesh->num_faces(); ++f) {
        for (int c = 0; c < 3; ++c) out.indices.push_back(mesh->face(f)[c].value());
      }
      // The accessors promise what a glTF client will allocate; they must match the decode.
      const json& accessors = g.gltf.at("accessors");
      if (accessors.at(size_of(attributes.at("POSITION"))).at("count") !=
              mesh->num_points() ||
          accessors.at(size_of(prim.at("indices"))).at("count") !=
              out.indices.size()) {
        bad("accessor counts do not match the decoded Draco mesh");
      }
    } else {
      out.positions = read_accessor<float>(g, index_of(attributes.at("POSITION")), kFloat, 3);
      if (attributes.contains("NORMAL")) {
        out.normals = read_accessor<float>(g, index_of(attributes["NORMAL"]), kFloat, 3);
      }
      if (attributes.contains("_CURVATURE")) {
        out.curvature = read_accessor<float>(g, index_of(attributes["_CURVATURE"]), kFloat, 1);
      }
      if (attributes.contains("_MODE")) {
        out.mode = read_accessor<float>(g, index_of(attributes["_MODE"]), kFloat, 1);
      }
      const int idx = index_of(prim.at("indices"));
      const int type = index_of(g.gltf.at("accessors").at(static_cast<std::size_t>(idx)).at("componentType"));
      if (type == kUnsignedShort) {
        const std::vector<std::uint16_t> small = read_accessor<std::uint16_t>(g, idx, type, 1);
        out.indices.assign(small.begin(), small.end());
      } else {
        out.indices = read_accessor<std::uint32_t>(g, idx, kUnsignedInt, 1);
      }
    }
  } catch (const json::exception& e) {
    bad(std::string("the glTF JSON lacks a field a frame has: ") + e.what());
  }
  const std::size_t n = out.positions.size() / 3;
  for (std::uint32_t v : out.indices) {
    if (v >= n) bad("an index is out of range");
  }
  return out;
}

}  // namespace plateau::protocol
