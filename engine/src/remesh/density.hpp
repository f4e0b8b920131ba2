// Vertex density control between L-BFGS rounds (docs/METHOD.md section 7, "Vertex count"): progressive edge splits and half-edge collapses that keep a target edge length h as
// the area grows or shrinks. The caller runs a Delaunay flip pass afterwards.
#pragma once
#include "plateau/engine/model.hpp"

namespace plateau::engine::remesh {

struct DensityOptions {
  double target_edge_length = 0.0;  ///< h in model units; 0 = derive h from target_vertex_count
  int target_vertex_count = 0;      ///< N, used when target_edge_length is 0 (h from the area)
  double split_ratio = 4.0 / 3.0;   ///< split edges longer than split_ratio * h
  double collapse_ratio = 4.0 / 5.0;  ///< collapse edges shorter than collapse_ratio * h
  double max_change_fraction = 0.1;   ///< splits + collapses per call <= this share of N
                                      ///< (at least 1), so the count changes progressively
  double max_normal_turn_degrees = 60.0;  ///< a collapse may turn no remaining face more
  double min_face_quality = 0.1;  ///< 4 sqrt(3) area / sum of squared edges (1 = equilateral)
                                  ///< of every face a collapse or a boundary split creates
  bool split_pinned_boundary = false;  ///< refine boundary edges between two pinned vertices
                                       ///< (the new vertex is pinned on their curve)
  /// Which edges may be split or collapsed: all, interior ones only (two faces), or boundary
  /// ones only (one face), then only those with both ends on curve `boundary_curve` if >= 0.
  enum class EdgeSet { All, Interior, Boundary };
  EdgeSet edges = EdgeSet::All;
  int boundary_curve = -1;
  /// With EdgeSet::Boundary: if >= 0, only edges with both ends on this support (a contact line).
  int boundary_surface = -1;
  bool splits = true;     ///< false: no splits (split_ratio still bounds the edges collapses make)
  bool collapses = true;  ///< false: no collapses
};

struct DensityReport {
  int splits = 0;
  int collapses = 0;
  int vertices_before = 0;
  int vertices_after = 0;
  double target_edge_length = 0.0;  ///< the h that was used
};

/// Edge length h = sqrt(2 A / (sqrt(3) N)) at which about 2N equilateral triangles cover the
/// mesh's area A (a disk has slightly fewer faces: 2N - boundary - 2). Throws InvalidInput
/// unless vertices > 0 and the area is positive.
double target_edge_length_for_count(const Mesh& mesh, int vertices);

/// Splits edges longer than split_ratio * h (longest first), then collapses edges shorter than
/// collapse_ratio * h (shortest first), max_change_fraction * N operations in all, keeping
/// the mesh a 2-manifold of unchanged Euler characteristic and boundary loops with per-face
/// orientation preserved; faceless vertices are removed and constraints renumbered with the
/// vertices. Rules:
///  - an interior edge is split at its midpoint (a Free vertex); a boundary edge whose ends are
///    on the same curve at the curve point halfway in arc length between them, OnCurve (or
///    Pinned when both ends are pinned and split_pinned_boundary is set); a boundary edge
///    between two Free vertices at its midpoint; other boundary edges are left alone;
///  - a collapse never removes or moves a pinned vertex, never moves a boundary vertex off the
///    boundary polygon or removes one through an interior edge, joins boundary vertices only
///    along a boundary edge of one curve (or between Free ones), and is refused when it breaks
///    the link condition, duplicates a face, turns a face by more than max_normal_turn_degrees,
///    creates a face below min_face_quality or an edge longer than split_ratio * h. The kept
///    vertex stays where it is, except that two Free vertices meet at their midpoint and two
///    boundary vertices sliding on the same curve, support or cable meet halfway along it;
///  - vertices on an edge with more than two faces, or whose faces form several fans, are never
///    collapsed, and such edges are never split, so Plateau borders pass through unchanged.
/// New vertices are appended (reorder_spatially restores memory locality if wanted). A call that
/// changes nothing leaves the model untouched, faceless vertices included. O(N log N). Throws
/// InvalidInput for an invalid model (check_model) or options.
DensityReport adjust_density(Model& model, const DensityOptions& options);

}  // namespace plateau::engine::remesh
