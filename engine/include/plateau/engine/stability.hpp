// Stability of a converged surface: the discrete Jacobi operator (docs/METHOD.md section 10).
//
// The second variation of the true area under the shape condition, restricted to one scalar
// offset u_k per moving vertex along a fixed direction d_k:
//   K_kl = d_k^T (H_A - p H_Vol + sum_c tau_c H_Lc)_kl d_l   (the Hessian of the Lagrangian)
// plus, for a contact vertex on a curved support, the term g_k . x_k'' of its path projected
// back onto the support (the support's curvature). The generalised eigenproblem K u = lambda M u
// (M the lumped vertex areas, a third of the incident face areas) is solved for its lowest
// eigenvalues by shift-invert Lanczos (Spectra) on a sparse LDL^T factor of K - sigma M, on the
// subspace of the linear constraints C^T u = 0 by a Schur complement.
//
// Which vertices move, and how:
//  - Free vertices off every boundary: along the area-weighted unit normal.
//  - Vertices on fixed curves, sliding or pinned: held (u = 0). Sliding only re-parametrises.
//  - Contact vertices (VertexKind::OnSurface): in the support's tangent plane across the contact
//    line, projected back onto the support.
//  - Cable vertices: in the film's tangent plane across the cable, with each cable's length held
//    (one linear constraint per cable).
//  - Vertices on non-manifold edges (cluster borders): held; clusters are not analysed.
// Fixed volume adds the constraint q^T u = 0, q_k = d_k . dVol/dx. The pressure p is the
// least-squares ratio of d.dA to d.dVol over the free vertices only (a held vertex's area
// gradient is its support's reaction); cable tensions likewise over each cable's vertices.
//
// Counting: rigid motions the boundary allows (translations and rotations whose velocity vanishes
// at pinned vertices, is tangent to the curve at sliding ones and to the support at contact
// ones), taken as normal fields, span the rigid subspace of dimension r. The r eigenvalues
// nearest zero are the rigid ones; nullity = r + the other eigenvalues with |lambda| A below
// kNullTolerance; index = the remaining negative eigenvalues.
#pragma once
#include "plateau/engine/model.hpp"
#include "plateau/engine/problem.hpp"

#include <Eigen/Core>

#include <optional>
#include <string>
#include <vector>

namespace plateau::engine {

/// |lambda| * area below this counts toward the nullity (the sphere's 4 / R^2 is 16 pi / A).
inline constexpr double kNullTolerance = 1e-2;

struct StabilityCount {
  int index = 0;    ///< negative eigenvalues (rigid ones excluded)
  int nullity = 0;  ///< rigid motions plus eigenvalues at zero
  int rigid = 0;    ///< rigid motions the boundary allows, among the nullity
  /// The lowest eigenvalues, ascending (units 1/length^2).
  std::vector<double> lowest;
  /// The lowest eigenvalue that is not a rigid motion (NaN when none was computed).
  double lowest_nonrigid = 0.0;
  /// Its mode, one value per vertex (0 on held vertices), scaled to max |u| = 1.
  Eigen::VectorXd mode;
  bool complete = true;  ///< false when every computed eigenvalue was negative (index a lower bound)
};

struct StabilityResult {
  std::optional<StabilityCount> fixed_volume;  ///< when the problem defines a volume
  StabilityCount fixed_pressure;
  double pressure = 0.0;   ///< p fitted on the free vertices
  int unknowns = 0;        ///< moving vertices
  int constraints = 0;     ///< cable lengths (plus the volume under fixed volume)
  /// The verdict under the constraint that matches the control (fixed volume for volume control,
  /// fixed pressure otherwise): index 0.
  bool stable = true;
  std::string judged_under;  ///< "fixed_volume" or "fixed_pressure"
  std::string message;
};

struct StabilityOptions {
  int eigenvalues = 12;  ///< how many of the lowest eigenvalues to compute
};

/// Analyses `model` (a converged, polished surface) under `control`. Fixed volume is reported
/// unless the control is t = 0 (a minimal surface: p = 0, no volume to hold). Throws
/// InvalidInput("stability", ...) for a cluster or a model with no moving vertex, and
/// NumericalFailure when the eigensolver does not converge.
StabilityResult analyse_stability(const Model& model, const Control& control,
                                  const StabilityOptions& options = {});

}  // namespace plateau::engine
