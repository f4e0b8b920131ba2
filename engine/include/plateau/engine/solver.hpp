// The CVT-CMC solver: L-BFGS rounds on F_ECVT - t F_Vol alternating with Delaunay flip passes.
#pragma once
#include "plateau/engine/model.hpp"
#include "plateau/engine/polish.hpp"
#include "plateau/engine/problem.hpp"
#include "plateau/engine/stability.hpp"

#include <atomic>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace plateau::engine {

/// Metrics after one L-BFGS iteration (passed to the observer) or at the end of a run.
struct IterationStatus {
  int iteration = 0;       ///< L-BFGS iterations so far, over all rounds
  int round = 0;           ///< L-BFGS round (flip passes happen between rounds)
  double energy = 0.0;     ///< the objective the optimiser sees
  double ecvt = 0.0;       ///< F_ECVT with its factor N
  double area = 0.0;
  double volume = 0.0;     ///< enclosed volume (open surfaces: closed by cones, docs/METHOD.md section 3)
  double t = 0.0;          ///< CVT-CMC parameter (positive inflates)
  double pressure = 0.0;   ///< p = 2H implied by t (docs/METHOD.md section 4): 3 t A / (2 F_ECVT); for the
                           ///< sqrt form 3 t A / sqrt(F_ECVT); under volume control t is the
                           ///< multiplier, so this is the multiplier as a pressure
  double grad_norm = 0.0;  ///< max per-vertex projected gradient, scaled by sqrt(A)/F (dimensionless)
  /// max_i |x_i - c_i| / h_i, the distance of a vertex from its cell's centroid in local edge
  /// lengths, from the projected gradient (the default stopping test, Problem::centroid_tolerance)
  double centroid_residual = 0.0;
  /// max over free vertices of |dH_i| sqrt(A), the normal part of the projected gradient as a
  /// mean-curvature error (Problem::normal_tolerance)
  double normal_residual = 0.0;
  int flips = 0;           ///< edge flips so far
  double seconds = 0.0;    ///< wall time since the run started
  int vertices = 0;
  int faces = 0;
  int components = 0;        ///< connected components (updated after each flip pass)
  int topology_events = 0;   ///< mesh surgeries so far (docs/METHOD.md section 7)
  bool orientable = true;    ///< false while the film is one-sided (a Moebius band)
  int splits = 0;            ///< density control: edge splits so far (remesh/density.hpp)
  int collapses = 0;         ///< density control: edge collapses so far
  /// Polish stage (after convergence, problem.polish): reported through
  /// SolverOptions::polish_progress, with the other fields frozen at the converged state.
  bool polishing = false;
  int polish_iterations = 0;
  double polish_residual = 0.0;  ///< scaled (dimensionless) residual, PolishResult
};

/// Something that happened during a run, for reports and session events.
struct SolverEvent {
  /// Topology: a mesh surgery, bridge cut, contact closure or change of sidedness. VertexCount:
  /// density control or the coarse-to-fine refinement. BranchEnd: a sweep or process passed the
  /// end of its branch and went on (AtBranchEnd::Continue). Step and WarmStart come from
  /// engine::solve only (solve.hpp), to its observer, never into SolveResult::events: a process
  /// or sweep begins a step, and a step after the first starts from the last step's surface.
  enum class Kind { Topology, VertexCount, BranchEnd, Step, WarmStart };
  int iteration = 0;
  std::string description;
  Kind kind = Kind::Topology;
  int vertices_before = 0;  ///< vertex counts around the event
  int vertices_after = 0;
  // Filled for the observers (SolverOptions::on_event, engine::solve), not kept in reports:
  int components = 0;       ///< connected components after the event
  bool orientable = true;   ///< the film after the event is two-sided
  int step = 0;             ///< the process or sweep step (0: the first solve, or a plain solve)
  int steps = 0;            ///< Step: the planned steps
};

/// Converged: gradient tolerance met and a flip pass changed nothing. Stalled: the line search
/// could make no progress above the tolerance. NumericalFailure: no finite state could be reached.
/// Diverged: the area grew without bound (the control has no stable equilibrium, e.g. a closed
/// bubble under pressure control). NoFilm: the surface shrank away (its area fell below
/// kNoFilmAreaFraction of the initial area, or it kept fewer than 4 vertices), as a closed
/// surface does under t = 0.
enum class StopReason {
  Converged,
  IterationLimit,
  TimeLimit,
  Cancelled,
  Stalled,
  NumericalFailure,
  Diverged,
  NoFilm
};
const char* to_string(StopReason reason);
/// A film whose area falls below this fraction of its initial area has shrunk away (NoFilm).
inline constexpr double kNoFilmAreaFraction = 1e-4;

/// Spread of a measured angle over the vertices where it was measured.
struct AngleSummary {
  double mean_deg = 0.0;
  double min_deg = 0.0;
  double max_deg = 0.0;
  int count = 0;
};

/// One body of a cluster at the end of a run.
struct BodyResult {
  double volume = 0.0;
  double target = 0.0;    ///< the target volume (volume control) or the volume reached
  double pressure = 0.0;  ///< p = 2H measured from the area gradient (least squares, all bodies)
};

/// One cable at the end of a run.
struct CableResult {
  double length = 0.0;
  double target = 0.0;
  /// Tension per unit surface tension, measured from the area gradient: the radius of the arc a
  /// cable forms on a flat film.
  double tension = 0.0;
};

/// One contact line (a boundary loop of OnSurface vertices) at the end of a run: the contact
/// angle, measured inside the film between the support's tangent plane and the film's tangent
/// at each contact-line vertex, from a quadratic fit along the film's conormal (2nd order in
/// the edge length), and the loop's size.
struct ContactResult {
  int surface = -1;  ///< the model's support (on_surface boundary) index
  double mean_deg = 0.0;
  double min_deg = 0.0;
  double max_deg = 0.0;
  double std_deg = 0.0;
  int count = 0;         ///< vertices where the angle was measured
  Vec3 center = Vec3::Zero();  ///< centroid of the contact line's vertices
  double radius = 0.0;   ///< their mean distance from it (a circle's radius)
};

struct SolveResult {
  Model model;             ///< the last good state
  IterationStatus status;  ///< metrics of that state
  StopReason reason = StopReason::IterationLimit;
  bool converged() const { return reason == StopReason::Converged; }
  std::string message;     ///< why it stopped, for people
  /// Least-squares p with grad A = p grad Vol over the free vertices: the discrete surface's own
  /// pressure, measured without the CVT term (compare with the analytic 2H).
  double pressure_measured = 0.0;
  std::vector<SolverEvent> events;  ///< topology and vertex-count changes, in order
  /// The polish stage, when it ran (problem.polish and converged): residual before and after,
  /// largest displacement, area, volume and smallest angle before and after. status describes
  /// the polished state, except energy/grad_norm/t, which stay those of the CVT-CMC optimum.
  std::optional<PolishResult> polish;
  std::vector<BodyResult> bodies;       ///< clusters: per body
  std::vector<CableResult> cables;      ///< per cable
  std::vector<ContactResult> contacts;  ///< per contact line, by support index
  /// Clusters: angles between consecutive sheets around the Plateau borders (120 deg at
  /// equilibrium), from each sheet's fitted tangent in the plane normal to the border.
  std::optional<AngleSummary> border_angles;
  /// The stability analysis of the final state (problem.stability, converged, not a cluster).
  std::optional<StabilityResult> stability;
  std::string stability_error;  ///< why the analysis could not run, when it was asked for
  /// The film's forces on its curves, cables and supports (forces.hpp), in problem.units.
  std::optional<ForcesResult> forces;
};

/// Called after every iteration with the current state; must not keep references past the call.
using Observer = std::function<void(const Model&, const IterationStatus&)>;

struct SolverOptions {
  int lbfgs_memory = 8;
  /// L-BFGS's initial inverse Hessian: the cotangent-Laplacian metric (true) or gamma I.
  bool preconditioner = true;
  /// Rounds whose flip pass still flips stop at loose_round_factor times the tolerance (their
  /// connectivity is about to change anyway); only a round after a pass with no flips is run to
  /// the tolerance itself.
  double loose_round_factor = 4.0;
  /// Coarse to fine: a model that build_initial_model(problem) made (the caller says so with
  /// initial_from_problem) with at least coarse_min_vertices vertices is first solved at a
  /// quarter of the count with the problem's own control, to twice the tolerance and without
  /// topology changes; its edges are then split (longest first, boundary midpoints on their
  /// curves, so the CVT stays irregular) up to the full count, and the run goes on from there.
  /// Topology decisions are taken at the full resolution only. Not for t "auto" (its t0 is the
  /// initial surface's), meshes given by the user, clusters, or a target edge length.
  bool coarse_to_fine = true;
  bool initial_from_problem = false;
  int coarse_min_vertices = 16000;
  /// Mesh surgery and bridge cuts between rounds (false: unflippable edges stay as they are).
  bool topology_changes = true;
  int max_round_iterations = 2000;  ///< L-BFGS iterations before a flip pass is forced
  int max_rounds = 200;
  /// Density control between rounds: when the count is off its target (the starting count, or
  /// the count problem.edge_length needs on the current area) by more than density_band, split
  /// the longest or collapse the shortest edges, at most max_change_fraction of N per round.
  /// Rounds that change the count do not count as converged.
  bool density_control = true;
  double density_band = 0.05;
  /// Sliding curves keep about length / h vertices each: rebalanced when off by more than this.
  double boundary_band = 0.03;
  double max_change_fraction = 0.1;
  int max_density_rounds = 60;  ///< rounds with a density change, at most (then it stops)
  int max_vertices = 2000000;   ///< under a target edge length the count is held at this cap
  PolishOptions polish;         ///< the polish stage (its tolerance, angle guard, budget)
  /// Called after every polish L-BFGS step (status.polishing, polish_iterations,
  /// polish_residual set; the other fields those of the converged state). The run's observer is
  /// not called during the polish; cancel and the time limit still stop it.
  std::function<void(const IterationStatus&)> polish_progress;
  /// Called with each event as the run records it (the events of SolveResult::events, in
  /// order), just before the observer sees the next iteration, or at the end of the run; with
  /// components and orientable of the film at that moment.
  std::function<void(const SolverEvent&)> on_event;
};

/// Runs the CVT-CMC optimisation. Only the calling thread touches the model; `cancel` may be set
/// from another thread and is checked after every iteration. Between rounds: density control
/// (splits and collapses toward the count problem.edge_length needs on the current area, or
/// holding the count the run starts with; sliding curves keep about length / h vertices each),
/// then a Delaunay flip pass with mesh surgery. After convergence, the polish when
/// problem.polish.
class Solver {
 public:
  Solver(Model model, const Problem& problem, SolverOptions options = {});

  SolveResult run(const Observer& observer = {}, const std::atomic<bool>* cancel = nullptr);

  const Model& model() const { return model_; }
  /// True when run() starts with a coarse level (SolverOptions::coarse_to_fine).
  bool coarse_level_applies() const;
  /// Current t (for "auto": the t0 estimate of docs/METHOD.md section 5, fixed at the start).
  double t() const { return t_; }

 private:
  Model model_;
  Problem problem_;
  SolverOptions options_;
  double t_ = 0.0;
  std::vector<SolverEvent> events_;

  // Solves a quarter-count initial model and refines it into model_; status counts its work.
  void coarse_level(const Observer& observer, const std::atomic<bool>* cancel,
                    IterationStatus& status);
};

}  // namespace plateau::engine
