// The surface representation: an indexed triangle complex on flat arrays.
//
// Positions are one flat vector (x0, y0, z0, x1, ...) so the optimiser works on them directly;
// faces are vertex index triples. Nothing here requires the complex to be a manifold or
// orientable: an edge may carry one face (boundary), two (interior) or more (a Plateau border
// where sheets of a bubble cluster meet), and a one-sided sheet (Moebius band) is just faces
// whose orientations disagree across a seam. Algorithms that need a 2-manifold check it through
// Topology. File I/O (io.hpp) has its own readers and writers; OpenMesh is the interop check in tests.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <vector>

namespace plateau::engine {

using Vec3 = Eigen::Vector3d;
using Face = std::array<int, 3>;

/// Triangle complex with flat positions. Faces of a sheet are counter-clockwise about its normal.
struct Mesh {
  Eigen::VectorXd x;        ///< 3N coordinates
  std::vector<Face> faces;  ///< vertex indices, 0-based

  int num_vertices() const { return static_cast<int>(x.size() / 3); }
  int num_faces() const { return static_cast<int>(faces.size()); }
  Vec3 point(int i) const { return x.segment<3>(3 * i); }
  void set_point(int i, const Vec3& p) { x.segment<3>(3 * i) = p; }
};

/// How a vertex may move: freely, not at all, along boundary curve `curve`, on support surface
/// `surface` (a free contact line), or as part of cable `cable` (free in space, the cable's
/// length held).
enum class VertexKind : std::uint8_t { Free, Pinned, OnCurve, OnSurface, Cable };

struct VertexConstraint {
  VertexKind kind = VertexKind::Free;
  int curve = -1;    ///< index into the model's curves when kind == OnCurve (Pinned: optional)
  int surface = -1;  ///< index into the model's surfaces when kind == OnSurface
  int cable = -1;    ///< index into the model's cables when kind == Cable
};

/// A boundary half-edge (from -> to) as it runs in its face, and the boundary loop it belongs to.
struct BoundaryHalfedge {
  int from = -1;
  int to = -1;
  int loop = -1;
};

/// Connectivity derived from the faces; rebuilt after every remeshing step. Read-only queries.
struct Topology {
  std::vector<std::array<int, 2>> edges;       ///< unique edges (a < b)
  std::vector<int> edge_face_offsets;          ///< CSR: faces of edge e are
  std::vector<int> edge_face_list;             ///<   edge_face_list[offsets[e] .. offsets[e+1])
  std::vector<int> vertex_face_offsets;        ///< CSR: (face, corner) pairs of vertex v
  std::vector<std::array<int, 2>> vertex_face_list;
  std::vector<BoundaryHalfedge> boundary;      ///< half-edges of edges with exactly one face
  std::vector<std::vector<int>> boundary_loops;  ///< vertex cycles, in half-edge order
  int non_manifold_edges = 0;                  ///< edges with more than two faces
  int non_manifold_vertices = 0;               ///< vertices whose faces do not form one fan
  int components = 0;                          ///< connected components (through edges)

  int num_edges() const { return static_cast<int>(edges.size()); }
  int edge_valence(int e) const { return edge_face_offsets[e + 1] - edge_face_offsets[e]; }
};

/// Builds edges, incidences, boundary loops and component count. O(N + M).
Topology build_topology(const Mesh& mesh);

/// Removes vertices that no face uses and renumbers; returns old->new index (-1 for removed).
std::vector<int> compact_vertices(Mesh& mesh);

}  // namespace plateau::engine
