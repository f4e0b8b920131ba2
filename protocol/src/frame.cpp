// Frames as binary glTF: Draco-compressed (KHR_draco_mesh_compression) or plain.
#include "plateau/protocol/frame.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/quality.hpp"

#include <draco/compression/encode.h>
#include <draco/core/encoder_buffer.h>
#include <draco/mesh/mesh.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <utility>

namespace plateau::protocol {
namespace {

using json = nlohmann::json;

constexpr const char* kDracoExtension = "KHR_draco_mesh_compression";
constexpr const char* kCurvatureAttribute = "_CURVATURE";
constexpr const char* kModeAttribute = "_MODE";

[[noreturn]] void invalid(const std::string& message) {
  throw engine::InvalidInput("mesh", message);
}

void check_options(const FrameOptions& options) {
  const auto check_bits = [](int bits, const char* name) {
    if (bits < 1 || bits > 30) {
      throw engine::InvalidInput(std::string("frame options/") + name,
                                 "expected an integer between 1 and 30");
    }
  };
  if (options.position_bits != 0) check_bits(options.position_bits, "position_bits");
  check_bits(options.normal_bits, "normal_bits");
  check_bits(options.generic_bits, "generic_bits");
  if (options.encoder_speed < 0 || options.encoder_speed > 10) {
    throw engine::InvalidInput("frame options/encoder_speed", "expected an integer between 0 and 10");
  }
}

// The frame's own copy of the geometry in the float layout glTF stores. Unused vertices are
// dropped because Edgebreaker drops them too, and accessor counts must match what a client
// decodes.
struct FrameGeometry {
  std::vector<float> positions;  // 3N
  std::vector<float> normals;    // 3N
  std::vector<float> curvature;  // N
  std::vector<float> mode;       // N, or empty: the lowest stability mode
  std::vector<std::uint32_t> indices;  // 3M
  float min[3];
  float max[3];
  int num_vertices = 0;
  int num_faces = 0;
};

FrameGeometry prepare(const engine::Mesh& source, bool with_normals, bool with_curvature,
                      const std::vector<float>* mode) {
  if (source.num_vertices() == 0 || source.num_faces() == 0) {
    invalid("empty mesh (" + std::to_string(source.num_vertices()) + " vertices, " +
            std::to_string(source.num_faces()) + " faces); a frame needs at least one triangle");
  }
  const int n = source.num_vertices();
  std::vector<char> used(static_cast<std::size_t>(n), 0);
  for (int f = 0; f < source.num_faces(); ++f) {
    for (int v : source.faces[static_cast<std::size_t>(f)]) {
      if (v < 0 || v >= n) {
        invalid("face " + std::to_string(f) + " refers to vertex " + std::to_string(v) +
                " of " + std::to_string(n));
      }
      used[static_cast<std::size_t>(v)] = 1;
    }
  }
  for (int i = 0; i < 3 * n; ++i) {
    const double x = source.x[i];
    if (!std::isfinite(x) || std::abs(x) > std::numeric_limits<float>::max()) {
      invalid("vertex " + std::to_string(i / 3) + " has a coordinate that is not a finite float");
    }
  }
  const bool all_used = std::all_of(used.begin(), used.end(), [](char u) { return u != 0; });
  if (mode && mode->size() != static_cast<std::size_t>(n)) {
    invalid("the mode has " + std::to_string(mode->size()) + " values for " + std::to_string(n) +
            " vertices");
  }
  engine::Mesh compacted;
  std::vector<float> compacted_mode;
  if (!all_used) {
    compacted = source;
    const std::vector<int> map = engine::compact_vertices(compacted);
    if (mode) {
      compacted_mode.assign(static_cast<std::size_t>(compacted.num_vertices()), 0.0f);
      for (int v = 0; v < n; ++v)
        if (map[static_cast<std::size_t>(v)] >= 0)
          compacted_mode[static_cast<std::size_t>(map[static_cast<std::size_t>(v)])] = (*mode)[static_cast<std::size_t>(v)];
    }
  } else if (mode) {
    compacted_mode = *mode;
  }
  for (float m : compacted_mode)
    if (!std::isfinite(m)) invalid("the mode has a value that is not a finite float");
  const engine::Mesh& mesh = all_used ? source : compacted;

  FrameGeometry g;
  g.num_vertices = mesh.num_vertices();
  g.num_faces = mesh.num_faces();
  g.positions.resize(3 * static_cast<std::size_t>(g.num_vertices));
  for (std::size_t i = 0; i < g.positions.size(); ++i) {
    g.positions[i] = static_cast<float>(mesh.x[static_cast<Eigen::Index>(i)]);
  }
  // Bounds of the float values actually stored: the validator compares min/max to the data.
  for (int c = 0; c < 3; ++c) {
    g.min[c] = std::numeric_limits<float>::max();
    g.max[c] = std::numeric_limits<float>::lowest();
  }
  for (int i = 0; i < g.num_vertices; ++i) {
    for (int c = 0; c < 3; ++c) {
      g.min[c] = std::min(g.min[c], g.positions[3 * i + c]);
      g.max[c] = std::max(g.max[c], g.positions[3 * i + c]);
    }
  }
  g.indices.reserve(3 * static_cast<std::size_t>(g.num_faces));
  for (const engine::Face& f : mesh.faces) {
    for (int v : f) g.indices.push_back(static_cast<std::uint32_t>(v));
  }
  if (with_normals) g.normals = vertex_normals(mesh);
  if (with_curvature) g.curvature = frame_curvature(mesh);
  g.mode = std::move(compacted_mode);
  return g;
}

// The mean length of the faces' edges (each interior edge counted twice, which weighs nothing
// differently on a triangle mesh's mean), in the stored float positions.
double mean_edge_length(const FrameGeometry& g) {
  double total = 0.0;
  const std::size_t m = g.indices.size() / 3;
  if (m == 0) return 0.0;
  for (std::size_t f = 0; f < m; ++f) {
    for (int k = 0; k < 3; ++k) {
      const float* a = &g.positions[3 * static_cast<std::size_t>(g.indices[3 * f + k])];
      const float* b = &g.positions[3 * static_cast<std::size_t>(g.indices[3 * f + (k + 1) % 3])];
      const double dx = double(a[0]) - b[0], dy = double(a[1]) - b[1], dz = double(a[2]) - b[2];
      total += std::sqrt(dx * dx + dy * dy + dz * dz);
    }
  }
  return total / (3.0 * static_cast<double>(m));
}

// nlohmann -> tinygltf::Value. Integers that fit in int stay integers (iteration counts);
// everything else is a double, and non-finite numbers become null, never NaN text.
tinygltf::Value to_value(const json& j) {
  switch (j.type()) {
    case json::value_t::boolean:
      return tinygltf::Value(j.get<bool>());
    case json::value_t::number_integer:
    case json::value_t::number_unsigned: {
      if (j.is_number_unsigned() ? j.get<std::uint64_t>() <= std::numeric_limits<int>::max()
                                 : (j.get<std::int64_t>() >= std::numeric_limits<int>::min() &&
                                    j.get<std::int64_t>() <= std::numeric_limits<int>::max())) {
        return tinygltf::Value(j.get<int>());
      }
      return tinygltf::Value(j.get<double>());
    }
    case json::value_t::number_float: {
      const double x = j.get<double>();
      return std::isfinite(x) ? tinygltf::Value(x) : tinygltf::Value();
    }
    case json::value_t::string:
      return tinygltf::Value(j.get<std::string>());
    case json::value_t::array: {
      tinygltf::Value::Array a;
      a.reserve(j.size());
      for (const json& e : j) a.push_back(to_value(e));
      return tinygltf::Value(std::move(a));
    }
    case json::value_t::object: {
      tinygltf::Value::Object o;
      for (const auto& item : j.items()) o.emplace(item.key(), to_value(item.value()));
      return tinygltf::Value(std::move(o));
    }
    default:
      return tinygltf::Value();
  }
}

// tinygltf writes an empty object as null, and a null "extras" is invalid glTF; nested empty
// objects are dropped for the same reason.
json without_empty_objects(const json& j) {
  if (j.is_object()) {
    json out = json::object();
    for (const auto& item : j.items()) {
      json v = without_empty_objects(item.value());
      if (!(v.is_object() && v.empty())) out[item.key()] = std::move(v);
    }
    return out;
  }
  if (j.is_array()) {
    json out = json::array();
    // An empty object inside an array cannot be dropped without shifting indices: keep a null.
    for (const json& e : j) {
      json v = without_empty_objects(e);
      out.push_back(v.is_object() && v.empty() ? json(nullptr) : std::move(v));
    }
    return out;
  }
  return j;
}

// Scene, node, mesh and material each get a name (tinygltf writes a property-less object as
// null, which loaders reject); the asset names its generator.
tinygltf::Model skeleton(const json& extras) {
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "Plateau";

  tinygltf::Material material;
  material.name = "surface";
  material.doubleSided = true;  // open films are seen from both sides
  material.pbrMetallicRoughness.baseColorFactor = {0.72, 0.78, 0.86, 1.0};
  material.pbrMetallicRoughness.metallicFactor = 0.0;
  material.pbrMetallicRoughness.roughnessFactor = 0.55;
  model.materials.push_back(material);

  tinygltf::Node node;
  node.name = "surface";
  node.mesh = 0;
  model.nodes.push_back(node);

  tinygltf::Scene scene;
  scene.name = "plateau";
  scene.nodes = {0};
  if (extras.is_object()) {
    const json cleaned = without_empty_objects(extras);
    if (!cleaned.empty()) scene.extras = to_value(cleaned);
  }
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  return model;
}

tinygltf::Accessor accessor(int buffer_view, int component_type, int type, std::size_t count) {
  tinygltf::Accessor a;
  a.bufferView = buffer_view;
  a.componentType = component_type;
  a.type = type;
  a.count = count;
  return a;
}

int index_component_type(int num_vertices) {
  return num_vertices <= 65535 ? TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT
                               : TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
}

std::string write_glb(const tinygltf::Model& model) {
  tinygltf::TinyGLTF writer;
  std::ostringstream out;
  if (!writer.WriteGltfSceneToStream(&model, out, /*prettyPrint=*/false, /*writeBinary=*/true)) {
    throw engine::Error("frame: tinygltf could not write the .glb");
  }
  return out.str();
}

tinygltf::Primitive primitive_base() {
  tinygltf::Primitive p;
  p.mode = TINYGLTF_MODE_TRIANGLES;  // tinygltf always writes mode; -1 would be invalid
  p.material = 0;
  return p;
}

std::string encode_plain(const FrameGeometry& g, const json& extras) {
  tinygltf::Model model = skeleton(extras);
  const std::size_t n = static_cast<std::size_t>(g.num_vertices);
  const bool short_indices = index_component_type(g.num_vertices) ==
                             TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
  const std::size_t index_bytes = (short_indices ? 2 : 4) * g.indices.size();

  tinygltf::Buffer buffer;
  // Every view starts on a 4-byte boundary (glTF requires alignment to the component size).
  const auto aligned = [](std::size_t x) { return (x + 3) & ~std::size_t{3}; };
  const bool normals = !g.normals.empty();
  const std::size_t nrm_bytes = normals ? 12 * n : 0;
  const std::size_t pos_offset = 0;
  const std::size_t nrm_offset = pos_offset + 12 * n;
  const std::size_t crv_offset = nrm_offset + nrm_bytes;
  const bool curvature = !g.curvature.empty();
  const std::size_t crv_bytes = curvature ? 4 * n : 0;
  const std::size_t mode_offset = crv_offset + crv_bytes;
  const bool has_mode = !g.mode.empty();
  const std::size_t idx_offset = aligned(mode_offset + (has_mode ? 4 * n : 0));
  buffer.data.assign(idx_offset + index_bytes, 0);
  std::memcpy(buffer.data.data() + pos_offset, g.positions.data(), 12 * n);
  if (normals) std::memcpy(buffer.data.data() + nrm_offset, g.normals.data(), nrm_bytes);
  if (curvature) std::memcpy(buffer.data.data() + crv_offset, g.curvature.data(), crv_bytes);
  if (has_mode) std::memcpy(buffer.data.data() + mode_offset, g.mode.data(), 4 * n);
  if (short_indices) {
    std::vector<std::uint16_t> small(g.indices.begin(), g.indices.end());
    std::memcpy(buffer.data.data() + idx_offset, small.data(), index_bytes);
  } else {
    std::memcpy(buffer.data.data() + idx_offset, g.indices.data(), index_bytes);
  }
  model.buffers.push_back(std::move(buffer));

  const auto view = [&model](std::size_t offset, std::size_t length, int target) {
    tinygltf::BufferView v;
    v.buffer = 0;
    v.byteOffset = offset;
    v.byteLength = length;
    v.target = target;
    model.bufferViews.push_back(v);
    return static_cast<int>(model.bufferViews.size() - 1);
  };
  const int pos_view = view(pos_offset, 12 * n, TINYGLTF_TARGET_ARRAY_BUFFER);
  const int nrm_view = normals ? view(nrm_offset, nrm_bytes, TINYGLTF_TARGET_ARRAY_BUFFER) : -1;
  const int crv_view = curvature ? view(crv_offset, crv_bytes, TINYGLTF_TARGET_ARRAY_BUFFER) : -1;
  const int idx_view = view(idx_offset, index_bytes, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);

  tinygltf::Primitive prim = primitive_base();
  tinygltf::Accessor pos =
      accessor(pos_view, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n);
  pos.minValues = {g.min[0], g.min[1], g.min[2]};
  pos.maxValues = {g.max[0], g.max[1], g.max[2]};
  prim.attributes["POSITION"] = static_cast<int>(model.accessors.size());
  model.accessors.push_back(pos);
  if (normals) {
    prim.attributes["NORMAL"] = static_cast<int>(model.accessors.size());
    model.accessors.push_back(
        accessor(nrm_view, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n));
  }
  if (curvature) {
    prim.attributes[kCurvatureAttribute] = static_cast<int>(model.accessors.size());
    model.accessors.push_back(
        accessor(crv_view, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, n));
  }
  prim.indices = static_cast<int>(model.accessors.size());
  model.accessors.push_back(accessor(idx_view, index_component_type(g.num_vertices),
                                     TINYGLTF_TYPE_SCALAR, g.indices.size()));
  if (has_mode) {
    const int mode_view = view(mode_offset, 4 * n, TINYGLTF_TARGET_ARRAY_BUFFER);
    prim.attributes[kModeAttribute] = static_cast<int>(model.accessors.size());
    model.accessors.push_back(
        accessor(mode_view, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, n));
  }
  tinygltf::Mesh mesh;
  mesh.name = "surface";
  mesh.primitives.push_back(std::move(prim));
  model.meshes.push_back(std::move(mesh));
  return write_glb(model);
}

// Adds a float attribute with one value per point (identity mapping: point i is vertex i).
int add_attribute(draco::Mesh* mesh, draco::GeometryAttribute::Type type, int components,
                  const std::vector<float>& values) {
  draco::GeometryAttribute ga;
  ga.Init(type, nullptr, static_cast<std::uint8_t>(components), draco::DT_FLOAT32, false,
          sizeof(float) * static_cast<std::size_t>(components), 0);
  const int id = mesh->AddAttribute(ga, /*identity_mapping=*/true, mesh->num_points());
  draco::PointAttribute* att = mesh->attribute(id);
  const std::size_t n = mesh->num_points();
  // The attribute's buffer is tightly packed floats: one copy instead of N calls.
  std::memcpy(att->buffer()->data(), values.data(),
              n * static_cast<std::size_t>(components) * sizeof(float));
  (void)n;
  return id;
}

std::string encode_draco(const FrameGeometry& g, const FrameOptions& options, int position_bits,
                         const json& extras) {
  draco::Mesh dm;
  dm.set_num_points(static_cast<draco::PointIndex::ValueType>(g.num_vertices));
  dm.SetNumFaces(static_cast<std::size_t>(g.num_faces));
  for (int f = 0; f < g.num_faces; ++f) {
    draco::Mesh::Face face;
    for (int c = 0; c < 3; ++c) face[c] = draco::PointIndex(g.indices[3 * f + c]);
    dm.SetFace(draco::FaceIndex(static_cast<std::uint32_t>(f)), face);
  }
  const bool normals = !g.normals.empty();
  const int pos_id = add_attribute(&dm, draco::GeometryAttribute::POSITION, 3, g.positions);
  const int nrm_id =
      normals ? add_attribute(&dm, draco::GeometryAttribute::NORMAL, 3, g.normals) : -1;
  const bool curvature = !g.curvature.empty();
  const int crv_id =
      curvature ? add_attribute(&dm, draco::GeometryAttribute::GENERIC, 1, g.curvature) : -1;
  // The stability mode is a GENERIC attribute too: quantised and predicted like the curvature.
  const int mode_id =
      g.mode.empty() ? -1 : add_attribute(&dm, draco::GeometryAttribute::GENERIC, 1, g.mode);

  draco::Encoder encoder;
  encoder.SetAttributeQuantization(draco::GeometryAttribute::POSITION, position_bits);
  if (normals) {
    encoder.SetAttributeQuantization(draco::GeometryAttribute::NORMAL, options.normal_bits);
  }
  encoder.SetAttributeQuantization(draco::GeometryAttribute::GENERIC, options.generic_bits);
  encoder.SetSpeedOptions(options.encoder_speed, options.encoder_speed);
  // Our normals are area-weighted vertex normals, which is what Draco's geometric normal
  // predictor computes from the decoded positions: the residuals nearly vanish (about 5 KB
  // instead of 11 KB at 10k vertices). Draco picks it by itself only below speed 4, and
  // speed 10 (sequential encoding) has no mesh predictors at all.
  if (normals && options.encoder_speed < 10) {
    const draco::Status normal_status = encoder.SetAttributePredictionScheme(
        draco::GeometryAttribute::NORMAL, draco::MESH_PREDICTION_GEOMETRIC_NORMAL);
    if (!normal_status.ok()) {
      throw engine::Error("frame: Draco rejected the normal predictor: " +
                          normal_status.error_msg_string());
    }
  }
  // Edgebreaker may split non-manifold vertices into several points; the accessor counts must
  // be what the decoder produces, so the encoder reports them.
  // The discrete curvature is noisy from vertex to vertex: the difference from the previous
  // value codes it in fewer bytes than parallelogram prediction (bench/results/frame.md: about
  // 0.8 KB less at 10k vertices) and faster.
  if (curvature || mode_id >= 0) {
    const draco::Status generic_status = encoder.SetAttributePredictionScheme(
        draco::GeometryAttribute::GENERIC, draco::PREDICTION_DIFFERENCE);
    if (!generic_status.ok()) {
      throw engine::Error("frame: Draco rejected the curvature predictor: " +
                          generic_status.error_msg_string());
    }
  }
  encoder.SetTrackEncodedProperties(true);
  draco::EncoderBuffer out;
  const draco::Status status = encoder.EncodeMeshToBuffer(dm, &out);
  if (!status.ok()) throw engine::Error("frame: Draco encoding failed: " + status.error_msg_string());
  const std::size_t points = encoder.num_encoded_points();
  const std::size_t faces = encoder.num_encoded_faces();

  tinygltf::Model model = skeleton(extras);
  tinygltf::Buffer buffer;
  buffer.data.assign(out.data(), out.data() + out.size());
  model.buffers.push_back(std::move(buffer));
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = 0;
  view.byteLength = out.size();
  model.bufferViews.push_back(view);

  // Accessors without a bufferView: the extension supplies their data.
  const int points_int = static_cast<int>(std::min<std::size_t>(
      points, static_cast<std::size_t>(std::numeric_limits<int>::max())));
  tinygltf::Accessor pos =
      accessor(-1, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, points);
  pos.minValues = {g.min[0], g.min[1], g.min[2]};
  pos.maxValues = {g.max[0], g.max[1], g.max[2]};
  tinygltf::Primitive prim = primitive_base();
  tinygltf::Value::Object attributes;
  prim.attributes["POSITION"] = static_cast<int>(model.accessors.size());
  model.accessors.push_back(pos);
  attributes.emplace("POSITION", tinygltf::Value(static_cast<int>(dm.attribute(pos_id)->unique_id())));
  if (normals) {
    prim.attributes["NORMAL"] = static_cast<int>(model.accessors.size());
    model.accessors.push_back(
        accessor(-1, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, points));
    attributes.emplace("NORMAL",
                       tinygltf::Value(static_cast<int>(dm.attribute(nrm_id)->unique_id())));
  }
  if (curvature) {
    prim.attributes[kCurvatureAttribute] = static_cast<int>(model.accessors.size());
    model.accessors.push_back(
        accessor(-1, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, points));
    attributes.emplace(kCurvatureAttribute,
                       tinygltf::Value(static_cast<int>(dm.attribute(crv_id)->unique_id())));
  }
  prim.indices = static_cast<int>(model.accessors.size());
  model.accessors.push_back(
      accessor(-1, index_component_type(points_int), TINYGLTF_TYPE_SCALAR, 3 * faces));
  if (mode_id >= 0) {
    prim.attributes[kModeAttribute] = static_cast<int>(model.accessors.size());
    model.accessors.push_back(
        accessor(-1, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, points));
    attributes.emplace(kModeAttribute,
                       tinygltf::Value(static_cast<int>(dm.attribute(mode_id)->unique_id())));
  }
  tinygltf::Value::Object draco_ext;
  draco_ext.emplace("bufferView", tinygltf::Value(0));
  draco_ext.emplace("attributes", tinygltf::Value(std::move(attributes)));

  prim.extensions.emplace(kDracoExtension, tinygltf::Value(std::move(draco_ext)));
  tinygltf::Mesh mesh;
  mesh.name = "surface";
  mesh.primitives.push_back(std::move(prim));
  model.meshes.push_back(std::move(mesh));
  model.extensionsUsed = {kDracoExtension};
  model.extensionsRequired = {kDracoExtension};
  return write_glb(model);
}

json number(double x) {
  return std::isfinite(x) ? json(x) : json(nullptr);
}

}  // namespace

std::vector<float> vertex_normals(const engine::Mesh& mesh) {
  const int n = mesh.num_vertices();
  std::vector<engine::Vec3> sum(static_cast<std::size_t>(n), engine::Vec3::Zero());
  for (const engine::Face& f : mesh.faces) {
    const engine::Vec3 a = mesh.point(f[0]);
    // The cross product's length is twice the area: area weighting for free.
    const engine::Vec3 w = (mesh.point(f[1]) - a).cross(mesh.point(f[2]) - a);
    for (int v : f) sum[static_cast<std::size_t>(v)] += w;
  }
  std::vector<float> out(3 * static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const engine::Vec3& s = sum[static_cast<std::size_t>(i)];
    const double scale = s.cwiseAbs().maxCoeff();
    // Rescaling first keeps tiny meshes (areas near underflow) from losing their normals.
    engine::Vec3 u = scale > 0.0 && std::isfinite(scale) ? engine::Vec3(s / scale) : engine::Vec3::Zero();
    const double len = u.norm();
    if (!(len > 0.0) || !std::isfinite(len)) {
      u = engine::Vec3(0, 0, 1);
    } else {
      u /= len;
    }
    for (int c = 0; c < 3; ++c) out[3 * static_cast<std::size_t>(i) + c] = static_cast<float>(u[c]);
  }
  return out;
}

std::vector<float> frame_curvature(const engine::Mesh& mesh) {
  // engine::mean_curvature (the same per-vertex kernel, so the same values), but
  // without the full topology (edges sorted, loops, components) it does not need: each vertex
  // finds its boundary and Plateau-border edges among its own faces' corners. About half the
  // cost of a frame otherwise.
  const int n = mesh.num_vertices();
  const int m = mesh.num_faces();
  std::vector<int> offsets(static_cast<std::size_t>(n) + 1, 0);
  for (const engine::Face& t : mesh.faces) {
    for (int v : t) ++offsets[static_cast<std::size_t>(v) + 1];
  }
  for (int v = 0; v < n; ++v) offsets[v + 1] += offsets[v];
  std::vector<std::array<int, 2>> corners(3 * static_cast<std::size_t>(m));  // (face, corner)
  {
    std::vector<int> fill(offsets.begin(), offsets.end() - 1);
    for (int f = 0; f < m; ++f) {
      for (int k = 0; k < 3; ++k) corners[fill[mesh.faces[f][k]]++] = {f, k};
    }
  }
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> h(static_cast<std::size_t>(n), kNaN);
  // Each vertex's neighbours, sorted and unique (the order build_topology's sorted edges give).
  std::vector<std::vector<int>> neighbours(static_cast<std::size_t>(n));
  std::vector<int> around;
  for (int v = 0; v < n; ++v) {
    const int begin = offsets[v], end = offsets[v + 1];
    around.clear();
    for (int s = begin; s < end; ++s) {
      const engine::Face& t = mesh.faces[corners[s][0]];
      around.push_back(t[(corners[s][1] + 1) % 3]);
      around.push_back(t[(corners[s][1] + 2) % 3]);
    }
    std::sort(around.begin(), around.end());
    // An edge in one face is a boundary, in more than two a Plateau border: the cotangent
    // formula does not hold at either end (engine::mean_curvature gives NaN there).
    bool excluded = false;
    std::vector<int>& unique = neighbours[static_cast<std::size_t>(v)];
    for (std::size_t i = 0; i < around.size();) {
      std::size_t j = i;
      while (j < around.size() && around[j] == around[i]) ++j;
      if (j - i != 2) excluded = true;
      unique.push_back(around[i]);
      i = j;
    }
    if (excluded || begin == end) continue;
    h[static_cast<std::size_t>(v)] =
        engine::vertex_mean_curvature(mesh, v, corners.data() + begin, corners.data() + end);
  }
  const std::size_t nv = h.size();
  // Breadth-first from the finite values, one ring per layer, so each missing value is the mean
  // of neighbours known before its layer (never of values filled in the same pass).
  std::vector<char> known(nv, 0);
  for (std::size_t i = 0; i < nv; ++i) known[i] = std::isfinite(h[i]) ? 1 : 0;
  std::vector<int> frontier;
  for (std::size_t i = 0; i < nv; ++i) {
    if (known[i]) continue;
    for (int j : neighbours[i]) {
      if (known[static_cast<std::size_t>(j)]) {
        frontier.push_back(static_cast<int>(i));
        break;
      }
    }
  }
  std::vector<char> queued(nv, 0);
  for (int v : frontier) queued[static_cast<std::size_t>(v)] = 1;
  while (!frontier.empty()) {
    std::vector<double> values(frontier.size(), 0.0);
    for (std::size_t k = 0; k < frontier.size(); ++k) {
      double total = 0.0;
      int count = 0;
      for (int j : neighbours[static_cast<std::size_t>(frontier[k])]) {
        if (known[static_cast<std::size_t>(j)]) {
          total += h[static_cast<std::size_t>(j)];
          ++count;
        }
      }
      values[k] = count > 0 ? total / count : 0.0;
    }
    std::vector<int> next;
    for (std::size_t k = 0; k < frontier.size(); ++k) {
      const std::size_t v = static_cast<std::size_t>(frontier[k]);
      h[v] = values[k];
      known[v] = 1;
    }
    for (int v : frontier) {
      for (int j : neighbours[static_cast<std::size_t>(v)]) {
        const std::size_t u = static_cast<std::size_t>(j);
        if (!known[u] && !queued[u]) {
          queued[u] = 1;
          next.push_back(j);
        }
      }
    }
    frontier = std::move(next);
  }
  std::vector<float> out(nv);
  for (std::size_t i = 0; i < nv; ++i) {
    const float x = known[i] ? static_cast<float>(h[i]) : 0.0f;
    out[i] = std::isfinite(x) ? x : 0.0f;  // a huge double may overflow float
  }
  return out;
}

std::string encode_mesh_glb(const engine::Mesh& mesh, const FrameOptions& options,
                            const json& extras, const std::vector<float>* mode) {
  check_options(options);
  const FrameGeometry g = prepare(mesh, options.normals, options.curvature, mode);
  if (options.format != FrameFormat::Draco) return encode_plain(g, extras);
  int bits = options.position_bits;
  if (bits == 0) {
    const double extent = std::max({double(g.max[0]) - g.min[0], double(g.max[1]) - g.min[1],
                                    double(g.max[2]) - g.min[2]});
    bits = auto_position_bits(extent, mean_edge_length(g));
  }
  return encode_draco(g, options, bits, extras);
}

int auto_position_bits(double extent, double mean_edge) {
  constexpr int kMin = 8;
  constexpr int kMax = 24;
  if (!(extent > 0.0) || !(mean_edge > 0.0) || !std::isfinite(extent) || !std::isfinite(mean_edge)) {
    return kMin;
  }
  const double steps = extent / (mean_edge / kPositionStepsPerEdge);  // 2^bits - 1 >= steps
  int bits = kMin;
  while (bits < kMax && std::ldexp(1.0, bits) - 1.0 < steps) ++bits;
  return bits;
}

int auto_position_bits(const engine::Mesh& mesh) {
  const FrameGeometry g = prepare(mesh, false, false, nullptr);
  const double extent = std::max({double(g.max[0]) - g.min[0], double(g.max[1]) - g.min[1],
                                  double(g.max[2]) - g.min[2]});
  return auto_position_bits(extent, mean_edge_length(g));
}

json frame_extras(const engine::IterationStatus& status) {
  return {{"protocol", kProtocolVersion},
          {"iteration", status.iteration},
          {"energy", number(status.energy)},
          {"area", number(status.area)},
          {"volume", number(status.volume)},
          {"t", number(status.t)},
          {"pressure", number(status.pressure)},
          {"grad_norm", number(status.grad_norm)},
          {"vertices", status.vertices},
          {"faces", status.faces},
          {"flips", status.flips},
          {"seconds", number(status.seconds)}};
}

std::string encode_frame(const engine::Mesh& mesh, const engine::IterationStatus& status,
                         const FrameOptions& options, const std::vector<float>* mode) {
  return encode_mesh_glb(mesh, options, frame_extras(status), mode);
}

std::vector<float> mode_attribute(const engine::SolveResult& result) {
  if (!result.stability) return {};
  const engine::StabilityResult& s = *result.stability;
  const engine::StabilityCount& c =
      s.judged_under == "fixed_volume" && s.fixed_volume ? *s.fixed_volume : s.fixed_pressure;
  if (c.mode.size() != result.model.mesh.num_vertices()) return {};
  std::vector<float> out(static_cast<std::size_t>(c.mode.size()));
  for (Eigen::Index i = 0; i < c.mode.size(); ++i) out[static_cast<std::size_t>(i)] = static_cast<float>(c.mode[i]);
  return out;
}

}  // namespace plateau::protocol
