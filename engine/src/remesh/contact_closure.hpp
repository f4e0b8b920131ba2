// Closing a contact line that has shrunk to nothing: the film lets go of its support there (a
// liquid bridge draining to one plate leaves the other), and closes over the spot.
#pragma once
#include "plateau/engine/model.hpp"

#include <string>
#include <vector>

namespace plateau::engine::remesh {

struct ContactClosureOptions {
  /// A contact line closes when its length is below this many target edge lengths (a loop of
  /// about three edges: it has no room left to shrink with triangles of the film's size).
  double max_length_edges = 3.0;
};

struct ContactClosureReport {
  int closed = 0;
  std::vector<std::string> descriptions;  ///< one per closed contact line, for topology events
};

/// Closes every boundary loop of OnSurface vertices shorter than max_length_edges * h
/// (`edge_length` is the run's target edge length): a new vertex at the loop's vertex centroid,
/// projected onto the support, joined to each boundary edge by a face that continues the
/// film's orientation (the cone faces that closed the loop for the volume functional, with the
/// apex on the support, become real faces, so a plane support's enclosed volume is unchanged
/// exactly), and the loop's vertices and the new one become Free. The film's Euler
/// characteristic rises by 1 and it has one boundary loop fewer. A loop with a vertex on another
/// boundary loop, or on a non-manifold edge, is left alone. Finds nothing when h is not positive
/// and finite. O(N).
ContactClosureReport close_vanished_contacts(Model& model, double edge_length,
                                             const ContactClosureOptions& options = {});

}  // namespace plateau::engine::remesh
