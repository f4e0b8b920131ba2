// Initial models for the free-boundary problems and bubble clusters (issue 7), dispatched from
// build_initial_model.
#pragma once
#include "plateau/engine/model.hpp"
#include "plateau/engine/problem.hpp"

namespace plateau::engine::detail {

/// problem.bodies (two or more, or one on a support): the cluster of spheres about the bodies'
/// centres, cut where they overlap by their radical planes (the walls) and by the support;
/// face_bodies set, outward normals, contact-line vertices OnSurface. initial/cluster.cpp.
Model build_cluster(const Problem& problem);

/// problem.surface_boundaries (one): a film over the initial contact circle on the support,
/// bulged to the volume control when there is one; contact-line vertices OnSurface.
/// initial/free_boundary.cpp.
Model build_surface_film(const Problem& problem);

/// problem.cables with open polylines in problem.boundaries forming one loop: a disk spanning
/// the loop, each cable starting as a planar arc of its length; cable vertices Cable, their end
/// points Pinned, the polylines' vertices OnCurve (or Pinned under BoundaryMode::Pin).
/// initial/free_boundary.cpp.
Model build_cable_film(const Problem& problem);

}  // namespace plateau::engine::detail
