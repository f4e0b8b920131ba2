// Mesh file I/O (OBJ, OFF, PLY, STL) and validation of user meshes.
#pragma once
#include "plateau/engine/mesh.hpp"

#include <string>

namespace plateau::engine {

enum class MeshFormat { Obj, Off, Ply, Stl };

/// "obj" | "off" | "ply" | "stl" (case-insensitive); throws InvalidInput(field, ...) otherwise.
MeshFormat parse_mesh_format(const std::string& name, const std::string& field);
/// Format from a file name's extension; throws InvalidInput(field, ...) for an unknown one.
MeshFormat mesh_format_from_path(const std::string& path, const std::string& field);

/// Reads a triangle mesh from text (OBJ, OFF or ASCII PLY) or from the bytes of a binary PLY or
/// an STL (ASCII or binary). Polygons are fan-triangulated; STL corners with equal coordinates
/// become one vertex. Faces are kept exactly as written (no manifold repair, nothing dropped):
/// call validate_surface_mesh before using the mesh as an initial surface. Throws
/// InvalidInput(field, ...) naming the line or element when the data cannot be parsed, a
/// coordinate is not finite, an index is out of range, or there are no faces.
Mesh read_mesh_string(const std::string& data, MeshFormat format, const std::string& field);
/// Reads a mesh file, format from its extension; as read_mesh_string with field = path.
Mesh read_mesh_file(const std::string& path);

/// Writes the mesh (OBJ, OFF, ASCII PLY, binary STL), format from the extension. Text formats
/// keep every coordinate exactly (shortest round-trip decimal); STL stores floats. Non-manifold
/// complexes are written as they are. Throws Error when the file cannot be written.
void write_mesh_file(const Mesh& mesh, const std::string& path);
/// As write_mesh_file, into a string (binary STL: the file's bytes).
std::string write_mesh_string(const Mesh& mesh, MeshFormat format);

/// Throws InvalidInput(field, ...) naming the element at fault unless the mesh is usable as an
/// initial surface: finite coordinates, valid distinct indices, no zero-area face, every edge on
/// at most two faces, every vertex a single fan, consistently oriented faces, no unused vertex,
/// no two faces on the same three vertices.
void validate_surface_mesh(const Mesh& mesh, const std::string& field);

}  // namespace plateau::engine
