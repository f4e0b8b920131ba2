#include "plateau/engine/solver.hpp"

#include "energy/constraints.hpp"
#include "energy/objective.hpp"
#include "energy/piece_volumes.hpp"
#include "energy/terms/boundary_spacing_term.hpp"
#include "optim/lbfgs.hpp"
#include "optim/preconditioner.hpp"
#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/quality.hpp"
#include "remesh/bridge.hpp"
#include "remesh/contact_closure.hpp"
#include "remesh/density.hpp"
#include "remesh/flips.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <sstream>

namespace plateau::engine {

const char* to_string(StopReason reason) {
  switch (reason) {
    case StopReason::Converged: return "converged";
    case StopReason::IterationLimit: return "iteration_limit";
    case StopReason::TimeLimit: return "time_limit";
    case StopReason::Cancelled: return "cancelled";
    case StopReason::Stalled: return "stalled";
    case StopReason::NumericalFailure: return "numerical_failure";
    case StopReason::Diverged: return "diverged";
    case StopReason::NoFilm: return "no_film";
  }
  return "unknown";
}

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kPi = 3.14159265358979323846;

// Weight of the boundary's 1D centroidal term relative to N h (see CmcObjective::evaluate).
constexpr double kSlideWeight = 2.0;
// The contact lines' spacing term (CmcObjective::evaluate) at this share of the curves' weight.
// Uneven spacing there also pushes vertices off the line's own shape (the chord forces of a long
// and a short edge do not cancel across the line). Measured spread of the contact radii (half
// catenoid, 878 vertices; liquid bridge, 692): share 0 (no term) 0.2 % and 6 %, 0.25: 0.16 % and
// 7 %, 0.4: 1.7 % and under 2 %, 0.5: 0.27 % and under 2 %, 0.6: 0.38 % and under 2 %, 1: 1.6 %
// and under 2 %. The spread follows the mesh's history more than the weight; 0.5 holds both.
constexpr double kContactSpacingShare = 0.5;
// Volume continuation: largest volume change per step, as a normal displacement in edge lengths,
// and the L-BFGS iterations spent on each intermediate target.
constexpr double kVolumeStepEdges = 0.5;
constexpr int kContinuationIterations = 60;
// The same with the Laplacian metric, whose retraction moves the surface along P^-1 grad Vol
// (a smooth bump) rather than along each vertex normal. Measured on the V = 4 cap at 2k vertices
// (edges per step, iterations per step -> total iterations, smallest angle): 0.5, 60 -> 687,
// 33.8; 2, 30 -> 327, 32.8; 2, 15 -> 338, 35.1; 2, 8 -> 218, 34.0; 4, 15 -> 257, 34.7; one jump
// to the target -> 4037, 34.1 (the rim's triangles then need surgery-free repair for thousands of
// iterations).
constexpr double kMetricVolumeStepEdges = 2.0;
constexpr int kMetricContinuationIterations = 15;
constexpr int kMaxContinuationSteps = 1000;
// A run whose area exceeds this multiple of the initial area has diverged.
constexpr double kDivergenceFactor = 1000.0;
// A run under a pressure or t control whose line search fails after the area has grown past this
// factor of its start has run away too (reported as diverged, not stalled).
constexpr double kStalledRunawayFactor = 4.0;
// A cluster's borders count as settled when the border phase lowers the area by less than this
// fraction. Border and CVT rounds keep trading about 1e-7 of the area (each moves the other's
// first row of triangles), so a tighter bound is never met; the polish settles the rest.
constexpr double kBorderSettled = 1e-6;
// A border chain is re-sampled at even spacing once one of its edges is this fraction longer or
// shorter than the chain's mean edge.
constexpr double kBorderSpacingSlack = 0.25;
// ... or when the border phase moves no border vertex farther than this many mean edge lengths
// (the trade between border and CVT rounds above is some 1e-6 of the area on a 500-vertex triple
// bubble, and it never falls below 1e-6 there while the borders move 0.01 edges a round).
constexpr double kBorderSettledMove = 0.01;
// L-BFGS iterations of a cluster's CVT round while its borders still move.
constexpr int kClusterMovingRoundIterations = 200;
// The border phase's scaled gradient tolerance when the problem sets none.
constexpr double kBorderTolerance = 1e-7;
// The border phase lets the sheets follow along their normals until it lowers the area by less
// than this fraction (above the ECVT's own area bias, 1e-4 to 7.5e-4, docs/METHOD.md section 6).
constexpr double kSheetsFollowUntil = 1e-3;

// A film that shrinks away (a closed surface under t = 0) has no answer: the run must say so
// instead of converging to a point. The reason when the mesh has lost vertices down to fewer
// than 4 (a tetrahedron is the smallest closed surface; a film that starts as one triangle may
// stay one), has no faces, or has an area below kNoFilmAreaFraction of the initial one; nothing
// while the film stands.
std::optional<std::string> film_vanished(const Mesh& mesh, double initial_area,
                                         int initial_vertices) {
  std::ostringstream os;
  if (mesh.num_vertices() < std::min(4, initial_vertices) || mesh.num_faces() == 0) {
    os << "no film: the surface shrank away to " << mesh.num_vertices() << " vertices and "
       << mesh.num_faces() << " faces (nothing spans the boundaries under this control)";
    return os.str();
  }
  const double area = surface_area(mesh);
  if (!(area >= kNoFilmAreaFraction * initial_area)) {
    os << "no film: the area shrank from " << initial_area << " to " << area << " (below "
       << kNoFilmAreaFraction << " of the initial area; nothing spans the boundaries under this "
       << "control)";
    return os.str();
  }
  return std::nullopt;
}

// The pieces of a film under volume control (docs/USAGE.md, "Topology"): once the film is in
// two or more pieces, each piece holds its own volume, fixed at the moment of the change that
// made it (a split, or the start of a run from a film already in pieces); the largest piece
// takes the rest of the total, so the total stays the control's volume. One total over two
// drops is itself unstable: the smaller drop, at the higher pressure, would empty into the
// larger.
struct PieceHold {
  std::vector<double> targets;  // per piece (energy::PieceVolumes order); the largest's unused
  int largest = -1;

  bool active() const { return targets.size() >= 2; }
  // The targets of a round whose total volume target is `total`.
  std::vector<double> round_targets(double total) const {
    std::vector<double> t = targets;
    if (!active()) return {};
    double others = 0.0;
    for (std::size_t p = 0; p < t.size(); ++p)
      if (static_cast<int>(p) != largest) others += t[p];
    t[largest] = total - others;
    return t;
  }
};

// A piece below the mesh's resolution: it encloses less than a ball one edge length h across,
// pi h^3 / 6, so no mesh of edge h can carry its shape (a thread's debris after a pinch, a
// droplet left on a plate smaller than one triangle).
constexpr double kPieceResolutionBalls = 1.0;

// Brings `hold` up to date after a change of the mesh: removes pieces below the resolution
// (closed pieces and pieces bounded by contact lines only; the largest piece takes their
// volume), then fixes each piece's target at its current volume when the topology changed or
// the count of pieces did, and otherwise carries the targets over by rank of volume (a density
// step renumbers, but does not reorder the pieces' sizes). Returns the descriptions of topology
// events; `removed` is set when vertices were removed.
std::vector<std::string> hold_pieces(Model& model, PieceHold& hold, bool topology_changed,
                                     double edge_length, bool& removed) {
  std::vector<std::string> events;
  removed = false;
  energy::PieceVolumes pieces(model);
  Eigen::VectorXd v;
  pieces.evaluate(model.mesh.x, v, nullptr);
  if (pieces.count() >= 2 && std::isfinite(edge_length) && edge_length > 0.0) {
    int largest = 0;
    for (int p = 1; p < pieces.count(); ++p)
      if (std::abs(v[p]) > std::abs(v[largest])) largest = p;
    std::vector<char> held(pieces.count(), 0);
    for (int u = 0; u < model.mesh.num_vertices(); ++u) {
      const int p = pieces.piece_of_vertex()[u];
      const VertexKind k = model.constraints[u].kind;
      if (p >= 0 && (k == VertexKind::OnCurve || k == VertexKind::Pinned || k == VertexKind::Cable)) held[p] = 1;
    }
    const double ball = kPieceResolutionBalls * 3.14159265358979323846 * std::pow(edge_length, 3) / 6.0;
    std::vector<char> drop(pieces.count(), 0);
    bool any = false;
    for (int p = 0; p < pieces.count(); ++p)
      if (p != largest && !held[p] && std::abs(v[p]) < ball) {
        drop[p] = any = true;
        std::ostringstream os;
        os << "a piece of " << pieces.vertex_counts()[p] << " vertices enclosing " << v[p]
           << " was removed: below the mesh's resolution (a ball one edge across holds " << ball
           << "); the largest piece takes its volume";
        events.push_back(os.str());
      }
    if (any) {
      std::vector<Face> kept;
      for (const Face& f : model.mesh.faces)
        if (!drop[pieces.piece_of_vertex()[f[0]]]) kept.push_back(f);
      model.mesh.faces = std::move(kept);
      const int before = model.mesh.num_vertices();
      const std::vector<int> remap = compact_vertices(model.mesh);
      std::vector<VertexConstraint> constraints(model.mesh.num_vertices());
      for (int u = 0; u < before; ++u)
        if (remap[u] >= 0) constraints[remap[u]] = model.constraints[u];
      model.constraints = std::move(constraints);
      removed = true;
      pieces = energy::PieceVolumes(model);
      pieces.evaluate(model.mesh.x, v, nullptr);
    }
  }
  if (pieces.count() < 2) {
    if (hold.active() && !removed && topology_changed)
      events.push_back("the film is one piece again: it holds the total volume");
    hold = PieceHold{};
    return events;
  }
  const int count = pieces.count();
  int largest = 0;
  for (int p = 1; p < count; ++p)
    if (std::abs(v[p]) > std::abs(v[largest])) largest = p;
  if (topology_changed || removed || static_cast<int>(hold.targets.size()) != count) {
    const bool announce = static_cast<int>(hold.targets.size()) != count;
    hold.targets.assign(v.data(), v.data() + count);
    hold.largest = largest;
    if (announce) {
      std::ostringstream os;
      os << "the film is in " << count << " pieces, each holding its own volume from here:";
      for (int p = 0; p < count; ++p)
        os << (p ? ", " : " ") << v[p] << " (" << pieces.vertex_counts()[p] << " vertices)";
      events.push_back(os.str());
    }
    return events;
  }
  // Same pieces, renumbered: the k-th smallest volume takes the k-th smallest target.
  std::vector<int> old_order(count), new_order(count);
  std::iota(old_order.begin(), old_order.end(), 0);
  std::iota(new_order.begin(), new_order.end(), 0);
  const std::vector<double> old = hold.targets;
  const int old_largest = hold.largest;
  std::sort(old_order.begin(), old_order.end(), [&](int a, int b) {
    const double va = a == old_largest ? std::numeric_limits<double>::infinity() : std::abs(old[a]);
    const double vb = b == old_largest ? std::numeric_limits<double>::infinity() : std::abs(old[b]);
    return va < vb;
  });
  std::sort(new_order.begin(), new_order.end(), [&](int a, int b) {
    const double va = a == largest ? std::numeric_limits<double>::infinity() : std::abs(v[a]);
    const double vb = b == largest ? std::numeric_limits<double>::infinity() : std::abs(v[b]);
    return va < vb;
  });
  for (int r = 0; r < count; ++r) hold.targets[new_order[r]] = old[old_order[r]];
  hold.largest = largest;
  return events;
}

double mean_edge_length(const Mesh& mesh) {
  double sum = 0.0;
  for (const Face& t : mesh.faces)
    for (int k = 0; k < 3; ++k) sum += (mesh.point(t[k]) - mesh.point(t[(k + 1) % 3])).norm();
  return mesh.faces.empty() ? 1.0 : sum / (3.0 * mesh.num_faces());
}

// How the optimiser may move each vertex in one round.
enum class Move : std::uint8_t {
  Free,     // anywhere
  Fixed,    // not at all (pinned, or a Plateau border while the sheets relax)
  Curve,    // along its boundary curve (tangent cone at polyline kinks)
  Surface,  // on its support surface
  Plane,    // orthogonal to dir (a border vertex in the strip phase)
  Line      // along dir only (a border vertex on a support in the strip phase)
};

// What a round holds besides the vertex projections.
struct Holds {
  bool volume = false;  // the single enclosed volume (a film or bubble that is not a cluster)
  double volume_target = 0.0;
  // A film in two or more pieces under volume control: each piece's volume (energy::PieceVolumes
  // order) instead of the single total; empty while the film is one piece.
  std::vector<double> piece_targets;
  std::vector<double> body_targets;  // clusters: per body; NaN for pressure-controlled bodies
  std::vector<double> body_t;        // clusters: t of pressure-controlled bodies (0 otherwise)
};

// Scalar equality constraints c_k(x) = target_k held by projection (docs/METHOD.md section 3 for one volume;
// cluster bodies and cable lengths alike): gradients and directions lose their component in the
// span of the projected constraint gradients, and positions are restored by Newton steps along
// them. K is small (bodies + cables), so the K x K systems cost nothing next to the assembly.
class ConstraintSet {
 public:
  ConstraintSet(const Model& model, const Holds& holds)
      : n3_(static_cast<int>(model.mesh.x.size())), bodies_(model), cables_(model) {
    if (holds.volume && holds.piece_targets.size() >= 2) {
      pieces_.emplace(model);
      for (std::size_t p = 0; p < holds.piece_targets.size() && static_cast<int>(p) < pieces_->count(); ++p) {
        kinds_.push_back({Kind::Piece, static_cast<int>(p)});
        targets_.push_back(holds.piece_targets[p]);
      }
    } else if (holds.volume) {
      volume_.emplace(model);
      kinds_.push_back({Kind::Volume, 0});
      targets_.push_back(holds.volume_target);
    }
    for (std::size_t b = 0; b < holds.body_targets.size(); ++b) {
      if (!std::isfinite(holds.body_targets[b])) continue;
      kinds_.push_back({Kind::Body, static_cast<int>(b)});
      targets_.push_back(holds.body_targets[b]);
    }
    for (int c = 0; c < cables_.count(); ++c) {
      kinds_.push_back({Kind::Cable, c});
      targets_.push_back(model.cables[c].length);
    }
    const int k = size();
    values_.resize(k);
    grads_.resize(n3_, k);
    projected_.resize(n3_, k);
  }

  int size() const { return static_cast<int>(kinds_.size()); }
  double target(int k) const { return targets_[k]; }
  double value(int k) const { return values_[k]; }
  const Eigen::MatrixXd& gradients() const { return grads_; }

  // Values and gradients at x; `volume`/`volume_grad` when the caller has them for this x.
  void evaluate(const Eigen::VectorXd& x, const double* volume = nullptr,
                const Eigen::VectorXd* volume_grad = nullptr) {
    if (size() == 0) return;
    if (at_.size() == x.size() && at_ == x) return;
    if (bodies_.count() > 0) bodies_.evaluate(x, body_values_, &body_grads_);
    if (cables_.count() > 0) cables_.evaluate(x, cable_values_, &cable_grads_);
    if (pieces_) pieces_->evaluate(x, piece_values_, &piece_grads_);
    for (int k = 0; k < size(); ++k) {
      const Entry& e = kinds_[k];
      if (e.kind == Kind::Volume) {
        if (volume && volume_grad) {
          values_[k] = *volume;
          grads_.col(k) = *volume_grad;
        } else {
          scratch_.resize(n3_);
          values_[k] = volume_->evaluate(x, {nullptr, &scratch_, nullptr, false}).volume;
          grads_.col(k) = scratch_;
        }
      } else if (e.kind == Kind::Body) {
        values_[k] = body_values_[e.index];
        grads_.col(k) = body_grads_.col(e.index);
      } else if (e.kind == Kind::Piece) {
        values_[k] = piece_values_[e.index];
        grads_.col(k) = piece_grads_.col(e.index);
      } else {
        values_[k] = cable_values_[e.index];
        grads_.col(k) = cable_grads_.col(e.index);
      }
    }
    at_ = x;
  }

  // v -= P G (P G)^+ v over the constraint columns projected by `project` (linear, in place).
  template <class Project>
  void remove_span(const Eigen::VectorXd& x, Eigen::VectorXd& v, Project&& project) {
    if (size() == 0) return;
    evaluate(x);
    project_columns(project);
    const Eigen::MatrixXd m = projected_.transpose() * projected_;
    const Eigen::VectorXd rhs = projected_.transpose() * v;
    const Eigen::VectorXd lambda = m.completeOrthogonalDecomposition().solve(rhs);
    v.noalias() -= projected_ * lambda;
  }

  // Newton steps x += P G (G^T P G)^-1 (target - c(x)), each followed by `to_constraints`
  // (the vertex projections); `refresh` updates the projections' frames at the new x.
  template <class Project, class Positions, class Refresh>
  bool restore(Eigen::VectorXd& x, Project&& project, Positions&& to_constraints,
               Refresh&& refresh) {
    if (size() == 0) return x.allFinite();
    for (int it = 0; it < 12; ++it) {
      at_.resize(0);
      evaluate(x);
      if (within(1e-14)) return x.allFinite();
      refresh(x);
      project_columns(project);
      const Eigen::MatrixXd m = grads_.transpose() * projected_;
      Eigen::VectorXd err(size());
      for (int k = 0; k < size(); ++k) err[k] = targets_[k] - values_[k];
      const Eigen::VectorXd step = m.fullPivLu().solve(err);
      if (!step.allFinite()) return false;
      x.noalias() += projected_ * step;
      to_constraints(x);
    }
    at_.resize(0);
    evaluate(x);
    return within(1e-11) && x.allFinite();
  }

 private:
  enum class Kind { Volume, Body, Cable, Piece };
  struct Entry {
    Kind kind;
    int index;
  };

  bool within(double rel) const {
    for (int k = 0; k < size(); ++k)
      if (!(std::abs(targets_[k] - values_[k]) <= rel * std::max(1.0, std::abs(targets_[k]))))
        return false;
    return true;
  }

  template <class Project>
  void project_columns(Project&& project) {
    for (int k = 0; k < size(); ++k) {
      scratch_ = grads_.col(k);
      project(scratch_);
      projected_.col(k) = scratch_;
    }
  }

  int n3_;
  std::optional<energy::Assembler> volume_;
  std::optional<energy::PieceVolumes> pieces_;
  energy::BodyVolumes bodies_;
  energy::CableLengths cables_;
  std::vector<Entry> kinds_;
  std::vector<double> targets_;
  Eigen::VectorXd values_, body_values_, cable_values_, piece_values_, scratch_, at_;
  Eigen::MatrixXd grads_, projected_, body_grads_, cable_grads_, piece_grads_;
};

// Per-vertex projections shared by the objectives: curves (with kinks), support surfaces, the
// strip phase's planes and lines, fixed vertices.
class VertexProjector {
 public:
  VertexProjector(const Model& model, std::vector<Move> moves, Eigen::VectorXd dirs = {})
      : model_(model), moves_(std::move(moves)), fixed_(model.mesh.x), dirs_(std::move(dirs)) {
    const int n3 = static_cast<int>(model.mesh.x.size());
    frames_.setZero(n3);
    forward_.setZero(n3);
    backward_.setZero(n3);
    kink_.assign(n3 / 3, 0);
  }

  const std::vector<Move>& moves() const { return moves_; }

  void refresh(const Eigen::VectorXd& x) {
    const int n = static_cast<int>(x.size() / 3);
    for (int v = 0; v < n; ++v) {
      const Vec3 p = x.segment<3>(3 * v);
      if (moves_[v] == Move::Curve) {
        const Curve& curve = model_.curves[model_.constraints[v].curve];
        frames_.segment<3>(3 * v) = curve.tangent_at(p);
        Vec3 fw, bw;
        kink_[v] = curve.kink_at(p, fw, bw) ? 1 : 0;
        if (kink_[v]) {
          forward_.segment<3>(3 * v) = fw;
          backward_.segment<3>(3 * v) = bw;
        }
      } else if (moves_[v] == Move::Surface) {
        frames_.segment<3>(3 * v) = model_.surfaces[model_.constraints[v].surface].normal_at(p);
      }
    }
  }

  // Gradients: a vertex on a polyline kink can move only along one of two rays, so its
  // projected gradient is that of the tangent cone (zero when both rays go uphill: a KKT
  // point), not of a tangent line; elsewhere on a curve it is the tangential part.
  enum class Mode { Linear, GradientCone, DirectionCone };

  void project(Eigen::VectorXd& g, Mode mode) const {
    const int n = static_cast<int>(g.size() / 3);
    for (int v = 0; v < n; ++v) {
      auto gv = g.segment<3>(3 * v);
      switch (moves_[v]) {
        case Move::Free:
          break;
        case Move::Fixed:
          gv.setZero();
          break;
        case Move::Surface: {
          const Vec3 nrm = frames_.segment<3>(3 * v);
          gv -= nrm.dot(gv) * nrm;
          break;
        }
        case Move::Plane: {
          const Vec3 d = dirs_.segment<3>(3 * v);
          gv -= d.dot(gv) * d;
          break;
        }
        case Move::Line: {
          const Vec3 d = dirs_.segment<3>(3 * v);
          gv = d.dot(gv) * d;
          break;
        }
        case Move::Curve: {
          const Vec3 gvec = gv;
          if (mode != Mode::Linear && kink_[v]) {
            const Vec3 fw = forward_.segment<3>(3 * v), bw = backward_.segment<3>(3 * v);
            // Rate of change along each ray: for a direction, how far it moves that way; for a
            // gradient, the slope (negative = downhill).
            const double a = gvec.dot(fw), b = gvec.dot(bw);
            if (mode == Mode::DirectionCone)
              gv = (a >= b ? std::max(a, 0.0) * fw : std::max(b, 0.0) * bw);
            else
              gv = (a <= b ? std::min(a, 0.0) * fw : std::min(b, 0.0) * bw);
          } else {
            const Vec3 tan = frames_.segment<3>(3 * v);
            gv = tan.dot(gvec) * tan;
          }
          break;
        }
      }
    }
  }

  void to_constraints(Eigen::VectorXd& x) const {
    const int n = static_cast<int>(x.size() / 3);
    for (int v = 0; v < n; ++v) {
      const VertexConstraint& c = model_.constraints[v];
      switch (moves_[v]) {
        case Move::Fixed:
          x.segment<3>(3 * v) = fixed_.segment<3>(3 * v);
          break;
        case Move::Curve:
          x.segment<3>(3 * v) = model_.curves[c.curve].closest_point(x.segment<3>(3 * v));
          break;
        case Move::Surface:
          x.segment<3>(3 * v) = model_.surfaces[c.surface].closest_point(x.segment<3>(3 * v));
          break;
        case Move::Line:
          if (c.kind == VertexKind::OnSurface)
            x.segment<3>(3 * v) = model_.surfaces[c.surface].closest_point(x.segment<3>(3 * v));
          break;
        default:
          break;
      }
    }
  }

 private:
  const Model& model_;
  std::vector<Move> moves_;
  Eigen::VectorXd fixed_, dirs_, frames_, forward_, backward_;
  std::vector<char> kink_;
};

// The projector's linear mode as a callable (for ConstraintSet).
struct LinearProjection {
  VertexProjector* projector;
  void operator()(Eigen::VectorXd& v) const {
    projector->project(v, VertexProjector::Mode::Linear);
  }
};

// How each vertex may move by its constraint alone.
std::vector<Move> constraint_moves(const Model& model) {
  std::vector<Move> moves(model.mesh.num_vertices(), Move::Free);
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    switch (model.constraints[v].kind) {
      case VertexKind::Pinned: moves[v] = Move::Fixed; break;
      case VertexKind::OnCurve: moves[v] = Move::Curve; break;
      case VertexKind::OnSurface: moves[v] = Move::Surface; break;
      default: break;
    }
  }
  return moves;
}

// Border neighbours of each Plateau-border vertex (through edges with three or more faces).
std::vector<std::vector<int>> border_neighbours(const Mesh& mesh) {
  const Topology topo = build_topology(mesh);
  std::vector<std::vector<int>> out(mesh.num_vertices());
  for (int e = 0; e < topo.num_edges(); ++e) {
    if (topo.edge_valence(e) <= 2) continue;
    out[topo.edges[e][0]].push_back(topo.edges[e][1]);
    out[topo.edges[e][1]].push_back(topo.edges[e][0]);
  }
  return out;
}

// How each vertex moves while the CVT-CMC energy relaxes: by its constraint, with a cluster's
// Plateau borders held (docs/METHOD.md section 7: the sheets relax with the borders fixed).
std::vector<Move> cvt_moves(const Model& model) {
  std::vector<Move> moves = constraint_moves(model);
  if (model.is_cluster()) {
    const std::vector<std::vector<int>> nb = border_neighbours(model.mesh);
    for (int v = 0; v < model.mesh.num_vertices(); ++v)
      if (!nb[v].empty()) moves[v] = Move::Fixed;
  }
  return moves;
}

// What both objectives share: the vertex projections, the scalar constraints (projected out of
// gradients and directions, restored by Newton after each step) and the step cap.
class ConstrainedProblem : public optim::ProjectedProblem {
 public:
  void project_gradient(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    projector_.refresh(x);
    projector_.project(g, gradient_mode_);
    constraints_.remove_span(x, g, linear());
  }

  void project_direction(const Eigen::VectorXd& x, Eigen::VectorXd& d) override {
    projector_.refresh(x);
    projector_.project(d, direction_mode_);
    constraints_.remove_span(x, d, linear());
  }

  bool retract(Eigen::VectorXd& x) override {
    projector_.to_constraints(x);
    const auto to_constraints = [this](Eigen::VectorXd& y) { projector_.to_constraints(y); };
    const auto refresh = [this](const Eigen::VectorXd& y) { projector_.refresh(y); };
    if (metric_ && metric_->ok()) {
      // Newton steps in the Laplacian metric: a volume change moves the surface along
      // P^-1 grad Vol, a smooth bump that vanishes at held boundaries (a cap's shape), instead
      // of shoving every vertex along its own normal.
      const auto metric_projection = [this](Eigen::VectorXd& v) { solve_in_metric(v); };
      return constraints_.restore(x, metric_projection, to_constraints, refresh);
    }
    return constraints_.restore(x, linear(), to_constraints, refresh);
  }

  bool precondition(const Eigen::VectorXd& x, Eigen::VectorXd& v) override {
    if (!metric_ || !metric_->ok()) return false;
    projector_.refresh(x);
    solve_in_metric(v);
    constraints_.remove_span(x, v, linear());
    return true;
  }

  double metric_norm2(const Eigen::Ref<const Eigen::VectorXd>& s) override {
    return metric_ && metric_->ok() ? metric_->norm2(s) : s.squaredNorm();
  }

  /// Preconditions L-BFGS with the Laplacian metric of `model` (optim/preconditioner.hpp).
  void use_laplacian_metric(const Model& model) {
    std::vector<char> held(model.mesh.num_vertices(), 0);
    for (int v = 0; v < model.mesh.num_vertices(); ++v)
      held[v] = projector_.moves()[v] == Move::Fixed     ? 1
                : projector_.moves()[v] == Move::Free    ? 0
                // A film's contact line: its natural condition. A cluster's vertices on a
                // support (border ends among them) stay decoupled.
                : projector_.moves()[v] == Move::Surface && !model.is_cluster() ? 3
                                                                                : 2;
    metric_.emplace(model.mesh, model.mesh.x, held);
  }

  double max_step(const Eigen::VectorXd& d) override {
    double dmax = 0.0;
    for (Eigen::Index i = 0; i < d.size(); i += 3) dmax = std::max(dmax, d.segment<3>(i).norm());
    return dmax > 0.0 ? step_cap_ / dmax : 1.0;
  }

 protected:
  // Projections use the tangent cones of polyline kinks (Curve moves) when `cones`.
  ConstrainedProblem(const Model& model, std::vector<Move> moves, Eigen::VectorXd dirs,
                     const Holds& holds, double step_cap, bool cones)
      : projector_(model, std::move(moves), std::move(dirs)),
        constraints_(model, holds),
        step_cap_(step_cap),
        gradient_mode_(cones ? VertexProjector::Mode::GradientCone : VertexProjector::Mode::Linear),
        direction_mode_(cones ? VertexProjector::Mode::DirectionCone : VertexProjector::Mode::Linear) {}

  LinearProjection linear() { return {&projector_}; }

  // v <- P^-1 v restricted to the vertices' allowed motions (the projector's frames at the
  // current x must be fresh).
  void solve_in_metric(Eigen::VectorXd& v) {
    metric_->solve(v);
    projector_.project(v, VertexProjector::Mode::Linear);
  }

  VertexProjector projector_;
  ConstraintSet constraints_;
  std::optional<optim::LaplacianMetric> metric_;

 private:
  double step_cap_;
  VertexProjector::Mode gradient_mode_, direction_mode_;
};

// The CVT-CMC objective on one connectivity, with boundary and volume constraints as projections.
class CmcObjective final : public ConstrainedProblem {
 public:
  /// slide_weight < 0: derive the boundary term's weight from this mesh; a run passes the weight
  /// of its first round on until the connectivity changes, so that a fresh objective on the same
  /// state (the final metrics) measures the same energy.
  CmcObjective(const Model& model, EnergyForm form, const Holds& holds, double t,
               double slide_weight = -1.0)
      : ConstrainedProblem(model, cvt_moves(model), {}, holds, 0.25 * mean_edge_length(model.mesh),
                           true),
        model_(model),
        assembler_(model),
        form_(form),
        holds_(holds),
        t_(t),
        bodies_(model) {
    const int n3 = static_cast<int>(model.mesh.x.size());
    // Boundary edges whose two ends slide: they carry the 1D centroidal term (see evaluate()).
    const Topology topo = build_topology(model.mesh);
    double boundary_length = 0.0;
    // Edges to a pinned vertex (a frame's corner, a cable's end) count too, so the sliding
    // vertex next to it keeps its spacing instead of drifting off and leaving a long edge.
    const auto slides = [&](int v) { return model.constraints[v].kind == VertexKind::OnCurve; };
    const auto held = [&](int v) { return model.constraints[v].kind == VertexKind::Pinned; };
    // Contact lines of a single film: their edges, per boundary loop (see evaluate()).
    const auto on_support = [&](int a, int b) {
      const VertexConstraint& ca = model.constraints[a];
      const VertexConstraint& cb = model.constraints[b];
      return ca.kind == VertexKind::OnSurface && cb.kind == VertexKind::OnSurface &&
             ca.surface == cb.surface;
    };
    std::map<int, int> contact_loop_of;
    int spaced_edges = 0;
    for (const BoundaryHalfedge& h : topo.boundary) {
      if ((slides(h.from) && (slides(h.to) || held(h.to))) || (held(h.from) && slides(h.to))) {
        sliding_edges_.push_back({h.from, h.to});
      } else if (!model.is_cluster() && on_support(h.from, h.to)) {
        const auto [it, fresh] =
            contact_loop_of.emplace(h.loop, static_cast<int>(contact_loops_.size()));
        if (fresh) contact_loops_.emplace_back();
        contact_loops_[it->second].push_back({h.from, h.to});
      } else {
        continue;
      }
      boundary_length += (model.mesh.point(h.from) - model.mesh.point(h.to)).norm();
      ++spaced_edges;
    }
    if (slide_weight >= 0.0) {
      slide_weight_ = slide_weight;
    } else if (spaced_edges > 0) {
      // Scale so that a boundary vertex's 1D cell energy is comparable with a 2D cell's
      // N sigma m^2 ~ 0.12 N h^4: w h^3 / 12 ~ N h^4, i.e. w ~ N h (see evaluate()).
      const double h = boundary_length / static_cast<double>(spaced_edges);
      slide_weight_ = kSlideWeight * model.mesh.num_vertices() * h;
    }
    for (double tb : holds_.body_t)
      if (tb != 0.0) pressure_bodies_ = true;
    // 1 / (2 N m_i h_i) per vertex, m_i the barycentric cell area and h_i = sqrt(2 m_i / sqrt 3)
    // the edge length of an equilateral mesh with that cell: an interior vertex's ECVT gradient
    // is 2 N m_i (x_i - c_i) (the edge terms of docs/METHOD.md section 2 cancel), so |g_i| times this is its
    // distance from the centroid in local edge lengths.
    {
      const int n = model.mesh.num_vertices();
      std::vector<double> mass(n, 0.0);
      for (const Face& f : model.mesh.faces) {
        const double a = 0.5 * (model.mesh.point(f[1]) - model.mesh.point(f[0]))
                                   .cross(model.mesh.point(f[2]) - model.mesh.point(f[0]))
                                   .norm();
        for (int k = 0; k < 3; ++k) mass[f[k]] += a / 3.0;
      }
      // A cell far below the mean (a sliver next to a pinned corner or a cut) is measured as
      // a quarter of the mean cell: its gradient is tiny, but divided by its own mass it would
      // hold the whole run to a vertex that the triangles around it cannot move.
      double mean = 0.0;
      for (double m : mass) mean += m;
      mean /= std::max(1, n);
      cell_scale_.resize(n);
      for (int v = 0; v < n; ++v) {
        const double m = std::max(mass[v], 0.25 * mean);
        const double h = std::sqrt(2.0 * m / std::sqrt(3.0));
        cell_scale_[v] = m > 0.0 ? 1.0 / (2.0 * n * m * h) : 0.0;
      }
    }
    g_ecvt_.resize(n3);
    g_vol_.resize(n3);
  }

  double evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    values_ = assembler_.evaluate(x, {&g_ecvt_, &g_vol_, nullptr});
    // Sliding boundary vertices: F_ECVT alone lets them bunch up (a less even inscribed polygon
    // spans less area), leaving slivers along the boundary. The 1D centroidal energy of the
    // boundary polygon, w sum_e L_e^3 / 12, is minimal at even spacing along the curve; after
    // projection it acts only along the curve, and it is absent for pinned boundaries.
    double fe = values_.ecvt;
    for (const auto& [a, b] : sliding_edges_) {
      const Vec3 d = x.segment<3>(3 * a) - x.segment<3>(3 * b);
      const double len = d.norm();
      fe += slide_weight_ * len * len * len / 12.0;
      const Vec3 gd = (slide_weight_ * len / 4.0) * d;  // d(L^3/12)/da = L (a - b) / 4
      g_ecvt_.segment<3>(3 * a) += gd;
      g_ecvt_.segment<3>(3 * b) -= gd;
    }
    // Contact lines: their vertices move on the support, so w sum L^3 / 12 would pull the line
    // inward like a line tension and bias the contact angle. Per loop of n edges of total length
    // S, w (sum_e L_e^3 - S^3 / n^2) / 12 is >= 0 (power means), zero exactly at even spacing
    // whatever the line's shape and length, so it evens out the spacing and leaves the shape
    // to the film: gradient d/da = (w / 4)(L_e - S^2 / (n^2 L_e))(a - b). Without it a contact
    // line keeps whatever spacing the density steps leave (an edge of 1.5 spacings after a
    // collapse, apex angles near 130 deg and base angles of 24 deg under it).
    for (const auto& loop : contact_loops_)
      fe += energy::contact_spacing_energy(x, loop, kContactSpacingShare * slide_weight_, &g_ecvt_);
    fe_total_ = fe;
    double f;
    if (form_ == EnergyForm::Ecvt) {
      f = fe;
      g = g_ecvt_;
      scale_ = fe;
    } else {
      const double r = std::sqrt(std::max(fe, 0.0));
      f = r;
      g = g_ecvt_ / (2.0 * r);
      scale_ = r / 2.0;
    }
    if (model_.is_cluster()) {
      // The single cone-closed volume means nothing for a cluster: report the bodies' total, and
      // pressure-controlled bodies add -3 t_b Vol_b.
      bodies_.evaluate(x, body_values_, pressure_bodies_ ? &body_grads_ : nullptr);
      values_.volume = body_values_.sum();
      if (pressure_bodies_) {
        for (int b = 0; b < bodies_.count(); ++b) {
          const double tb = holds_.body_t[b];
          if (tb == 0.0) continue;
          f -= 3.0 * tb * body_values_[b];
          g.noalias() -= (3.0 * tb) * body_grads_.col(b);
        }
      }
    } else if (!holds_.volume) {
      f -= t_ * 3.0 * values_.volume;
      g.noalias() -= (3.0 * t_) * g_vol_;
    }
    constraints_.evaluate(x, &values_.volume, &g_vol_);
    return f;
  }

  // Scaled max per-vertex gradient: dimensionless, the same at any size of the problem.
  double scaled_gradient(const Eigen::VectorXd& g) const {
    double gmax = 0.0;
    for (Eigen::Index i = 0; i < g.size(); i += 3) gmax = std::max(gmax, g.segment<3>(i).norm());
    return scale_ > 0.0 ? gmax * std::sqrt(values_.area) / scale_ : gmax;
  }

  // The factor from the optimised objective's gradient to F_ECVT's: g is d(sqrt F)/dx =
  // dF/dx / (2 sqrt F) in the sqrt form.
  double to_ecvt_units() const {
    return form_ == EnergyForm::Ecvt ? 1.0 : 2.0 * std::sqrt(std::max(fe_total_, 0.0));
  }

  // max_i |x_i - c_i| / h_i estimated from the projected gradient g of the last evaluate().
  double centroid_residual(const Eigen::VectorXd& g) const {
    const double to_ecvt = to_ecvt_units();
    double r = 0.0;
    for (Eigen::Index v = 0; v < static_cast<Eigen::Index>(cell_scale_.size()); ++v)
      r = std::max(r, g.segment<3>(3 * v).norm() * cell_scale_[v]);
    return r * to_ecvt;
  }

  // max over free vertices of |dH_i| sqrt(A): with F_ECVT ~ sigma A^2, dF_ECVT = (2F/A) dA, and
  // dA/dx_i . n_i = 2 H_i m_i, so the normal part of g_i is (4F/A) dH_i m_i; m_i n_i is
  // dVol/dx_i (docs/METHOD.md section 3), so dH_i = A (g_i . v_i) / (4 F |v_i|^2) with v_i = dVol/dx_i.
  double normal_residual(const Eigen::VectorXd& g) const {
    const double to_ecvt = to_ecvt_units();
    const double a = values_.area, f = values_.ecvt;
    if (!(a > 0.0 && f > 0.0)) return 0.0;
    const std::vector<Move>& moves = projector_.moves();
    double r = 0.0;
    for (std::size_t v = 0; v < moves.size(); ++v) {
      if (moves[v] != Move::Free) continue;
      const Vec3 vi = g_vol_.segment<3>(3 * v);
      const double vv = vi.squaredNorm();
      if (vv > 0.0) r = std::max(r, std::abs(g.segment<3>(3 * v).dot(vi)) / vv);
    }
    return r * to_ecvt * a * std::sqrt(a) / (4.0 * f);
  }

  // t for which the current state is stationary in the least-squares sense (docs/METHOD.md section 5, with
  // our sign): <P dF, P dF_Vol> / |P dF_Vol|^2, P the boundary projection.
  double stationary_t(const Eigen::VectorXd& x) {
    Eigen::VectorXd g(x.size());
    evaluate(x, g);
    return stationary_t_last(x);
  }

  // The same from the gradients of the last evaluate(), which must have been at x.
  double stationary_t_last(const Eigen::VectorXd& x) {
    if (model_.is_cluster()) return 0.0;
    projector_.refresh(x);
    ge_ = form_ == EnergyForm::Ecvt ? g_ecvt_
                                    : Eigen::VectorXd(g_ecvt_ / (2.0 * std::sqrt(fe_total_)));
    gv_ = 3.0 * g_vol_;
    projector_.project(ge_, VertexProjector::Mode::Linear);
    projector_.project(gv_, VertexProjector::Mode::Linear);
    const double vv = gv_.squaredNorm();
    return vv > 0.0 ? ge_.dot(gv_) / vv : 0.0;
  }

  const energy::EnergyValues& values() const { return values_; }
  void set_t(double t) { t_ = t; }
  double slide_weight() const { return slide_weight_; }

 private:
  const Model& model_;
  energy::Assembler assembler_;
  EnergyForm form_;
  Holds holds_;
  double t_;
  energy::BodyVolumes bodies_;
  bool pressure_bodies_ = false;
  Eigen::VectorXd g_ecvt_, g_vol_, ge_, gv_, body_values_;
  Eigen::MatrixXd body_grads_;
  energy::EnergyValues values_;
  double scale_ = 1.0;
  std::vector<std::array<int, 2>> sliding_edges_;
  double slide_weight_ = 0.0;
  std::vector<std::vector<std::array<int, 2>>> contact_loops_;
  double fe_total_ = 0.0;  // F_ECVT plus the boundary term at the last evaluate()
  std::vector<double> cell_scale_;
};


// Least-squares multipliers of the area gradient against the constraint gradients, all
// projected onto the vertices' allowed motions (borders free): grad A = p grad Vol for one
// body, sum_b p_b grad Vol_b for a cluster, and - T_c grad L_c for each cable (T its tension
// per unit surface tension). Measured on the surface itself, without the CVT term.
struct Multipliers {
  double pressure = 0.0;
  std::vector<double> body_pressures;
  std::vector<double> cable_tensions;
};

Multipliers measure_multipliers(const Model& model) {
  const Eigen::VectorXd& x = model.mesh.x;
  const int n3 = static_cast<int>(x.size());
  energy::Assembler assembler(model);
  Eigen::VectorXd ga(n3), gv(n3);
  assembler.evaluate(x, {nullptr, &gv, &ga, false});
  VertexProjector projector(model, constraint_moves(model));
  projector.refresh(x);
  const auto project = [&](Eigen::VectorXd& v) { projector.project(v, VertexProjector::Mode::Linear); };
  energy::BodyVolumes bodies(model);
  energy::CableLengths cables(model);
  const int nb = model.is_cluster() ? bodies.count() : 1;
  Eigen::MatrixXd cols(n3, nb + cables.count());
  Eigen::VectorXd values;
  if (model.is_cluster()) {
    Eigen::MatrixXd g;
    bodies.evaluate(x, values, &g);
    cols.leftCols(nb) = g;
  } else {
    cols.col(0) = gv;
  }
  if (cables.count() > 0) {
    Eigen::MatrixXd g;
    cables.evaluate(x, values, &g);
    cols.rightCols(cables.count()) = g;
  }
  Eigen::VectorXd col(n3);
  for (int k = 0; k < cols.cols(); ++k) {
    col = cols.col(k);
    project(col);
    cols.col(k) = col;
  }
  project(ga);
  const Eigen::VectorXd lambda = cols.completeOrthogonalDecomposition().solve(ga);
  Multipliers m;
  if (model.is_cluster())
    m.body_pressures.assign(lambda.data(), lambda.data() + nb);
  else
    m.pressure = lambda[0];
  for (int c = 0; c < cables.count(); ++c) m.cable_tensions.push_back(-lambda[nb + c]);
  return m;
}

// The border phase of a cluster (docs/METHOD.md section 7): area minimisation with the bodies' volumes held, in
// which the Plateau borders move and the sheets follow only along their normals. A border vertex
// moves in the plane normal to its border (moving along the border only redistributes the
// vertices); junctions of several borders move freely, and a border's foot on the support along
// the support (redistribute_borders then evens the spacing along each border). Pressure-controlled
// bodies: A - sum_b p_b Vol_b.
class StripObjective final : public ConstrainedProblem {
 public:
  StripObjective(const Model& model, const Holds& holds, std::vector<Move> moves, Eigen::VectorXd dirs)
      : ConstrainedProblem(model, std::move(moves), std::move(dirs), holds,
                           0.1 * mean_edge_length(model.mesh), false),
        assembler_(model),
        bodies_(model) {
    for (const BodyControl& b : model.bodies)
      pressures_.push_back(b.kind == BodyControl::Kind::Pressure ? b.value : 0.0);
    g_area_.resize(model.mesh.x.size());
  }

  double evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    const energy::EnergyValues v = assembler_.evaluate(x, {nullptr, nullptr, &g_area_, false});
    area_ = v.area;
    double f = v.area;
    g = g_area_;
    bool any = false;
    for (double p : pressures_) any = any || p != 0.0;
    if (any) {
      bodies_.evaluate(x, body_values_, &body_grads_);
      for (int b = 0; b < bodies_.count(); ++b) {
        if (pressures_[b] == 0.0) continue;
        f -= pressures_[b] * body_values_[b];
        g.noalias() -= pressures_[b] * body_grads_.col(b);
      }
    }
    return f;
  }

  // max per-vertex projected gradient over the surface tension scale sqrt(A): dimensionless.
  double scaled_gradient(const Eigen::VectorXd& g) const {
    double gmax = 0.0;
    for (Eigen::Index i = 0; i < g.size(); i += 3) gmax = std::max(gmax, g.segment<3>(i).norm());
    return area_ > 0.0 ? gmax / std::sqrt(area_) : gmax;
  }

 private:
  energy::Assembler assembler_;
  energy::BodyVolumes bodies_;
  std::vector<double> pressures_;
  double area_ = 0.0;
  Eigen::VectorXd g_area_, body_values_;
  Eigen::MatrixXd body_grads_;
};

struct StripReport {
  int iterations = 0;
  double max_move = 0.0;  ///< largest vertex displacement
  double decrease = 0.0;  ///< of the objective (the area, less pressure terms), relative
  double scaled_gradient = 0.0;  ///< max |g_i| / sqrt(A) at the last convergence test
  bool converged = false;
};

StripReport relax_borders(Model& model, const Holds& holds, double tolerance, int max_iterations,
                          bool sheets_follow) {
  StripReport report;
  const int n = model.mesh.num_vertices();
  const std::vector<std::vector<int>> nb = border_neighbours(model.mesh);
  std::vector<Move> moves(n, Move::Fixed);
  Eigen::VectorXd dirs = Eigen::VectorXd::Zero(3 * n);
  bool any = false;
  for (int v = 0; v < n; ++v) {
    const VertexConstraint& c = model.constraints[v];
    if (nb[v].empty() || c.kind == VertexKind::Pinned || c.kind == VertexKind::OnCurve) continue;
    const bool on_support = c.kind == VertexKind::OnSurface;
    Vec3 t;
    if (nb[v].size() == 2) {
      t = model.mesh.point(nb[v][1]) - model.mesh.point(nb[v][0]);
    } else {
      // A junction (several borders meeting, or a border's foot on the support) is a point of
      // the cluster's own: it moves freely (on the support), as the area pulls it. Held fixed,
      // the borders' first vertices crowd into it while the rest of the border travels (three
      // bubbles on a table: the top junction rises from z = 0.53 to 0.76 and its neighbours
      // collapsed onto it, 0-degree triangles).
      if (on_support || c.kind == VertexKind::Free) {
        moves[v] = on_support ? Move::Surface : Move::Free;
        any = true;
      }
      continue;
    }
    if (!(t.norm() > 0.0)) continue;
    t.normalize();
    if (on_support) {
      const Vec3 line = model.surfaces[c.surface].normal_at(model.mesh.point(v)).cross(t);
      if (!(line.norm() > 1e-9)) continue;
      moves[v] = Move::Line;
      dirs.segment<3>(3 * v) = line.normalized();
    } else {
      moves[v] = Move::Plane;
      dirs.segment<3>(3 * v) = t;
    }
    any = true;
  }
  if (!any) {
    report.converged = true;
    return report;
  }
  // sheets_follow: the sheets' free vertices follow along their fixed normals (the polish's
  // motion, docs/METHOD.md section 6), so the tangential CVT distribution stays. With the interior fixed, as
  // docs/METHOD.md section 7 has it, each strip can only tilt its first row of triangles, and a border that
  // must travel far (a double bubble started from barely touching spheres) crawls a fraction of
  // an edge per round (measured: the wall's radius stuck at 0.47 of 0.57 after 200 rounds).
  // But the area minimum of the sheets is not the ECVT optimum (docs/METHOD.md section 6), so following
  // sheets and CVT rounds pull the sheets back and forth by that bias (4.7e-5 of the area per
  // round on a 1500-vertex double bubble) and never settle: the solver lets the sheets follow
  // only while the border is far off, then moves the borders alone.
  const Topology topo = build_topology(model.mesh);
  // Contact-line vertices of the sheets (not feet of borders) follow too, along the support
  // across their contact line: the contact angle is then part of the balance, as in the film
  // polish (the CVT rounds leave it to the ECVT's natural condition, 86-91 degrees on three
  // bubbles on a table).
  if (sheets_follow && !model.surfaces.empty()) {
    std::vector<std::vector<int>> along(n);
    for (const BoundaryHalfedge& h : topo.boundary) {
      along[h.from].push_back(h.to);
      along[h.to].push_back(h.from);
    }
    for (int v = 0; v < n; ++v) {
      const VertexConstraint& c = model.constraints[v];
      if (moves[v] != Move::Fixed || !nb[v].empty() || c.kind != VertexKind::OnSurface ||
          along[v].size() != 2)
        continue;
      const Vec3 p = model.mesh.point(v);
      Vec3 t = model.mesh.point(along[v][1]) - model.mesh.point(along[v][0]);
      const Vec3 ns = model.surfaces[c.surface].normal_at(p);
      const Vec3 line = ns.cross(t);
      if (!(line.norm() > 1e-12)) continue;
      moves[v] = Move::Line;
      dirs.segment<3>(3 * v) = line.normalized();
    }
  }
  for (int v = 0; v < n && sheets_follow; ++v) {
    if (moves[v] != Move::Fixed || !nb[v].empty() || model.constraints[v].kind != VertexKind::Free)
      continue;
    Vec3 normal = Vec3::Zero();
    for (int k = topo.vertex_face_offsets[v]; k < topo.vertex_face_offsets[v + 1]; ++k) {
      const Face& t = model.mesh.faces[topo.vertex_face_list[k][0]];
      const Vec3 a = model.mesh.point(t[0]);
      normal += (model.mesh.point(t[1]) - a).cross(model.mesh.point(t[2]) - a);
    }
    if (!(normal.norm() > 0.0)) continue;
    moves[v] = Move::Line;
    dirs.segment<3>(3 * v) = normal.normalized();
  }
  StripObjective objective(model, holds, moves, dirs);
  optim::LbfgsOptions lo;
  lo.max_iterations = max_iterations;
  optim::Lbfgs lbfgs(lo);
  Eigen::VectorXd x = model.mesh.x;
  Eigen::VectorXd g0(x.size());
  const double f0 = objective.evaluate(x, g0);
  optim::LbfgsCallbacks cb;
  cb.converged = [&](const Eigen::VectorXd&, double, const Eigen::VectorXd& g) {
    report.scaled_gradient = objective.scaled_gradient(g);
    return report.scaled_gradient <= tolerance;
  };
  const optim::LbfgsResult r = lbfgs.minimize(objective, x, cb);
  if (std::isfinite(r.value) && std::abs(f0) > 0.0) report.decrease = (f0 - r.value) / std::abs(f0);
  if (!x.allFinite()) return report;
  for (int v = 0; v < n; ++v)
    report.max_move = std::max(report.max_move, (x.segment<3>(3 * v) - model.mesh.x.segment<3>(3 * v)).norm());
  model.mesh.x = x;
  report.iterations = r.iterations;
  report.converged = r.status == optim::LbfgsStatus::Converged;
  return report;
}

// Even spacing along the Plateau borders: the border phase moves border vertices only across
// their border and the CVT rounds hold them, so nothing else keeps them apart; a border that
// travels (a junction rising, a wall widening) drags its vertices unevenly. Each chain of border
// vertices between two junctions (or feet on the support; a closed border is one chain) is
// re-sampled at equal arc length on the centripetal Catmull-Rom spline through its vertices (it
// passes through them, so a chain already even does not move, and the curve's shape changes by
// O(h^4)). Returns the largest displacement.
double redistribute_borders(Model& model) {
  Mesh& mesh = model.mesh;
  const int n = mesh.num_vertices();
  const std::vector<std::vector<int>> nb = border_neighbours(mesh);
  std::vector<char> done(n, 0);
  double max_move = 0.0;
  const auto respace = [&](std::vector<int> chain, bool closed) {
    const int m = static_cast<int>(chain.size());
    if (m < (closed ? 4 : 3)) return;
    std::vector<Vec3> p(m);
    for (int i = 0; i < m; ++i) p[i] = mesh.point(chain[i]);
    const int segments = closed ? m : m - 1;
    std::vector<double> s(segments + 1, 0.0);  // cumulative chord length
    for (int i = 0; i < segments; ++i) s[i + 1] = s[i] + (p[(i + 1) % m] - p[i]).norm();
    const double total = s[segments];
    if (!(total > 0.0)) return;
    // Only a chain gone uneven is re-sampled: re-sampling an even one moves it by the spline's
    // own error each round, which the border phase then undoes, and the two never settle.
    double worst = 0.0;
    for (int i = 0; i < segments; ++i)
      worst = std::max(worst, std::abs((s[i + 1] - s[i]) * segments / total - 1.0));
    if (worst < kBorderSpacingSlack) return;
    const auto at = [&](int i) -> Vec3 {  // the chain's points, extended past open ends
      if (closed) return p[((i % m) + m) % m];
      if (i < 0) return 2.0 * p[0] - p[1];
      if (i > m - 1) return 2.0 * p[m - 1] - p[m - 2];
      return p[i];
    };
    // Centripetal Catmull-Rom on segment i (from at(i) to at(i+1)) at u in [0, 1].
    const auto spline = [&](int i, double u) -> Vec3 {
      const Vec3 p0 = at(i - 1), p1 = at(i), p2 = at(i + 1), p3 = at(i + 2);
      const double t0 = 0.0, t1 = t0 + std::sqrt(std::max((p1 - p0).norm(), 1e-300));
      const double t2 = t1 + std::sqrt(std::max((p2 - p1).norm(), 1e-300));
      const double t3 = t2 + std::sqrt(std::max((p3 - p2).norm(), 1e-300));
      const double t = t1 + u * (t2 - t1);
      const Vec3 a1 = ((t1 - t) * p0 + (t - t0) * p1) / (t1 - t0);
      const Vec3 a2 = ((t2 - t) * p1 + (t - t1) * p2) / (t2 - t1);
      const Vec3 a3 = ((t3 - t) * p2 + (t - t2) * p3) / (t3 - t2);
      const Vec3 b1 = ((t2 - t) * a1 + (t - t0) * a2) / (t2 - t0);
      const Vec3 b2 = ((t3 - t) * a2 + (t - t1) * a3) / (t3 - t1);
      return ((t2 - t) * b1 + (t - t1) * b2) / (t2 - t1);
    };
    std::vector<Vec3> out(m);
    int seg = 0;
    for (int k = 0; k < m; ++k) {
      out[k] = p[k];
      if (!closed && (k == 0 || k == m - 1)) continue;
      const double target = total * static_cast<double>(k) / segments;
      while (seg + 1 < segments && s[seg + 1] < target) ++seg;
      const double len = s[seg + 1] - s[seg];
      const double u = len > 0.0 ? std::clamp((target - s[seg]) / len, 0.0, 1.0) : 0.0;
      out[k] = spline(seg, u);
    }
    for (int k = 0; k < m; ++k) {
      if (!out[k].allFinite()) return;
    }
    for (int k = 0; k < m; ++k) {
      max_move = std::max(max_move, (out[k] - p[k]).norm());
      mesh.x.segment<3>(3 * chain[k]) = out[k];
    }
  };
  const auto is_chain = [&](int v) {
    return nb[v].size() == 2 && model.constraints[v].kind == VertexKind::Free;
  };
  // Open chains from each end (a junction, a foot or a constrained vertex).
  for (int v = 0; v < n; ++v) {
    if (nb[v].empty() || is_chain(v)) continue;
    for (int first : nb[v]) {
      if (!is_chain(first) || done[first]) continue;
      std::vector<int> chain{v};
      int prev = v, cur = first;
      while (is_chain(cur) && !done[cur]) {
        done[cur] = 1;
        chain.push_back(cur);
        const int next = nb[cur][0] == prev ? nb[cur][1] : nb[cur][0];
        prev = cur;
        cur = next;
      }
      if (is_chain(cur)) continue;  // ran into a chain already done (cannot happen)
      chain.push_back(cur);
      respace(std::move(chain), false);
    }
  }
  // Closed borders (every vertex a chain vertex: a double bubble's ring).
  for (int v = 0; v < n; ++v) {
    if (!is_chain(v) || done[v]) continue;
    std::vector<int> chain;
    int prev = nb[v][0], cur = v;
    while (!done[cur] && is_chain(cur)) {
      done[cur] = 1;
      chain.push_back(cur);
      const int next = nb[cur][0] == prev ? nb[cur][1] : nb[cur][0];
      prev = cur;
      cur = next;
    }
    if (cur == v) respace(std::move(chain), true);
  }
  return max_move;
}

// The film's unit tangent at vertex v leaving v into the film, in the plane normal to `line`
// (the boundary or border direction at v), from a quadratic fit of `points` (nearby film
// vertices): in the frame of the mean chord direction u0 the film is the graph
// r = a s + b c + q_ss s^2 + q_sc s c + q_cc c^2 over (s along u0, c along the line), and the
// tangent is u0 turned by atan(a). Second order in the spacing; the chord alone is first order.
Vec3 film_tangent(const Vec3& v, const Vec3& line, const std::vector<Vec3>& points) {
  Vec3 chord = Vec3::Zero();
  for (const Vec3& p : points) {
    Vec3 d = p - v;
    d -= d.dot(line) * line;
    if (d.norm() > 0.0) chord += d.normalized();
  }
  if (!(chord.norm() > 0.0)) return chord;
  const Vec3 u = chord.normalized();
  const Vec3 w = line.cross(u);
  if (points.size() < 6) return u;
  Eigen::MatrixXd a(points.size(), 5);
  Eigen::VectorXd r(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Vec3 d = points[i] - v;
    const double s = d.dot(u), c = d.dot(line);
    a.row(i) << s, c, s * s, s * c, c * c;
    r[i] = d.dot(w);
  }
  const Eigen::VectorXd coef = a.colPivHouseholderQr().solve(r);
  if (!coef.allFinite()) return u;
  return (u + coef[0] * w).normalized();
}

// Film vertices within two rings of v among the faces `allowed` accepts (one sheet, or the whole
// film), v excluded.
template <class Allowed>
std::vector<Vec3> nearby_points(const Mesh& mesh, const Topology& topo, int v, Allowed&& allowed) {
  std::vector<int> ring{v}, seen{v};
  for (int depth = 0; depth < 2; ++depth) {
    std::vector<int> next;
    for (int u : ring)
      for (int k = topo.vertex_face_offsets[u]; k < topo.vertex_face_offsets[u + 1]; ++k) {
        const int f = topo.vertex_face_list[k][0];
        if (!allowed(f)) continue;
        for (int w : mesh.faces[f])
          if (std::find(seen.begin(), seen.end(), w) == seen.end()) {
            seen.push_back(w);
            next.push_back(w);
          }
      }
    ring = std::move(next);
  }
  std::vector<Vec3> points;
  for (std::size_t i = 1; i < seen.size(); ++i) points.push_back(mesh.point(seen[i]));
  return points;
}

// The sheets of a cluster: faces connected through two-face edges, labelled 0 .. count - 1.
std::vector<int> sheet_labels(const Mesh& mesh, const Topology& topo, int& sheet_count) {
  std::vector<int> sheet(mesh.num_faces(), -1);
  int sheets = 0;
  for (int f0 = 0; f0 < mesh.num_faces(); ++f0) {
    if (sheet[f0] >= 0) continue;
    std::vector<int> stack{f0};
    sheet[f0] = sheets;
    while (!stack.empty()) {
      const int f = stack.back();
      stack.pop_back();
      for (int k = 0; k < 3; ++k) {
        const int a = mesh.faces[f][k], b = mesh.faces[f][(k + 1) % 3];
        for (int j = topo.vertex_face_offsets[a]; j < topo.vertex_face_offsets[a + 1]; ++j) {
          const int g = topo.vertex_face_list[j][0];
          if (sheet[g] >= 0) continue;
          const Face& tg = mesh.faces[g];
          if (std::find(tg.begin(), tg.end(), b) == tg.end()) continue;
          // Shared edge (a, b): cross it only when it has exactly two faces.
          int count = 0;
          for (int i = topo.vertex_face_offsets[a]; i < topo.vertex_face_offsets[a + 1]; ++i) {
            const Face& ti = mesh.faces[topo.vertex_face_list[i][0]];
            if (std::find(ti.begin(), ti.end(), b) != ti.end()) ++count;
          }
          if (count != 2) continue;
          sheet[g] = sheet[f];
          stack.push_back(g);
        }
      }
    }
    ++sheets;
  }
  sheet_count = sheets;
  return sheet;
}

// A cluster's contact angles at contact vertex v, one per sheet that meets the support there:
// each sheet's own fitted tangent across its own contact line (at a border's foot the contact
// lines of three sheets meet, and a fit over all of them measures none).
void cluster_contact_angles(const Model& model, const Topology& topo, const std::vector<int>& sheet,
                            int v, std::vector<double>& angles) {
  const Mesh& mesh = model.mesh;
  const Vec3 p = mesh.point(v);
  const Vec3 ns = model.surfaces[model.constraints[v].surface].normal_at(p);
  // The sheets at v with their contact edges: (sheet, the edge's other end).
  std::vector<std::pair<int, int>> ends;
  for (int k = topo.vertex_face_offsets[v]; k < topo.vertex_face_offsets[v + 1]; ++k) {
    const int f = topo.vertex_face_list[k][0];
    for (int w : mesh.faces[f]) {
      if (w == v || model.constraints[w].kind != VertexKind::OnSurface) continue;
      int count = 0;  // faces on edge (v, w)
      for (int j = topo.vertex_face_offsets[v]; j < topo.vertex_face_offsets[v + 1]; ++j) {
        const Face& g = mesh.faces[topo.vertex_face_list[j][0]];
        if (std::find(g.begin(), g.end(), w) != g.end()) ++count;
      }
      if (count == 1) ends.push_back({sheet[f], w});
    }
  }
  std::vector<int> seen;
  for (const auto& [s, w0] : ends) {
    if (std::find(seen.begin(), seen.end(), s) != seen.end()) continue;
    seen.push_back(s);
    std::vector<int> others;
    for (const auto& [s2, w] : ends)
      if (s2 == s) others.push_back(w);
    Vec3 t = others.size() >= 2 ? Vec3(mesh.point(others[1]) - mesh.point(others[0]))
                                : Vec3(mesh.point(others[0]) - p);
    t -= t.dot(ns) * ns;
    if (!(t.norm() > 0.0)) continue;
    t.normalize();
    const Vec3 tangent =
        film_tangent(p, t, nearby_points(mesh, topo, v, [&](int f) { return sheet[f] == s; }));
    if (!(tangent.norm() > 0.0)) continue;
    // Measured inside the body the sheet's faces enclose (opposite their normal): the bubble
    // for an outer sheet, the face's inside body for a wall (its other side sees 180 minus it).
    Vec3 nf = Vec3::Zero();
    for (int k = topo.vertex_face_offsets[v]; k < topo.vertex_face_offsets[v + 1]; ++k) {
      const int f = topo.vertex_face_list[k][0];
      if (sheet[f] != s) continue;
      const Face& g = mesh.faces[f];
      nf += (mesh.point(g[1]) - mesh.point(g[0])).cross(mesh.point(g[2]) - mesh.point(g[0]));
    }
    Vec3 m = ns.cross(t);
    if (m.dot(-nf) < 0.0) m = -m;
    angles.push_back(std::atan2(tangent.dot(ns), tangent.dot(m)) * 180.0 / kPi);
  }
}

// Contact angles per contact line (ContactResult): at each contact-line vertex, the angle
// inside the enclosed side (opposite the film's normal) between the support's tangent plane and
// the film's fitted tangent; 90 deg for a hemisphere on a plane. One entry per boundary loop of
// OnSurface vertices, in the order of their supports.
std::vector<ContactResult> measure_contacts(const Model& model) {
  std::vector<ContactResult> out;
  if (model.surfaces.empty()) return out;
  const Mesh& mesh = model.mesh;
  const Topology topo = build_topology(mesh);
  std::vector<std::array<int, 2>> along(mesh.num_vertices(), {-1, -1});  // boundary prev, next
  for (const BoundaryHalfedge& h : topo.boundary) {
    along[h.from][1] = h.to;
    along[h.to][0] = h.from;
  }
  // One contact line per boundary loop; a cluster's sheets meet its support in arcs joined at
  // the borders, one contact network per support, so there the loops of a support are merged.
  int num_sheets = 0;
  const std::vector<int> sheet =
      model.is_cluster() ? sheet_labels(mesh, topo, num_sheets) : std::vector<int>{};
  std::vector<std::vector<int>> lines;
  std::vector<int> line_of_surface(model.surfaces.size(), -1);
  for (const std::vector<int>& loop : topo.boundary_loops) {
    int surface = -1;
    for (int v : loop)
      if (model.constraints[v].kind == VertexKind::OnSurface) {
        surface = model.constraints[v].surface;
        break;
      }
    if (surface < 0) continue;
    if (!model.is_cluster()) {
      lines.push_back(loop);
      continue;
    }
    if (line_of_surface[surface] < 0) {
      line_of_surface[surface] = static_cast<int>(lines.size());
      lines.emplace_back();
    }
    std::vector<int>& line = lines[line_of_surface[surface]];
    line.insert(line.end(), loop.begin(), loop.end());
  }
  for (std::vector<int>& line : lines) {  // a border's foot may lie on two loops
    std::sort(line.begin(), line.end());
    line.erase(std::unique(line.begin(), line.end()), line.end());
  }
  for (const std::vector<int>& loop : lines) {
    int surface = -1;
    for (int v : loop)
      if (model.constraints[v].kind == VertexKind::OnSurface) {
        surface = model.constraints[v].surface;
        break;
      }
    std::vector<double> angles;
    Vec3 centroid = Vec3::Zero();
    int on = 0;
    for (int v : loop) {
      const VertexConstraint& c = model.constraints[v];
      if (c.kind != VertexKind::OnSurface) continue;
      centroid += mesh.point(v);
      ++on;
      if (model.is_cluster()) {
        cluster_contact_angles(model, topo, sheet, v, angles);
        continue;
      }
      if (along[v][0] < 0 || along[v][1] < 0) continue;
      const Vec3 p = mesh.point(v);
      const Vec3 ns = model.surfaces[c.surface].normal_at(p);
      Vec3 t = mesh.point(along[v][1]) - mesh.point(along[v][0]);
      t -= t.dot(ns) * ns;
      if (!(t.norm() > 0.0)) continue;
      t.normalize();
      Vec3 nf = Vec3::Zero();  // area-weighted film normal at v
      for (int k = topo.vertex_face_offsets[v]; k < topo.vertex_face_offsets[v + 1]; ++k) {
        const Face& f = mesh.faces[topo.vertex_face_list[k][0]];
        nf += (mesh.point(f[1]) - mesh.point(f[0])).cross(mesh.point(f[2]) - mesh.point(f[0]));
      }
      Vec3 m = ns.cross(t);
      if (m.dot(-nf) < 0.0) m = -m;  // toward the enclosed side
      const Vec3 tangent = film_tangent(p, t, nearby_points(mesh, topo, v, [](int) { return true; }));
      if (!(tangent.norm() > 0.0)) continue;
      angles.push_back(std::atan2(tangent.dot(ns), tangent.dot(m)) * 180.0 / kPi);
    }
    if (angles.empty()) continue;
    ContactResult r;
    r.surface = surface;
    r.count = static_cast<int>(angles.size());
    centroid /= static_cast<double>(on);
    double sum = 0.0, sq = 0.0, rsum = 0.0;
    for (int v : loop)
      if (model.constraints[v].kind == VertexKind::OnSurface) rsum += (mesh.point(v) - centroid).norm();
    r.radius = rsum / on;
    r.center = centroid;
    r.min_deg = 1e300;
    r.max_deg = -1e300;
    for (double a : angles) {
      sum += a;
      sq += a * a;
      r.min_deg = std::min(r.min_deg, a);
      r.max_deg = std::max(r.max_deg, a);
    }
    r.mean_deg = sum / static_cast<double>(angles.size());
    r.std_deg = std::sqrt(std::max(0.0, sq / angles.size() - r.mean_deg * r.mean_deg));
    out.push_back(r);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const ContactResult& a, const ContactResult& b) { return a.surface < b.surface; });
  return out;
}

// Angles between the sheets meeting at the Plateau borders of a cluster: at each border vertex
// with two border neighbours, each sheet's fitted tangent in the plane normal to the border, and
// the angles between consecutive tangents around the border (120 deg each at equilibrium).
std::optional<AngleSummary> measure_borders(const Model& model) {
  if (!model.is_cluster()) return std::nullopt;
  const Mesh& mesh = model.mesh;
  const Topology topo = build_topology(mesh);
  const std::vector<std::vector<int>> nb = border_neighbours(mesh);
  int sheets = 0;
  const std::vector<int> sheet = sheet_labels(mesh, topo, sheets);
  std::vector<double> angles;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    if (nb[v].size() != 2) continue;
    Vec3 t = mesh.point(nb[v][1]) - mesh.point(nb[v][0]);
    if (!(t.norm() > 0.0)) continue;
    t.normalize();
    std::vector<int> here;
    for (int k = topo.vertex_face_offsets[v]; k < topo.vertex_face_offsets[v + 1]; ++k) {
      const int s = sheet[topo.vertex_face_list[k][0]];
      if (std::find(here.begin(), here.end(), s) == here.end()) here.push_back(s);
    }
    if (here.size() < 3) continue;
    std::vector<double> dirs;
    const Vec3 e1 = t.unitOrthogonal(), e2 = t.cross(e1);
    for (int s : here) {
      const Vec3 tan = film_tangent(mesh.point(v), t,
                                    nearby_points(mesh, topo, v, [&](int f) { return sheet[f] == s; }));
      if (!(tan.norm() > 0.0)) continue;
      dirs.push_back(std::atan2(tan.dot(e2), tan.dot(e1)));
    }
    std::sort(dirs.begin(), dirs.end());
    for (std::size_t i = 0; i < dirs.size(); ++i) {
      double d = (i + 1 < dirs.size() ? dirs[i + 1] : dirs[0] + 2.0 * kPi) - dirs[i];
      angles.push_back(d * 180.0 / kPi);
    }
  }
  if (angles.empty()) return std::nullopt;
  AngleSummary r;
  double sum = 0.0;
  r.min_deg = 1e300;
  r.max_deg = -1e300;
  for (double a : angles) {
    sum += a;
    r.min_deg = std::min(r.min_deg, a);
    r.max_deg = std::max(r.max_deg, a);
  }
  r.mean_deg = sum / static_cast<double>(angles.size());
  r.count = static_cast<int>(angles.size());
  return r;
}

double implied_pressure(EnergyForm form, double t, double area, double ecvt) {
  if (!(ecvt > 0.0)) return 0.0;
  return form == EnergyForm::Ecvt ? 3.0 * t * area / (2.0 * ecvt) : 3.0 * t * area / std::sqrt(ecvt);
}

double t_for_pressure(EnergyForm form, double p, double area, double ecvt) {
  if (!(area > 0.0)) return 0.0;
  return form == EnergyForm::Ecvt ? 2.0 * p * ecvt / (3.0 * area) : p * std::sqrt(ecvt) / (3.0 * area);
}

// A surface under fixed pressure with nothing to hold it is an unstable equilibrium: A - p Vol
// has its stationary point at R = 2/p as a maximum along the radial mode (A grows as R^2, p Vol
// as R^3), so the run either runs away or, started on it, stops there as if converged. A cluster's
// body is always such a case (its sheets end on other sheets or on the support, which holds
// nothing: a pressure-controlled hemisphere on a table is a maximum of 2 pi R^2 - p 2 pi R^3 / 3),
// and so is a closed film. Both are refused before the run; a cap on a ring is stable below the
// hemisphere and runs (docs/USAGE.md, bubble clusters).
void refuse_unstable_pressure(const Model& model, const Problem& problem) {
  if (model.is_cluster()) {
    for (std::size_t b = 0; b < model.bodies.size(); ++b)
      if (model.bodies[b].kind == BodyControl::Kind::Pressure)
        throw InvalidInput("/bodies/" + std::to_string(b) + "/pressure",
                           "a bubble under fixed pressure has no stable equilibrium (A - p Vol has "
                           "a maximum at R = 2/p along the radial mode; it inflates or collapses "
                           "without bound): hold its volume instead");
    return;
  }
  if (problem.control.kind == Control::Kind::Pressure && model.surfaces.empty() &&
      build_topology(model.mesh).boundary.empty())
    throw InvalidInput("/control/pressure",
                       "a closed bubble under fixed pressure has no stable equilibrium (the sphere "
                       "R = 2/p is a maximum of A - p Vol along the radial mode): hold its volume "
                       "instead, or span a boundary (a cap on a ring is stable below the hemisphere)");
}

}  // namespace

Solver::Solver(Model model, const Problem& problem, SolverOptions options)
    : model_(std::move(model)), problem_(problem), options_(options) {
  check_model(model_);
  if (model_.mesh.num_faces() == 0) throw InvalidInput("mesh", "has no faces");
  refuse_unstable_pressure(model_, problem_);
  pin_feature_corners(model_);
  if (problem_.control.kind == Control::Kind::T) t_ = problem_.control.value;
}

bool Solver::coarse_level_applies() const {
  const Control::Kind kind = problem_.control.kind;
  return options_.coarse_to_fine && options_.initial_from_problem && !model_.is_cluster() &&
         model_.mesh.num_vertices() >= options_.coarse_min_vertices &&
         kind != Control::Kind::TAuto && problem_.edge_length == 0.0 &&
         problem_.initial.kind != InitialSpec::Kind::Mesh;
}

void Solver::coarse_level(const Observer& observer, const std::atomic<bool>* cancel,
                          IterationStatus& status) {
  const int fine = model_.mesh.num_vertices();
  Problem coarse = problem_;
  coarse.vertices = std::max(fine / 4, 100);
  coarse.polish = false;
  coarse.process.reset();
  if (coarse.tolerance > 0.0)
    coarse.tolerance *= 2.0;
  else
    coarse.centroid_tolerance *= 2.0;
  SolverOptions co = options_;
  co.coarse_to_fine = false;
  co.topology_changes = false;  // taken at the full resolution only
  co.polish_progress = {};
  co.on_event = {};  // the coarse run's events are summed up in one (below)
  Solver solver(build_initial_model(coarse), coarse, co);
  const SolveResult cr = solver.run(observer, cancel);
  if (!cr.model.mesh.x.allFinite() || cr.model.mesh.num_vertices() < 4) return;  // keep model_
  Model refined = cr.model;
  // Split the longest edges until the count is reached: each split edge becomes two of about
  // the target length, so one call with room for every split does it; a second call catches the
  // few the first one refused.
  for (int pass = 0; pass < 3 && refined.mesh.num_vertices() < fine; ++pass) {
    remesh::DensityOptions step;
    step.target_vertex_count = fine;
    step.split_ratio = 1.0;
    step.collapses = false;
    step.max_change_fraction =
        static_cast<double>(fine - refined.mesh.num_vertices()) / refined.mesh.num_vertices();
    try {
      if (remesh::adjust_density(refined, step).splits == 0) break;
    } catch (const InvalidInput&) {
      return;  // an unusable coarse result: solve the fine model from its own start
    }
  }
  remesh::FlipOptions flips;
  flips.surgery = false;
  remesh::delaunay_flip_pass(refined, flips);
  reorder_spatially(refined);
  status.iteration += cr.status.iteration;
  status.flips += cr.status.flips;
  std::ostringstream os;
  os << "coarse to fine: solved at " << cr.model.mesh.num_vertices() << " vertices in "
     << cr.status.iteration << " iterations, refined to " << refined.mesh.num_vertices();
  events_.push_back({status.iteration, os.str(), SolverEvent::Kind::VertexCount,
                     cr.model.mesh.num_vertices(), refined.mesh.num_vertices()});
  model_ = std::move(refined);
}

SolveResult Solver::run(const Observer& observer, const std::atomic<bool>* cancel) {
  const auto start = Clock::now();
  const auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  const Control& control = problem_.control;
  const bool cluster = model_.is_cluster();
  const bool volume_mode = !cluster && control.kind == Control::Kind::Volume;
  const EnergyForm form = problem_.energy;

  SolveResult result;
  IterationStatus status;
  events_.clear();
  std::size_t events_sent = 0;  // SolverOptions::on_event
  const auto send_events = [&] {
    if (!options_.on_event) return;
    for (; events_sent < events_.size(); ++events_sent) {
      SolverEvent e = events_[events_sent];
      e.components = status.components;
      e.orientable = status.orientable;
      options_.on_event(e);
    }
  };
  if (coarse_level_applies()) coarse_level(observer, cancel, status);
  status.vertices = model_.mesh.num_vertices();
  status.faces = model_.mesh.num_faces();
  status.components = build_topology(model_.mesh).components;
  status.orientable = is_orientable(model_.mesh);

  {  // Initial t: the control's own, the t0 estimate, or the one matching the pressure.
    CmcObjective probe(model_, form, Holds{}, 0.0);
    Eigen::VectorXd g(model_.mesh.x.size());
    probe.evaluate(model_.mesh.x, g);
    if (control.kind == Control::Kind::TAuto) t_ = probe.stationary_t(model_.mesh.x);
    if (control.kind == Control::Kind::Pressure)
      t_ = t_for_pressure(form, control.value, probe.values().area, probe.values().ecvt);
    if (!std::isfinite(probe.values().ecvt) || !std::isfinite(t_))
      throw InvalidInput("initial", "the initial surface has non-finite energy (degenerate faces?)");
  }

  optim::LbfgsOptions lopt;
  lopt.memory = options_.lbfgs_memory;
  optim::Lbfgs lbfgs(lopt);
  Eigen::VectorXd x = model_.mesh.x;
  StopReason reason = StopReason::IterationLimit;
  std::string message;
  bool stop = false;
  bool diverged = false;
  int stalled_rounds = 0;
  double initial_area = 0.0;
  {
    energy::Assembler probe(model_);
    initial_area = probe.evaluate(model_.mesh.x, {nullptr, nullptr, nullptr, false}).area;
  }

  // Volume control starts from whatever volume the initial surface has: reaching the target in
  // one retraction would shove every free vertex along the normal at once (a flat disk to a
  // V = 4 cap becomes a pillbox with slivers at the rim). Approach it in steps that move the
  // surface by a fraction of an edge length, with a short round and a flip pass after each.
  double volume_target = control.value;
  if (volume_mode) {
    energy::Assembler probe(model_);
    volume_target = probe.evaluate(model_.mesh.x, {nullptr, nullptr, nullptr, false}).volume;
  }
  // A film already in pieces (a warm start after a split): each keeps the volume it has.
  PieceHold pieces;
  if (volume_mode) {
    bool removed = false;
    hold_pieces(model_, pieces, true, 0.0, removed);  // announced by the split that made them
  }
  // Clusters: each volume-controlled body approaches its target the same way.
  const int num_bodies = static_cast<int>(model_.bodies.size());
  std::vector<double> body_targets(num_bodies, std::numeric_limits<double>::quiet_NaN());
  if (cluster) {
    const std::vector<double> v0 = body_volumes(model_);
    for (int b = 0; b < num_bodies; ++b)
      if (model_.bodies[b].kind == BodyControl::Kind::Volume) body_targets[b] = v0[b];
  }
  int strip_iterations = 0;
  bool cluster_borders_moving = cluster;  // until a border phase finds them settled
  bool sheets_follow = true;
  // Density control: the count that a fixed edge length needs on the current
  // area, or the count the run starts with (a generated mesh has about problem.vertices; the
  // model may also be a mesh file's or a warm start's, which problem.vertices does not describe).
  const int held_count = model_.mesh.num_vertices();
  // Clusters keep their count: the splits and collapses do not carry face sides (yet).
  bool density_on = options_.density_control && !cluster;
  int density_rounds = 0;

  const double volume_step_edges =
      options_.preconditioner ? kMetricVolumeStepEdges : kVolumeStepEdges;
  const int continuation_iterations =
      options_.preconditioner ? kMetricContinuationIterations : kContinuationIterations;
  int regular_rounds = 0;
  int kept_count = -1;      // vertex count of the last round (its L-BFGS pairs are reused)
  bool loose_round = true;  // until a flip pass flips nothing (SolverOptions::loose_round_factor)
  double slide_weight = -1.0;  // the boundary term's weight, kept until the connectivity changes
  for (int round = 0; !stop; ++round) {
    bool continuing = false;
    if (volume_mode && volume_target != control.value && round < kMaxContinuationSteps) {
      energy::Assembler probe(model_);
      const double area = probe.evaluate(model_.mesh.x, {nullptr, nullptr, nullptr, false}).area;
      const double max_change = volume_step_edges * mean_edge_length(model_.mesh) * area;
      const double gap = control.value - volume_target;
      volume_target = std::abs(gap) <= max_change ? control.value
                                                  : volume_target + std::copysign(max_change, gap);
      continuing = volume_target != control.value;
    }
    if (!continuing && round >= kMaxContinuationSteps) volume_target = control.value;
    Holds holds;
    holds.volume = volume_mode;
    holds.volume_target = volume_target;
    if (volume_mode) holds.piece_targets = pieces.round_targets(volume_target);
    if (cluster) {
      energy::Assembler probe(model_);
      const energy::EnergyValues pv = probe.evaluate(model_.mesh.x, {nullptr, nullptr, nullptr, true});
      const double max_change = volume_step_edges * mean_edge_length(model_.mesh) * pv.area;
      holds.body_t.assign(num_bodies, 0.0);
      for (int b = 0; b < num_bodies; ++b) {
        const BodyControl& bc = model_.bodies[b];
        if (bc.kind == BodyControl::Kind::Pressure) {
          holds.body_t[b] = t_for_pressure(form, bc.value, pv.area, pv.ecvt);
          continue;
        }
        const double gap = bc.value - body_targets[b];
        if (round >= kMaxContinuationSteps || std::abs(gap) <= max_change)
          body_targets[b] = bc.value;
        else
          body_targets[b] += std::copysign(max_change, gap);
        if (body_targets[b] != bc.value) continuing = true;
      }
      holds.body_targets = body_targets;
    }
    if (!continuing && ++regular_rounds > options_.max_rounds) break;
    CmcObjective objective(model_, form, holds, t_, slide_weight);
    if (options_.preconditioner) objective.use_laplacian_metric(model_);
    slide_weight = objective.slide_weight();
    const int remaining = problem_.max_iterations - status.iteration;
    if (remaining <= 0) {
      reason = StopReason::IterationLimit;
      message = "iteration limit reached";
      break;
    }
    optim::LbfgsOptions ro = lopt;
    ro.max_iterations =
        std::min(remaining, continuing ? continuation_iterations : options_.max_round_iterations);
    // A cluster's CVT round holds the borders where the last border phase left them: while they
    // still travel, running it to the tolerance relaxes sheets about borders that move next
    // (measured: 2000-iteration rounds on the unequal double bubble, 4114 iterations in all).
    if (cluster && cluster_borders_moving)
      ro.max_iterations = std::min(ro.max_iterations, kClusterMovingRoundIterations);
    // The pairs of the last round stay when the coordinates still mean the same vertices.
    ro.keep_history = options_.preconditioner && kept_count == model_.mesh.num_vertices();
    kept_count = model_.mesh.num_vertices();
    lbfgs.set_options(ro);
    double last_gnorm = 0.0, last_centroid = 0.0, last_normal = 0.0;
    const double round_factor = loose_round ? options_.loose_round_factor : 1.0;
    const auto fill_status = [&](double f) {
      const auto& v = objective.values();
      status.energy = f;
      status.ecvt = v.ecvt;
      status.area = v.area;
      status.volume = v.volume;
      status.t = t_;
      status.pressure = implied_pressure(form, t_, v.area, v.ecvt);
      status.grad_norm = last_gnorm;
      status.centroid_residual = last_centroid;
      status.normal_residual = last_normal;
      status.round = round;
      status.seconds = elapsed();
    };
    optim::LbfgsCallbacks callbacks;
    callbacks.converged = [&](const Eigen::VectorXd&, double, const Eigen::VectorXd& g) {
      last_gnorm = objective.scaled_gradient(g);
      last_centroid = objective.centroid_residual(g);
      last_normal = objective.normal_residual(g);
      if (problem_.tolerance > 0.0) return last_gnorm <= round_factor * problem_.tolerance;
      return last_centroid <= round_factor * problem_.centroid_tolerance &&
             last_normal <= round_factor * problem_.normal_tolerance;
    };
    callbacks.after_step = [&](const Eigen::VectorXd& xs, double f, const Eigen::VectorXd& g) {
      ++status.iteration;
      // An unstable equilibrium (a closed bubble under pressure control) runs away: stop and keep
      // the state before the step that crossed the bound.
      if (objective.values().area > kDivergenceFactor * initial_area) {
        reason = StopReason::Diverged;
        std::ostringstream os;
        os << "diverged: the area grew from " << initial_area << " to "
           << objective.values().area << " (the shape control has no stable equilibrium here)";
        message = os.str();
        stop = diverged = true;
        return false;
      }
      last_gnorm = objective.scaled_gradient(g);
      last_centroid = objective.centroid_residual(g);
      last_normal = objective.normal_residual(g);
      if (!xs.allFinite() || !std::isfinite(f)) return true;  // never stream a NaN (cannot happen:
                                                              // L-BFGS accepts finite values only)
      if (volume_mode) t_ = objective.stationary_t_last(xs);
      model_.mesh.x = xs;
      fill_status(f);
      send_events();
      if (observer) observer(model_, status);
      if (cancel && cancel->load(std::memory_order_relaxed)) {
        reason = StopReason::Cancelled;
        message = "cancelled";
        stop = true;
        return false;
      }
      if (problem_.time_limit_seconds > 0.0 && status.seconds >= problem_.time_limit_seconds) {
        reason = StopReason::TimeLimit;
        message = "time limit reached";
        stop = true;
        return false;
      }
      return true;
    };
    const optim::LbfgsResult lr = lbfgs.minimize(objective, x, callbacks);
    if (diverged) break;  // model_ still holds the last state inside the bound
    if (!x.allFinite()) {  // cannot happen by construction; never let a NaN out
      reason = StopReason::NumericalFailure;
      message = "non-finite positions";
      break;
    }
    model_.mesh.x = x;
    if (lr.iterations == 0 || lr.status == optim::LbfgsStatus::Converged) {
      Eigen::VectorXd g(x.size());
      const double f = objective.evaluate(x, g);
      objective.project_gradient(x, g);
      last_gnorm = objective.scaled_gradient(g);
      last_centroid = objective.centroid_residual(g);
      last_normal = objective.normal_residual(g);
      if (volume_mode) t_ = objective.stationary_t(x);
      fill_status(f);
    }
    if (stop) break;

    // Clusters: the border phase moves the Plateau borders the CVT round held fixed (docs/METHOD.md section 7).
    bool borders_moved = false;
    if (cluster) {
      // The border phase's own gradient test: the problem's tolerance when given, else the
      // default that tolerance had (the centroid test does not apply to area minimisation).
      const double border_tolerance =
          problem_.tolerance > 0.0 ? std::max(problem_.tolerance, 1e-9) : kBorderTolerance;
      const StripReport sr = relax_borders(model_, holds, border_tolerance,
                                           options_.max_round_iterations, sheets_follow);
      strip_iterations += sr.iterations;
      const double respaced = redistribute_borders(model_);
      // Settled when the borders alone gain next to nothing or barely move (the sheets are held
      // in this phase, so the cluster cannot drift as a rigid body here) and no border needed
      // re-spacing.
      borders_moved = sheets_follow ||
                      (sr.iterations > 0 && sr.decrease > kBorderSettled &&
                       sr.max_move > kBorderSettledMove * mean_edge_length(model_.mesh)) ||
                      respaced > 0.0;
      if (sheets_follow && sr.decrease < kSheetsFollowUntil) sheets_follow = false;
      cluster_borders_moving = borders_moved;
      x = model_.mesh.x;
    }

    // Density: the CVT relaxation evens out edge lengths by itself, so the density step
    // controls only the count. Local edge-length rules (split above 4/3 h, collapse below 4/5 h)
    // fight the CVT's own spread of edge lengths and cycle; here the target count N* (held, or
    // 2A / (sqrt 3 h^2) for the edge length h) is approached when the count is off by more than
    // density_band: the longest edges are split, or the shortest collapsed, at most
    // max_change_fraction of N per round, and the flip pass and the next round relax them. Each
    // operation moves the count one step toward N*, so it cannot oscillate.
    bool density_changed = false;
    if (density_on && density_rounds < options_.max_density_rounds) {
      const int n = model_.mesh.num_vertices();
      int target = held_count;
      if (problem_.edge_length > 0.0) {
        const double want = 2.0 * status.area /
                            (std::sqrt(3.0) * problem_.edge_length * problem_.edge_length);
        target = static_cast<int>(std::clamp(want, 4.0, static_cast<double>(options_.max_vertices)));
      }
      // h of the target count on this area: splits take edges longer than it (the longest
      // first), collapses edges shorter than it (the shortest first) and may create none longer
      // than 4/3 of it.
      const double h = std::sqrt(2.0 * status.area / (std::sqrt(3.0) * target));
      int splits = 0, collapses = 0;
      // `count` more (> 0) or fewer vertices on the edge set; false if the model was unusable.
      const auto edit = [&](int count, remesh::DensityOptions::EdgeSet edges, int curve,
                            int surface = -1) {
        remesh::DensityOptions step;
        const int now = model_.mesh.num_vertices();
        step.max_change_fraction = (std::abs(count) + 0.5) / now;
        step.target_edge_length = h;
        // A boundary collapse between evenly spaced row vertices leaves one edge of 1.5 times
        // the spacing until the boundary term evens the row out again; under 4/3 h that would
        // forbid every collapse of a row spaced above 0.89 h, so a row a little too dense stayed
        // so. The row only loses vertices while it has more than its length needs.
        const bool row = edges == remesh::DensityOptions::EdgeSet::Boundary;
        step.split_ratio = count > 0 ? 1.0 : (row ? 1.75 : 4.0 / 3.0);
        step.collapse_ratio = count > 0 ? 0.5 : 1.0;
        step.splits = count > 0;
        step.collapses = count < 0;
        step.edges = edges;
        step.boundary_curve = curve;
        step.boundary_surface = surface;
        try {
          const remesh::DensityReport dr = remesh::adjust_density(model_, step);
          splits += dr.splits;
          collapses += dr.collapses;
        } catch (const InvalidInput&) {
          density_on = false;  // no usable area for a target (cannot happen after a good round)
        }
      };
      const auto budget = [&](int gap, int of) {
        const int cap = std::max(1, static_cast<int>(options_.max_change_fraction * of));
        return gap > 0 ? std::min(gap, cap) : -std::min(-gap, cap);
      };
      // The boundary rows' spacing: the film's own edge length at the target count. h assumes
      // 2N faces, but a film with b boundary edges has 2N - b - 2 chi (Euler), so its triangles
      // are larger and its edges longer than h (4 % on a 1000-vertex cap); boundary edges of
      // length h then sit under a sparser film, and the triangles on them are flat (apex angles
      // down to 34 deg). The rows take the edge of an equilateral triangle of the film's mean
      // face area, scaled from the current count to the target. (The mean interior edge length
      // says the same on smooth films, but a band cut at a pinch has slivers that shorten it.)
      double h_rows = h;
      if (model_.mesh.num_faces() > 0) {
        const double face = status.area / model_.mesh.num_faces();
        const double h_face = std::sqrt(4.0 * face / std::sqrt(3.0)) *
                              std::sqrt(static_cast<double>(n) / target);
        if (std::isfinite(h_face) && h_face > 0.0) h_rows = std::max(h, h_face);
      }
      if (std::isfinite(h) && h > 0.0) {
        // Sliding boundaries first: each curve keeps about length / h vertices (as the initial
        // meshes do), else a warm start that stretches the surface between fixed curves (rings
        // pulled apart) keeps its old, denser boundary rows and the area drifts (measured: +0.11 %
        // at ring separation 1.2 after four warm starts, against +0.02 % from a cold start).
        if (problem_.boundary_mode == BoundaryMode::Slide) {
          std::vector<int> on_curve(model_.curves.size(), 0);
          for (const VertexConstraint& c : model_.constraints)
            if (c.curve >= 0 && c.kind == VertexKind::OnCurve) ++on_curve[c.curve];
          double wanted_total = 0.0;
          for (std::size_t c = 0; c < model_.curves.size(); ++c)
            if (on_curve[c] > 0) wanted_total += model_.curves[c].length() / h_rows;
          // At most half the vertices on boundaries, as the initial meshes have it.
          const double scale = wanted_total > 0.5 * n ? 0.5 * n / wanted_total : 1.0;
          for (std::size_t c = 0; c < model_.curves.size() && density_on; ++c) {
            if (on_curve[c] < 3) continue;
            const double want = std::max(3.0, scale * model_.curves[c].length() / h_rows);
            const int gap = static_cast<int>(std::lround(want)) - on_curve[c];
            if (std::abs(gap) >= 1 && std::abs(gap) > options_.boundary_band * want)
              edit(budget(gap, on_curve[c]), remesh::DensityOptions::EdgeSet::Boundary,
                   static_cast<int>(c));
          }
        }
        // Contact lines likewise: each keeps about its length / h vertices, so that one that
        // shrinks (a bridge draining off a plate) sheds vertices instead of slivers.
        if (!model_.surfaces.empty()) {
          std::vector<int> on_support(model_.surfaces.size(), 0);
          std::vector<double> length(model_.surfaces.size(), 0.0);
          for (const VertexConstraint& c : model_.constraints)
            if (c.kind == VertexKind::OnSurface) ++on_support[c.surface];
          for (const BoundaryHalfedge& e : build_topology(model_.mesh).boundary) {
            const VertexConstraint& ca = model_.constraints[e.from];
            const VertexConstraint& cb = model_.constraints[e.to];
            if (ca.kind == VertexKind::OnSurface && cb.kind == VertexKind::OnSurface && ca.surface == cb.surface)
              length[ca.surface] += (model_.mesh.point(e.to) - model_.mesh.point(e.from)).norm();
          }
          for (std::size_t k = 0; k < model_.surfaces.size() && density_on; ++k) {
            if (on_support[k] < 4) continue;
            const double want = std::max(3.0, length[k] / h_rows);
            const int gap = static_cast<int>(std::lround(want)) - on_support[k];
            if (std::abs(gap) >= 1 && std::abs(gap) > options_.boundary_band * want)
              edit(budget(gap, on_support[k]), remesh::DensityOptions::EdgeSet::Boundary, -1,
                   static_cast<int>(k));
          }
        }
        const int gap = target - model_.mesh.num_vertices();
        if (density_on && std::abs(gap) >= 1 && std::abs(gap) > options_.density_band * target)
          edit(budget(gap, model_.mesh.num_vertices()), remesh::DensityOptions::EdgeSet::Interior,
               -1);
      }
      if (splits + collapses > 0) {
        density_changed = true;
        ++density_rounds;
        status.splits += splits;
        status.collapses += collapses;
        std::ostringstream os;
        os << "density: " << splits << " splits, " << collapses << " collapses, " << n << " -> "
           << model_.mesh.num_vertices() << " vertices (target " << target << ")";
        events_.push_back({status.iteration, os.str(), SolverEvent::Kind::VertexCount, n,
                           model_.mesh.num_vertices()});
      }
    }

    const int before_flips = model_.mesh.num_vertices();
    remesh::FlipOptions flip_options;
    flip_options.surgery = !cluster && options_.topology_changes;  // surgery does not carry face sides
    const remesh::FlipReport fr = remesh::delaunay_flip_pass(model_, flip_options);
    status.flips += fr.flips;
    if (fr.topology_changed()) {
      status.topology_events += static_cast<int>(fr.events.size());
      for (const auto& ev : fr.events)
        events_.push_back({status.iteration, ev.describe(), SolverEvent::Kind::Topology,
                           before_flips, model_.mesh.num_vertices()});
    }
    // Bridges: where the film has thinned to one row of triangles between two stretches of its
    // own boundary, cut across it (a one-sided film becoming two-sided, paper Figure 12).
    bool bridged = false;
    if (!model_.is_cluster() && options_.topology_changes) {
      const double h_now = std::sqrt(2.0 * status.area /
                                     (std::sqrt(3.0) * std::max(1, model_.mesh.num_vertices())));
      const int before_cut = model_.mesh.num_vertices();
      const remesh::BridgeReport br = remesh::cut_thin_bridges(model_, h_now);
      if (br.cuts > 0) {
        bridged = true;
        status.topology_events += br.cuts;
        for (const std::string& d : br.descriptions)
          events_.push_back({status.iteration, d, SolverEvent::Kind::Topology, before_cut,
                             model_.mesh.num_vertices()});
      }
    }
    // Contact lines that have shrunk to nothing: the film leaves its support there.
    if (!model_.is_cluster() && options_.topology_changes && !model_.surfaces.empty()) {
      const double h_now = std::sqrt(2.0 * status.area /
                                     (std::sqrt(3.0) * std::max(1, model_.mesh.num_vertices())));
      const int before_close = model_.mesh.num_vertices();
      const remesh::ContactClosureReport cr = remesh::close_vanished_contacts(model_, h_now);
      if (cr.closed > 0) {
        bridged = true;
        status.topology_events += cr.closed;
        for (const std::string& d : cr.descriptions)
          events_.push_back({status.iteration, d, SolverEvent::Kind::Topology, before_close,
                             model_.mesh.num_vertices()});
      }
    }
    bool topology_changed = fr.topology_changed() || bridged;
    // A film in pieces holds each piece's volume (PieceHold); pieces below the resolution go.
    if (volume_mode && (topology_changed || density_changed)) {
      const double h_now = std::sqrt(2.0 * status.area /
                                     (std::sqrt(3.0) * std::max(1, model_.mesh.num_vertices())));
      const int before_pieces = model_.mesh.num_vertices();
      bool removed = false;
      const std::vector<std::string> pe = hold_pieces(model_, pieces, topology_changed, h_now, removed);
      for (const std::string& d : pe)
        events_.push_back({status.iteration, d, SolverEvent::Kind::Topology, before_pieces,
                           model_.mesh.num_vertices()});
      status.topology_events += static_cast<int>(pe.size());
      if (removed) topology_changed = true;
    }
    if (topology_changed) {
      const bool orientable = is_orientable(model_.mesh);
      if (orientable != status.orientable) {
        events_.push_back({status.iteration,
                           orientable ? "the film became two-sided (orientable)"
                                      : "the film became one-sided (not orientable)",
                           SolverEvent::Kind::Topology, model_.mesh.num_vertices(),
                           model_.mesh.num_vertices()});
        status.orientable = orientable;
      }
    }
    if (topology_changed || density_changed) {
      slide_weight = -1.0;
      x = model_.mesh.x;  // vertices were added or removed: the next round starts from here
      status.vertices = model_.mesh.num_vertices();
      status.faces = model_.mesh.num_faces();
      status.components = build_topology(model_.mesh).components;
    }

    if (const auto gone = film_vanished(model_.mesh, initial_area, held_count)) {
      reason = StopReason::NoFilm;
      message = *gone;
      break;
    }

    bool t_moved = false;
    if (control.kind == Control::Kind::Pressure) {
      const double t_new = t_for_pressure(form, control.value, status.area, status.ecvt);
      t_moved = std::abs(t_new - t_) > 1e-9 * std::max(1e-12, std::abs(t_new));
      t_ = t_new;
    }
    // A loose round is never the last: the next one runs to the tolerance once the connectivity
    // has settled.
    const bool converged_round = lr.status == optim::LbfgsStatus::Converged && !loose_round;
    const bool settled = fr.flips == 0 && !topology_changed && !density_changed;
    if (topology_changed || density_changed) kept_count = -1;
    if (continuing) continue;
    if (loose_round && settled) {
      loose_round = false;
      if (lr.status == optim::LbfgsStatus::Converged) continue;
    }
    if (fr.flips == 0 && !t_moved && !topology_changed && !density_changed && !borders_moved) {
      if (converged_round) {
        reason = StopReason::Converged;
        std::ostringstream os;
        if (problem_.tolerance > 0.0)
          os << "converged: gradient " << status.grad_norm << " <= " << problem_.tolerance
             << ", no flips";
        else
          os << "converged: centroid distance " << status.centroid_residual << " h <= "
             << problem_.centroid_tolerance << " h, curvature residual "
             << status.normal_residual << " <= " << problem_.normal_tolerance << ", no flips";
        message = os.str();
        break;
      }
      if (lr.status == optim::LbfgsStatus::LineSearchFailed && ++stalled_rounds >= 2) {
        std::ostringstream os;
        const double area_now = surface_area(model_.mesh);
        if (!volume_mode && !cluster && area_now > kStalledRunawayFactor * initial_area) {
          // Under a pressure or t control a film that inflated far past its start and then
          // cannot be followed (its triangles stretched past what the line search can move) is a
          // runaway, not a stall near an equilibrium: say so.
          reason = StopReason::Diverged;
          os << "diverged: the area grew from " << initial_area << " to " << area_now
             << " and the optimisation could not follow it further (the shape control has no "
                "stable equilibrium here)";
        } else {
          reason = StopReason::Stalled;
          os << "stalled: the line search made no progress at gradient " << status.grad_norm
             << ", centroid distance " << status.centroid_residual << " h, curvature residual "
             << status.normal_residual;
        }
        message = os.str();
        break;
      }
    } else {
      stalled_rounds = 0;
    }
    if (status.iteration >= problem_.max_iterations) {
      reason = StopReason::IterationLimit;
      message = "iteration limit reached";
      break;
    }
  }
  if (message.empty()) message = "round limit reached";

  // Final metrics on the final connectivity.
  {
    Holds holds;
    holds.volume = volume_mode;
    holds.volume_target = volume_target;
    if (volume_mode) holds.piece_targets = pieces.round_targets(volume_target);
    if (cluster) {
      holds.body_targets = body_targets;
      holds.body_t.assign(num_bodies, 0.0);
    }
    CmcObjective final_obj(model_, form, holds, t_, slide_weight);
    Eigen::VectorXd g(model_.mesh.x.size());
    const double f = final_obj.evaluate(model_.mesh.x, g);
    final_obj.project_gradient(model_.mesh.x, g);
    if (volume_mode) t_ = final_obj.stationary_t(model_.mesh.x);
    const auto& v = final_obj.values();
    status.energy = f;
    status.ecvt = v.ecvt;
    status.area = v.area;
    status.volume = v.volume;
    status.t = t_;
    status.pressure = implied_pressure(form, t_, v.area, v.ecvt);
    status.grad_norm = final_obj.scaled_gradient(g);
    status.centroid_residual = final_obj.centroid_residual(g);
    status.normal_residual = final_obj.normal_residual(g);
    status.seconds = elapsed();
    status.vertices = model_.mesh.num_vertices();
    status.faces = model_.mesh.num_faces();
    status.components = build_topology(model_.mesh).components;
  }

  // The polish (docs/METHOD.md section 6): only from a converged CVT-CMC state, whose tangential
  // distribution it keeps. It works on a copy and only a finite result replaces the model, so a
  // failure leaves the converged state as the result.
  if (problem_.polish && reason == StopReason::Converged && cluster) {
    // The cluster's polish: one border phase with the sheets following along their normals,
    // which makes the sheets discrete CMC surfaces meeting in balance at the borders.
    Holds holds;
    holds.body_targets = body_targets;
    holds.body_t.assign(num_bodies, 0.0);
    Model polished = model_;
    const double before = status.area;
    // The film polish's tolerance on |2H - p| sqrt(A) (PolishOptions::tolerance) in this
    // phase's units: a sheet vertex's area gradient is (2H - p) m_i n_i with m_i about A / N, so
    // max |g_i| / sqrt(A) is about |2H - p| sqrt(A) / N.
    const double polish_tolerance =
        options_.polish.tolerance / std::max(1, model_.mesh.num_vertices());
    const StripReport sr =
        relax_borders(polished, holds, polish_tolerance, options_.polish.max_iterations, true);
    if (polished.mesh.x.allFinite()) {
      PolishResult pr;
      pr.iterations = sr.iterations;
      pr.passes = 1;
      pr.area_before = before;
      pr.min_angle_before_deg = angle_stats(model_.mesh).min_angle_deg;
      const std::vector<double> vb = body_volumes(model_);
      for (double v : vb) pr.volume_before += v;
      pr.max_displacement = sr.max_move;
      model_.mesh.x = polished.mesh.x;
      energy::Assembler probe(model_);
      status.area = probe.evaluate(model_.mesh.x, {nullptr, nullptr, nullptr, false}).area;
      pr.area_after = status.area;
      for (double v : body_volumes(model_)) pr.volume_after += v;
      pr.min_angle_after_deg = angle_stats(model_.mesh).min_angle_deg;
      pr.converged = sr.converged;
      // In the film polish's units (see polish_tolerance): |2H - p| sqrt(A) ~ N max |g_i| / sqrt(A).
      pr.scaled_residual = sr.scaled_gradient * std::max(1, model_.mesh.num_vertices());
      pr.residual = status.area > 0.0 ? pr.scaled_residual / std::sqrt(status.area) : 0.0;
      std::ostringstream os;
      os << "borders and sheets along their normals, area " << before << " -> " << status.area
         << " in " << sr.iterations << " iterations, "
         << (sr.converged ? "converged: scaled gradient <= " : "stopped above its tolerance ")
         << polish_tolerance;
      pr.message = os.str();
      message += "; polish: " + pr.message;
      result.polish = std::move(pr);
    }
  } else if (problem_.polish && reason == StopReason::Converged && pieces.active()) {
    message += "; polish skipped: the film is in " + std::to_string(pieces.targets.size()) +
               " pieces, each holding its own volume (the polish holds one)";
  } else if (problem_.polish && reason == StopReason::Converged) {
    Model polished = model_;
    PolishOptions popt = options_.polish;
    bool cancelled = false, timed_out = false;
    // The observer sees CVT-CMC iterations only (a session's frames and step counts follow
    // them); polish progress goes to its own callback.
    popt.progress = [&](const Eigen::VectorXd&, int iterations, double residual) {
      status.polishing = true;
      status.polish_iterations = iterations;
      status.polish_residual = residual;
      status.seconds = elapsed();
      if (options_.polish_progress) options_.polish_progress(status);
      if (cancel && cancel->load(std::memory_order_relaxed)) cancelled = true;
      if (problem_.time_limit_seconds > 0.0 && status.seconds >= problem_.time_limit_seconds)
        timed_out = true;
      return !cancelled && !timed_out;
    };
    try {
      PolishResult pr = polish(polished, problem_.control, popt);
      if (polished.mesh.x.allFinite()) {
        model_.mesh.x = polished.mesh.x;
        status.area = pr.area_after;
        status.volume = pr.volume_after;
        std::ostringstream os;
        os << "; polish: " << pr.message;
        message += os.str();
        if (cancelled) {
          reason = StopReason::Cancelled;
          message = "cancelled during the polish (" + message + ")";
        } else if (timed_out) {
          reason = StopReason::TimeLimit;
          message = "time limit reached during the polish (" + message + ")";
        }
        result.polish = std::move(pr);
      }
    } catch (const Error& e) {
      message += std::string("; polish skipped: ") + e.what();
    }
    status.polishing = false;
    status.seconds = elapsed();
  }
  // The measured pressure, bodies, cables, contact and border angles of the final state.
  {
    const Multipliers mult = measure_multipliers(model_);
    result.pressure_measured = mult.pressure;
    if (cluster) {
      const std::vector<double> v = body_volumes(model_);
      for (int b = 0; b < num_bodies; ++b) {
        BodyResult br;
        br.volume = v[b];
        br.target = model_.bodies[b].kind == BodyControl::Kind::Volume ? model_.bodies[b].value : v[b];
        br.pressure = mult.body_pressures[b];
        result.bodies.push_back(br);
      }
      status.volume = 0.0;
      for (double vb : v) status.volume += vb;
    }
    if (!model_.cables.empty()) {
      energy::CableLengths lengths(model_);
      Eigen::VectorXd len;
      lengths.evaluate(model_.mesh.x, len, nullptr);
      for (int c = 0; c < lengths.count(); ++c)
        result.cables.push_back({len[c], model_.cables[c].length, mult.cable_tensions[c]});
    }
    result.contacts = measure_contacts(model_);
    result.border_angles = measure_borders(model_);
    try {
      result.forces = measure_forces(model_, mult.pressure, mult.body_pressures, mult.cable_tensions,
                                     problem_.units);
    } catch (const Error& e) {
      message += std::string("; forces not measured: ") + e.what();
    }
  }
  if (pieces.active())
    message += "; the film is in " + std::to_string(pieces.targets.size()) +
               " pieces, each holding its own volume";
  if (problem_.stability && reason == StopReason::Converged && pieces.active()) {
    result.stability_error = "the film is in " + std::to_string(pieces.targets.size()) +
                             " pieces, each holding its own volume (the analysis holds one)";
    message += "; stability not analysed: " + result.stability_error;
  } else if (problem_.stability && reason == StopReason::Converged) {
    try {
      result.stability = analyse_stability(model_, problem_.control);
      message += "; " + result.stability->message;
    } catch (const Error& e) {
      result.stability_error = e.what();
      message += std::string("; stability not analysed: ") + e.what();
    }
  }
  result.model = model_;
  result.status = status;
  result.reason = reason;
  result.message = message;
  result.events = events_;
  send_events();
  return result;
}

}  // namespace plateau::engine
