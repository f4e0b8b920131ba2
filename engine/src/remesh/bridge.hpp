// Cuts across a film where it has thinned to a single row of triangles between two distant
// stretches of its own boundary (the step by which a one-sided Moebius film becomes two-sided,
// paper Figure 12).
#pragma once
#include "plateau/engine/model.hpp"

#include <string>
#include <vector>

namespace plateau::engine::remesh {

/// How a bridge's rung (a, b) is cut. The rung sits where two stretches of the boundary touch to
/// within the mesh resolution.
///  - Contact: its two faces are removed and a and b become one point, the rung's middle, held
///    there (Pinned, curve index kept) in two copies, one per side: the boundary runs from one
///    stretch to the other through the contact. Vertex count unchanged, 2 faces fewer.
///  - Held: a and b are duplicated (the faces on one side move to the copies), the rung becomes
///    two boundary edges across the gap, and all four ends are pinned where they are.
///  - Sliding: as Held, but the copies keep the originals' constraints (an OnCurve copy slides
///    on the same curve).
/// Sliding ends let the film retract from the contact as if the new edges were a free boundary
/// (measured on the pinched Moebius band of tests/support/moebius.hpp, 48 x 6 vertices: area
/// -6 %, 13 % of the curve left bare, the new edges stretched from 0.46 h to 2.2 h). Held ends
/// stop that, but the rung's two thin faces stay, and a neighbour of a held end can slide away
/// until a face next to it degenerates and the line search stalls (2 of 12 runs, 128 to 450
/// vertices); Contact removes those faces (13 of 13 runs of 180 to 550 vertices converge; both
/// runs of 128 vertices stall, h = 0.16 being too coarse for the pinch).
enum class BridgeEnds { Contact, Held, Sliding };

struct BridgeOptions {
  /// A bridge is cut when the film is narrower than this many target edge lengths there.
  double min_width_edges = 0.5;
  /// ... and the rung's two ends lie at least this many target edge lengths, and this many rung
  /// lengths, apart along the boundary (the shorter way round their loop; ends on different
  /// loops always qualify), so that neither an edge across a corner of the boundary nor the
  /// long side of a sliver ear (a face with two boundary edges) is taken for a bridge.
  double min_boundary_gap_edges = 4.0;
  /// Cuts per call, at most.
  int max_cuts = 4;
  BridgeEnds ends = BridgeEnds::Contact;
};

struct BridgeReport {
  int cuts = 0;
  std::vector<std::string> descriptions;  ///< one per cut, for the run's topology events
};

/// Finds and cuts thin bridges; `edge_length` is the run's target edge length h. A bridge is a
/// rung: an interior edge (two faces) whose two ends are regular boundary vertices (one fan of
/// faces, two boundary edges) far apart along the boundary (min_boundary_gap_edges), across which
/// the film is narrower than min_width_edges * h, measured as the smaller distance from one end
/// to the other's two boundary edges (a single row of triangles between two stretches zigzags,
/// so its rungs are longer than the gap). The shortest such rung is cut first, as `ends` says;
/// either way the Euler characteristic rises by 1, a one-sided band becomes a two-sided disk,
/// and the faces of a component that has become orientable are turned to agree (the smaller
/// share is reversed). A cut that would split the film into more components or leave a
/// non-manifold vertex or edge is refused, so a disk is never cut in two. Cable vertices are
/// never cut. New vertices are appended (constraints with them; Contact then drops a and b and
/// renumbers). Finds nothing when h is not positive and finite. O(N) per call plus O(N) per
/// attempted cut.
BridgeReport cut_thin_bridges(Model& model, double edge_length, const BridgeOptions& options = {});

}  // namespace plateau::engine::remesh
