// Cuts across a film where it has thinned to a single row of triangles between two distant
// stretches of its own boundary (the step by which a one-sided Moebius film becomes two-sided,
// paper Figure 12).
#pragma once
#include "plateau/engine/model.hpp"

#include <string>
#include <vector>

namespace plateau::engine::remesh {

struct BridgeOptions {
  /// A bridge is cut when it is narrower than this many target edge lengths.
  double min_width_edges = 0.5;
  /// ... and its two ends lie at least this many target edge lengths apart along the boundary
  /// (the shorter way round their loop; ends on different loops always qualify), so that a
  /// short edge across a corner of the boundary is never taken for a bridge.
  double min_boundary_gap_edges = 4.0;
  /// Cuts per call, at most.
  int max_cuts = 4;
  /// Pin the four ends of a cut (the two boundary vertices and their copies) where they are,
  /// keeping their curve index: the cut sits where two stretches of the boundary touch to
  /// within the mesh resolution, and the two new boundary edges across the gap must stay there.
  /// Sliding ends let the film retract from the contact as if the new edges were a free
  /// boundary (measured on the pinched Moebius band: area -6 %, 13 % of the curve left bare,
  /// the new edges stretched from 0.46 h to 2.2 h). false: the copies keep the originals'
  /// constraints (an OnCurve copy slides on the same curve).
  bool hold_ends = true;
};

struct BridgeReport {
  int cuts = 0;
  std::vector<std::string> descriptions;  ///< one per cut, for the run's topology events
};

/// Finds and cuts thin bridges; `edge_length` is the run's target edge length h. A bridge is an
/// interior edge (two faces) whose two ends are regular boundary vertices (one fan of faces, two
/// boundary edges) min_boundary_gap_edges * h apart along the boundary, across which the film
/// is narrower than min_width_edges * h: the smaller distance from one end to the other's two
/// boundary edges (a single row of triangles between two stretches zigzags, so its rungs are
/// longer than the gap). The shortest such edge is cut first. It is cut by duplicating both ends: the faces on one side of the
/// edge move to the copies, which keep the originals' constraints, pinned where they are when
/// hold_ends (see there). The edge becomes two boundary edges, the Euler characteristic rises by 1 and a
/// one-sided band becomes a two-sided disk. A cut that would split the film into more components
/// or leave a non-manifold vertex is refused, so a disk is never cut in two. Cable vertices are
/// never duplicated. New vertices are appended (constraints with them). Finds nothing when h is
/// not positive and finite. O(N) per call plus O(N) per attempted cut.
BridgeReport cut_thin_bridges(Model& model, double edge_length, const BridgeOptions& options = {});

}  // namespace plateau::engine::remesh
