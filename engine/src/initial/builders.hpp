// Initial models for the free-boundary problems and bubble clusters, dispatched from
// build_initial_model.
#pragma once
#include "plateau/engine/model.hpp"
#include "plateau/engine/problem.hpp"

#include <random>
#include <string>
#include <vector>

namespace plateau::engine::detail {

// The disk builder's pieces (initial/initial.cpp), shared with the free-boundary films.

/// Fewest boundary vertices of a generated loop.
constexpr int kMinBoundary = 8;

/// Edge length h of equilateral triangles covering `area` with about 2n faces.
double target_edge_length(double area, int n);

/// Vector area of the faces (half the sum of their edge cross products).
Vec3 vector_area(const Mesh& mesh);
/// Reverses every face's orientation.
void flip_all(Mesh& mesh);

/// Boundary vertex counts for loops of the given lengths at spacing h (at least kMinBoundary
/// each), leaving at least half of the budget n to the interior so a long, thin loop cannot eat
/// every vertex.
std::vector<int> boundary_counts(const std::vector<double>& lengths, double h, int n);

/// Boundary samples of a disk's loop, in loop order.
struct LoopSamples {
  std::vector<double> param;  ///< curve parameter of each boundary vertex
  std::vector<Vec3> points;   ///< the boundary vertices (curve.point_at(param), or exact points)
};

/// A disk of about `vertices` vertices spanning `loop` (a closed loop sampling `curve`): its
/// vertices 0 .. nb - 1 are loop.points in order; interior samples (Poisson or random) inside
/// the loop's projection onto the plane through curve.center() normal to curve.normal(),
/// Delaunay, the heights harmonic (or, when that projection is no disk, the unit parameter
/// disk mapped radially through curve.point_at and relaxed). Faces are not oriented. The planar
/// parameter coordinates (x, y interleaved, one pair per vertex) go to uv_out when given.
Mesh disk_over_loop(const Curve& curve, const LoopSamples& loop, int vertices, Sampling sampling,
                    std::mt19937_64& rng, std::vector<double>* uv_out = nullptr);

/// Replaces the positions of vertices fixed_count .. n - 1 by the discrete harmonic extension
/// (cotangent weights of the parameter triangulation uv) of vertices 0 .. fixed_count - 1.
void harmonic_extension(Mesh& mesh, const std::vector<double>& uv, int fixed_count);

/// One loop of a tube: the curve its samples follow (projected onto `surface` when set: a
/// contact line), and the constraint of its vertices.
struct TubeLoop {
  Curve curve;
  const Surface* surface = nullptr;
  VertexConstraint constraint;
};

/// A tube of about problem.vertices vertices between two loops, normals away from the axis
/// through the loop centres; its boundary vertices carry the loops' constraints. The caller sets
/// the model's curves and surfaces. Throws InvalidInput("/boundaries") when the loops coincide or
/// lie too far apart. initial/initial.cpp.
Model tube_between(const TubeLoop& a, const TubeLoop& b, const Problem& problem,
                   std::mt19937_64& rng);

/// Where an engine error about on_surface boundary k points: "/boundaries/k" when the problem
/// has no curves (the document's index then), else "/surface_boundaries/k" (the protocol maps it).
std::string surface_field(const Problem& problem, int k);

/// The starting contact circle of each on_surface boundary (centre on the support, radius), the
/// given values or the defaults (SurfaceBoundary, problem.hpp). Throws InvalidInput naming the
/// field for non-finite centres and radii <= 0.
struct ContactStart {
  Vec3 center;
  double radius = 1.0;
};
std::vector<ContactStart> resolve_contact_circles(const Problem& problem);

/// problem.bodies (two or more, or one on a support): the cluster of spheres about the bodies'
/// centres, cut where they overlap by their radical planes (the walls) and by the support;
/// face_bodies set, outward normals, contact-line vertices OnSurface. initial/cluster.cpp.
Model build_cluster(const Problem& problem);

/// Two loops, at least one of them a contact line (problem.surface_boundaries with closed
/// problem.boundaries): the tube between them, contact-line vertices OnSurface (surface k for
/// on_surface boundary k), the curves' OnCurve (or Pinned). initial/free_boundary.cpp.
Model build_contact_tube(const Problem& problem);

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
