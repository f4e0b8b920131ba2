// Frames: a mesh as binary glTF 2.0 (.glb), Draco-compressed for live streaming or
// plain for clients without a Draco decoder, and the inverse for tests and C++ clients.
//
// A frame holds one triangle primitive with POSITION, NORMAL (area-weighted vertex normals, only
// when FrameOptions::normals asks for them: clients compute their own) and _CURVATURE
// (per-vertex mean curvature H, docs/METHOD.md sign: a sphere with outward normals has
// H = 1/R; boundary vertices get the mean of their finite neighbours, never NaN). The iteration
// and metrics go into the scene's "extras". Draco's Edgebreaker reorders vertices: never rely on
// vertex order across frames or against the engine's mesh.
#pragma once
#include "plateau/engine/mesh.hpp"
#include "plateau/engine/solver.hpp"
#include "plateau/protocol/messages.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace plateau::protocol {

/// Frame encoding settings. Quantisation bits follow Draco's meaning: positions are snapped to a
/// grid of (2^bits - 1) steps over the largest extent of the bounding box (error at most half
/// a step per coordinate), and _CURVATURE to (2^bits - 1) steps over its range (max - min).
struct FrameOptions {
  FrameFormat format = FrameFormat::Draco;
  bool normals = false;    ///< add NORMAL (area-weighted vertex normals)
  bool curvature = true;   ///< add _CURVATURE (false: positions only, as a size baseline)
  int position_bits = 0;   ///< in [1, 30]; 0: auto_position_bits of the mesh
  int normal_bits = 10;    ///< in [1, 30]
  int generic_bits = 8;    ///< _CURVATURE, in [1, 30]: 256 levels over its range, a colour map's
  int encoder_speed = kDefaultEncoderSpeed;  ///< Draco speed 0 (smallest) .. 10 (fastest)
  static constexpr int kDefaultEncoderSpeed = 7;
};

/// Position quantisation steps per mean edge length: a vertex moves at most 1/(2*16) of an edge
/// per coordinate, so a triangle's shape (and a client's normals) change by a few percent of an
/// edge at worst. (11 bits for a 10k-vertex catenoid, Draco's own default there.)
inline constexpr double kPositionStepsPerEdge = 16.0;

/// The position bits for a mesh whose bounding box's largest extent is `extent` and whose mean
/// edge length is `mean_edge`: the fewest bits whose step extent / (2^bits - 1) is at most
/// mean_edge / kPositionStepsPerEdge, within [8, 24] (8 for a degenerate mesh).
int auto_position_bits(double extent, double mean_edge);
/// auto_position_bits of the mesh's used vertices and its faces' edges.
int auto_position_bits(const engine::Mesh& mesh);

/// Encodes the mesh as a .glb. extras (an object, may be empty) is stored as the scene's extras;
/// null members and empty objects are left out there (tinygltf cannot write them).
/// Throws engine::InvalidInput for an empty mesh (no vertex or no face), a non-finite
/// coordinate, a face index out of range, or options out of range. Never writes NaN.
/// mode (N values, or null): the lowest stability mode, written as the scalar attribute _MODE.
std::string encode_mesh_glb(const engine::Mesh& mesh, const FrameOptions& options,
                            const nlohmann::json& extras = nlohmann::json::object(),
                            const std::vector<float>* mode = nullptr);

/// The extras of a live frame: {"protocol": 1, "iteration", "energy", "area", "volume", "t",
/// "pressure", "grad_norm", "vertices", "faces", "flips", "seconds"}; a non-finite metric is
/// null, and so absent from the written extras.
nlohmann::json frame_extras(const engine::IterationStatus& status);

/// encode_mesh_glb(mesh, options, frame_extras(status)).
std::string encode_frame(const engine::Mesh& mesh, const engine::IterationStatus& status,
                         const FrameOptions& options, const std::vector<float>* mode = nullptr);

/// The lowest mode of a result's stability analysis (under the constraint it was judged by), one
/// value per vertex scaled to max |u| = 1, 0 on held vertices; empty without an analysis.
std::vector<float> mode_attribute(const engine::SolveResult& result);

/// Per-vertex unit normals (area-weighted face normals; a vertex whose weights cancel gets
/// (0, 0, 1)), 3N floats.
std::vector<float> vertex_normals(const engine::Mesh& mesh);

/// Per-vertex mean curvature for a frame: engine::mean_curvature with every NaN replaced by the
/// mean of its finite edge neighbours (repeatedly, so boundary rings fill inwards-out), and 0
/// where no finite value is reachable. N floats, all finite.
std::vector<float> frame_curvature(const engine::Mesh& mesh);

/// A decoded frame: what a client sees. Vertex order is the decoder's, not the engine's.
struct DecodedFrame {
  bool draco = false;            ///< the primitive used KHR_draco_mesh_compression
  std::vector<float> positions;  ///< 3N
  std::vector<float> normals;    ///< 3N
  std::vector<float> curvature;  ///< N
  std::vector<float> mode;       ///< N when the frame carries _MODE, else empty
  std::vector<std::uint32_t> indices;  ///< 3M
  nlohmann::json gltf;           ///< the JSON chunk
  nlohmann::json extras;         ///< the scene's extras (null when absent)
};

/// Reads a .glb written by encode_mesh_glb: checks the GLB container, decodes the Draco buffer
/// with draco::Decoder (or reads the plain accessors). Throws engine::InvalidInput("frame", ...)
/// when the data is not such a frame.
DecodedFrame decode_frame_glb(const std::string& glb);

/// The Draco bitstream inside a Draco .glb (for draco_decoder and other external checks).
std::string extract_draco_buffer(const std::string& glb);

}  // namespace plateau::protocol
