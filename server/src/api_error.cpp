#include "plateau/server/api_error.hpp"

namespace plateau::server {

void check_vertex_limit(const engine::Problem& problem, int max_vertices,
                        const std::string& prefix) {
  // A user mesh is solved at its own size, or resampled to "vertices" when that is given.
  if (problem.initial.kind == engine::InitialSpec::Kind::Mesh) {
    if (problem.initial.mesh_vertices > max_vertices) {
      throw ApiError(413, protocol::kErrorTooLarge,
                     "at most " + std::to_string(max_vertices) + " vertices on this server, got " +
                         std::to_string(problem.initial.mesh_vertices),
                     prefix + "/vertices");
    }
    const int n = problem.initial.mesh.num_vertices();
    if (n > max_vertices) {
      throw ApiError(413, protocol::kErrorTooLarge,
                     "the mesh has " + std::to_string(n) + " vertices; this server allows at most " +
                         std::to_string(max_vertices),
                     prefix + "/initial/data");
    }
    return;
  }
  if (problem.vertices > max_vertices) {
    throw ApiError(413, protocol::kErrorTooLarge,
                   "at most " + std::to_string(max_vertices) + " vertices on this server, got " +
                       std::to_string(problem.vertices),
                   prefix + "/vertices");
  }
}

std::string dump_json(const nlohmann::json& doc) {
  return doc.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

protocol::ErrorMessage prefixed(protocol::ErrorMessage error, const std::string& prefix) {
  // Only real pointers move: "" (the document itself) becomes the prefix, so the envelope's
  // "problem" member is named.
  if (error.pointer.empty() || error.pointer[0] == '/') error.pointer = prefix + error.pointer;
  return error;
}

}  // namespace plateau::server
