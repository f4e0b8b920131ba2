// Continuing from a solved state after the user changes the boundary curves (warm start).
#pragma once
#include "plateau/engine/model.hpp"

#include <string>
#include <vector>

namespace plateau::engine {

/// Returns the model with its boundary curves replaced by `curves` (same count and order as
/// model.curves): every boundary vertex keeps its arc-length parameter on its curve and moves to
/// the same parameter on the new curve, and interior vertices follow by the displacement of the
/// nearest boundary vertices blended with inverse-distance weights (so a moved, rotated or
/// resized ring drags the film along instead of tearing triangles at the rim). Throws
/// InvalidInput("/boundaries", ...) when the number of curves differs.
Model with_boundaries(const Model& model, const std::vector<Curve>& curves);

/// Returns the model with its support surfaces replaced by `surfaces` (same count and order as
/// model.surfaces): every contact-line vertex moves with its support (by the shift of the
/// support's reference point, then onto the new surface), and the other vertices follow by the
/// inverse-distance blend of the contact-line displacements, as in with_boundaries, except that
/// vertices on a fixed curve stay on it. Throws InvalidInput("/boundaries", ...) when the number
/// of surfaces differs.
Model with_supports(const Model& model, const std::vector<Surface>& surfaces);

/// Returns the cluster model with new body controls (one per body, in order). The mesh stays as
/// it is: the solver's continuation carries each body from the volume it has to its new target.
/// Throws InvalidInput("/bodies"...) for a film, a wrong count, a value that is not positive, or a
/// pressure (a cluster's body under fixed pressure has no stable equilibrium, as at the start).
Model with_body_controls(const Model& model, const std::vector<BodyControl>& bodies);

/// Returns the model with new cable lengths (one per cable, in order). Each cable's vertices keep
/// their place along its chord and scale their offset from it by the one factor that gives the new
/// length; the film's free vertices follow by the harmonic extension of those shifts (curves,
/// pinned corners and contact lines hold). Throws InvalidInput("/cables"...) for a wrong count and
/// at "/cables/K/length" for a length not above the distance between that cable's ends.
Model with_cable_lengths(const Model& model, const std::vector<double>& lengths);

/// The surface at fraction s between a and b (same kind): points, normals or axes, and radii
/// moved linearly. Throws InvalidInput(field, ...) for different kinds, and at field + "/normal"
/// (or "/axis") when the direction passes through zero.
Surface interpolate_surface(const Surface& a, const Surface& b, double s, const std::string& field);

}  // namespace plateau::engine
