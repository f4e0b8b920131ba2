// Accuracy polish: turns a converged CVT-CMC result into a discrete CMC surface (docs/METHOD.md section 6).
//
// The ECVT optimum is not a discrete area minimiser: its vertices sit 5-30x farther from the true
// surface than those of plain area minimisation. The polish moves every free vertex only along a
// fixed unit vertex normal n_i (area-weighted, frozen for one pass), x_i = x0_i + s_i n_i, and
// minimises the true area A under the shape condition in the N_free scalar unknowns s_i:
//   volume:   A subject to Vol = V     (residual n_i . (grad A - p grad Vol)_i, p the multiplier)
//   pressure: A - p Vol, p fixed
// Tangential positions, and so the CVT triangles, stay as the solver left them; docs/METHOD.md section 6
// measured 6.8e-4 max distance on the catenoid at N = 648 (ECVT alone 6.8e-3) with the smallest
// angle unchanged.
//
// Two methods solve it. Newton (the default): each iteration takes the normals of its start
// state and solves the sparse symmetric system of the exact Hessian of area - p Vol restricted to
// the normal offsets, n_i^T H_ij n_j (docs/METHOD.md section 10: the discrete Jacobi operator), with the one
// volume multiplier by a Schur complement (energy terms, engine/src/energy/terms), then a line
// search on A - p Vol (or on A after the volume retraction) under the angle guard; it converges
// quadratically to the state whose residual, in its own normals, is below the tolerance.
// L-BFGS (kept for comparison): per pass the normals are frozen and L-BFGS minimises over the
// offsets, then the normals are recomputed and the pass repeats.
#pragma once
#include "plateau/engine/model.hpp"
#include "plateau/engine/problem.hpp"

#include <Eigen/Core>

#include <functional>
#include <string>

namespace plateau::engine {

enum class PolishMethod { Newton, Lbfgs };

struct PolishOptions {
  PolishMethod method = PolishMethod::Newton;
  int max_newton_iterations = 30;  ///< Newton: steps (each in the normals of its start state)
  /// Newton: largest normal move per step, in mean edges (the full step is taken below it).
  double newton_max_step_edges = 0.5;
  int max_passes = 6;           ///< L-BFGS: outer passes (normals recomputed at the start of each)
  int max_iterations = 3000;    ///< L-BFGS: iterations over all passes
  int lbfgs_memory = 10;
  /// Stop when the dimensionless residual (PolishResult::residual * sqrt(area)) is below this.
  double tolerance = 1e-5;
  /// Angle guard, a hard constraint on every step: the smallest angle of the mesh may fall by at
  /// most max_angle_drop_deg, and not below min_angle_floor_deg if it started above it.
  double min_angle_floor_deg = 30.0;
  double max_angle_drop_deg = 5.0;
  double max_step_edges = 0.1;          ///< largest normal move per L-BFGS step, in mean edges
  /// Largest move of a vertex: in one pass (L-BFGS), from the input over the whole polish (Newton).
  double max_displacement_edges = 1.0;
  /// Called after every accepted step (Newton or L-BFGS) with the current positions (3N, finite),
  /// the iterations so far and the scaled residual (in the normals the step was taken in); returning false stops the polish, which keeps
  /// that state (PolishResult::stopped). Must not keep references past the call.
  std::function<bool(const Eigen::VectorXd& x, int iterations, double scaled_residual)> progress;
};

struct PolishResult {
  int iterations = 0;  ///< Newton steps, or L-BFGS iterations over all passes
  int passes = 0;      ///< normal frames used: one per Newton step, or the L-BFGS outer passes
  double area_before = 0.0;
  double area_after = 0.0;
  double volume_before = 0.0;  ///< Vol (open surfaces closed by cones, docs/METHOD.md section 3)
  double volume_after = 0.0;
  /// max over free vertices of |n_i . (grad A - p grad Vol)_i| / a_i, with n_i the area-weighted
  /// unit normal and a_i a third of the incident face areas at the final state: |2H_i - p| in
  /// the smooth limit, units 1/length. residual_before is the same at the input with p fitted.
  double residual_before = 0.0;
  double residual = 0.0;
  double scaled_residual = 0.0;  ///< residual * sqrt(area_after), dimensionless
  double min_angle_before_deg = 0.0;
  double min_angle_after_deg = 0.0;
  double angle_floor_deg = 0.0;       ///< the guard's floor that was enforced
  double pressure = 0.0;              ///< p = 2H: the condition's or the volume multiplier
  double max_displacement = 0.0;      ///< largest distance a vertex moved, length units
  bool converged = false;             ///< scaled_residual <= tolerance
  bool stopped = false;               ///< the progress callback asked to stop
  std::string message;                ///< why it stopped, for people
};

/// Polishes `model` in place into a discrete CMC surface under `control`, keeping its
/// connectivity, boundary and tangential vertex distribution. Conditions by control kind:
///  - Volume V: A stationary subject to Vol = V (volume exact to about 1e-13 relative).
///  - Pressure p: A - p Vol stationary (a minimum; unstable equilibria, e.g. a closed bubble under
///    fixed pressure, are refused by the displacement bound and reported as not converged).
///  - T with t = 0: plain area minimisation (p = 0, a minimal surface).
///  - T with t != 0, and TAuto: A stationary at the current volume. t sets the shape only through
///    the ECVT pressure relation p = 3tA / (2 F_ECVT), which is biased at finite N (F_ECVT -> sigma
///    A^2 only as N grows, docs/METHOD.md section 4), and fixed-pressure area minimisation has no minimum past
///    a cap's hemisphere or for a closed bubble, where a t-run is stable; holding the volume is
///    stable on the whole branch and keeps the state's volume. The multiplier is reported.
/// Pinned and curve-sliding vertices stay where they are: normal motion would leave the curve, and
/// tangential motion lets the area drag them into slivers (measured: it only hits the angle guard).
/// Vertices on boundary or non-manifold edges are held too, except contact-line vertices on a
/// plane support (VertexKind::OnSurface): they move in the plane across the contact line, so the
/// contact angle is part of the stationarity (90 deg for a film that does not wet the support).
/// Cable vertices and contact lines on curved supports are held. The Hessian pattern and its
/// symbolic factorisation are built once (Newton); the assembly runs on all cores. Precondition: check_model passes. Throws
/// InvalidInput (model left unchanged) for an unusable model or a non-finite area gradient.
PolishResult polish(Model& model, const Control& control, const PolishOptions& options = {});

}  // namespace plateau::engine
