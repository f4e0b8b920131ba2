// A form-finding problem as the engine receives it (the protocol parses JSON into this).
#pragma once
#include "plateau/engine/curve.hpp"
#include "plateau/engine/forces.hpp"
#include "plateau/engine/mesh.hpp"
#include "plateau/engine/model.hpp"
#include "plateau/engine/surface.hpp"

#include <optional>

#include <cstdint>
#include <vector>

namespace plateau::engine {

struct InitialSpec {
  /// Band: a one-sided band spanning one closed curve that runs twice around (a Moebius band's
  /// boundary): the ruled strip joining c(s) to c(s + 1/2).
  enum class Kind { Auto, Disk, Tube, Sphere, Mesh, Band };
  Kind kind = Kind::Auto;
  Vec3 center = Vec3::Zero();  ///< Sphere
  double radius = 0.0;         ///< Sphere; 0 = choose from the control (volume) or 1
  Mesh mesh;                   ///< Mesh: already read and validated (io.hpp)
  /// Mesh: > 0 refines or coarsens the given mesh to about this many vertices before the solve
  /// (the problem file's `vertices` beside a mesh); 0 keeps the mesh's own count.
  int mesh_vertices = 0;
};

/// Shape control. Sign convention (documented in the README): positive t, pressure or volume
/// inflate along the surface normal (a sphere's outward normal; a disk spanning a circle
/// bulges toward the circle's normal).
struct Control {
  enum class Kind { T, TAuto, Pressure, Volume };
  Kind kind = Kind::T;
  double value = 0.0;  ///< t, p = 2H (Laplace pressure per unit tension), or the target volume
};

enum class BoundaryMode { Slide, Pin };
enum class EnergyForm { Ecvt, SqrtEcvt };  ///< F_ECVT - t F_Vol, or sqrt(F_ECVT) - t F_Vol
enum class Sampling { Poisson, Random };

/// A free boundary on a support surface (a bubble resting on a table, one end of a liquid bridge
/// between plates): the film's contact line slides on `surface`. It starts as the circle of
/// `radius` about the surface point nearest `center`, in the surface's tangent plane there,
/// projected onto the surface. Without a center: the point nearest the first fixed curve's
/// centre, or the origin. Without a radius: from the other loop or the control
/// (detail::resolve_contact_circles, initial/builders.hpp): a lone contact line takes the
/// hemisphere of the volume (radius (3 V / 2 pi)^(1/3)), or 2 / p under a pressure, else 1; one
/// paired with a fixed curve takes that curve's radius; two contact lines take the cylinder of
/// the volume between them (sqrt(V / (pi d)), d the distance of the two centres), 1 / p under a
/// pressure, else d. On a sphere or cylinder the radius is kept below 0.8 of the support's.
struct SurfaceBoundary {
  Surface surface;
  std::optional<Vec3> center;
  std::optional<double> radius;
};

/// A cable between two fixed points with a prescribed length, free in space. Open polylines in
/// Problem::boundaries close the loop: a loop is a chain of open polylines and cables, end to end.
struct CableSpec {
  Vec3 from = Vec3::Zero();
  Vec3 to = Vec3::Zero();
  double length = 0.0;
};

/// One body of a bubble cluster: it starts as the sphere about `center` with `radius` (0: the
/// radius whose ball, cut by the support if any, has the target volume; required under pressure).
struct BodySpec {
  Vec3 center = Vec3::Zero();
  double radius = 0.0;
  BodyControl control;
};

/// A boundary process (paper Figure 12): after the first solve, the boundary curves move in
/// `steps` equal steps to `to` (same count and kinds; polylines with the same point counts,
/// interpolated point by point), each step warm-started from the last.
/// What a sweep or a process does at the end of its branch (the judged lowest eigenvalue
/// crossing zero, or a step that does not converge): stop there keeping the last stable state,
/// or report it as an event and go on (a topology change such as a neck cut may follow).
enum class AtBranchEnd { Stop, Continue };

struct BoundaryProcess {
  std::vector<Curve> to;
  int steps = 10;
  /// The supports of the on_surface boundaries at the end (same count and kinds as
  /// Problem::surface_boundaries; empty: they stay). A plane's point and normal, a sphere's
  /// centre and radius, a cylinder's point, axis and radius move linearly; the contact lines
  /// follow their supports.
  std::vector<Surface> supports_to;
  /// Used when problem.stability is on (each step is then polished and analysed); without it a
  /// process stops at the first step that does not converge, as it always did.
  AtBranchEnd at_branch_end = AtBranchEnd::Stop;
};

/// A parameter sweep: the control takes `steps` equal steps from `from` to `to` (steps + 1
/// solves), each warm-started from the last, polished and analysed for stability.
struct Sweep {
  enum class Kind { T, Pressure, Volume };
  Kind control = Kind::Volume;
  double from = 0.0;
  double to = 1.0;
  int steps = 10;
  AtBranchEnd at_branch_end = AtBranchEnd::Stop;
};

struct Problem {
  /// Fixed boundary curves: closed circles and polylines; open polylines only as parts of a loop
  /// with cables.
  std::vector<Curve> boundaries;
  std::vector<SurfaceBoundary> surface_boundaries;  ///< free contact lines on support surfaces
  std::vector<CableSpec> cables;
  /// Bubble cluster: two or more bodies (one body: a single bubble with its own control). Needs
  /// no boundaries; `support`, when set, is the table the cluster rests on.
  std::vector<BodySpec> bodies;
  std::optional<Surface> support;
  std::optional<BoundaryProcess> process;
  std::optional<Sweep> sweep;  ///< not together with process
  InitialSpec initial;
  /// Vertex count of a generated initial mesh. Unless edge_length is set, the solver holds the
  /// count it starts with (about this for a generated mesh) as the area changes (solver.hpp).
  int vertices = 1000;
  /// > 0: the target edge length (model units) the solver keeps between L-BFGS rounds, adding or
  /// removing vertices as the area grows or shrinks (remesh/density.hpp); 0: hold the count.
  double edge_length = 0.0;
  /// Run the accuracy polish (polish.hpp) after convergence: on for batch work; interactive
  /// sessions turn it off.
  bool polish = true;
  /// Analyse the stability of the converged surface (stability.hpp): index, nullity and the
  /// lowest eigenvalues of the discrete Jacobi operator under fixed volume and fixed pressure.
  bool stability = false;
  /// Physical units of the forces report (forces.hpp); none: T = 1 and model lengths.
  std::optional<Units> units;
  Control control;
  BoundaryMode boundary_mode = BoundaryMode::Slide;
  EnergyForm energy = EnergyForm::Ecvt;
  Sampling sampling = Sampling::Poisson;
  int max_iterations = 20000;        ///< total L-BFGS iterations over all rounds
  double time_limit_seconds = 0.0;   ///< wall-clock limit; 0 = none
  /// > 0: the stopping test on the scaled projected gradient max_i |g_i| sqrt(A) / F
  /// (dimensionless; the meaning this field always had). 0 (the default): the test in the
  /// problem's own units, centroid_tolerance.
  double tolerance = 0.0;
  /// The default stopping test: every vertex within this fraction of its local edge length of
  /// the centroid of its Voronoi cell (|x_i - c_i| / h_i, estimated from the projected gradient
  /// as |g_i| / (2 N m_i h_i)). Shapes and angles are unchanged below about 1e-2; the polish
  /// then sets the accuracy.
  double centroid_tolerance = 5e-3;
  /// With it, in the normal direction: every free vertex's mean-curvature residual (the normal
  /// part of the gradient as a curvature error, |dH_i|) times sqrt(A) below this. The centroid
  /// test alone would let the normal forces of a changed t or a slowly pinching neck through
  /// (a centroid distance of 5e-3 h matches dH sqrt(A) of about 0.5 at 1000 vertices).
  /// Measured (catenoid 2k / 8k, V = 4 cap 2k: L-BFGS iterations): no normal test 103 / 229 /
  /// 338; 2e-2: 191 / 418 / 496; 5e-3: 318 / 808 / 595.
  double normal_tolerance = 3e-2;
  std::uint64_t seed = 1;
};

}  // namespace plateau::engine
