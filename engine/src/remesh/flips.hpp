// Delaunay edge flips between L-BFGS rounds, with the mesh surgery that unflippable edges need
// (docs/METHOD.md section 7, "Mesh update" and "Unflippable edges").
#pragma once
#include "plateau/engine/model.hpp"

#include <string>
#include <vector>

namespace plateau::engine::remesh {

struct FlipOptions {
  double angle_tolerance = 1e-9;  ///< flip when the opposite angles sum above pi + this
  int max_flips_per_edge = 4;     ///< an edge re-created more often in one pass is left alone
  bool surgery = true;            ///< repair unflippable edges (false: refuse and count them)
  int max_surgeries = 64;         ///< per pass
};

/// One change of topology made by a flip pass.
struct TopologyEvent {
  enum class Kind { VertexRemoved, TetrahedronRemoved, NeckCut };
  Kind kind;
  std::string describe() const;
};

struct FlipReport {
  int flips = 0;
  int refused = 0;         ///< violating edges left alone (boundary kl, pinned, guard hit)
  int vertices_removed = 0;
  int vertices_added = 0;
  std::vector<TopologyEvent> events;
  bool topology_changed() const { return !events.empty(); }
};

/// Flips interior two-face edges until every pair of opposite angles sums to at most pi. When
/// the flipped edge kl already exists the pass repairs the mesh instead, keeping it a 2-manifold:
/// 3-exposed (a face ikl exists: i has valence 3) removes i and adds jkl; 4-exposed (a
/// tetrahedron) deletes the component; 2-exposed cuts the neck through the loops k-i-l, k-j-l
/// (duplicates k and l, caps both sides; the Euler characteristic rises by 2). Surgery is refused
/// when kl is a boundary edge, a fan cannot be split, or a pinned or boundary vertex would be
/// removed or split. Faceless vertices are dropped and the model renumbered (constraints follow).
FlipReport delaunay_flip_pass(Model& model, const FlipOptions& options = {});

/// True when the two angles opposite interior edge (i, j) sum above pi + tolerance.
bool violates_delaunay(const Vec3& i, const Vec3& j, const Vec3& k, const Vec3& l,
                       double tolerance);

}  // namespace plateau::engine::remesh
