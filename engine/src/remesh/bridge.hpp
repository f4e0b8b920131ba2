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
};

struct BridgeReport {
  int cuts = 0;
  std::vector<std::string> descriptions;  ///< one per cut, for the run's topology events
};

/// Finds and cuts thin bridges; `edge_length` is the run's target edge length h.
BridgeReport cut_thin_bridges(Model& model, double edge_length, const BridgeOptions& options = {});

}  // namespace plateau::engine::remesh
