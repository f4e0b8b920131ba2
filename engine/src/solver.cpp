#include "plateau/engine/solver.hpp"

#include "energy/objective.hpp"
#include "optim/lbfgs.hpp"
#include "plateau/engine/errors.hpp"
#include "plateau/engine/quality.hpp"
#include "remesh/bridge.hpp"
#include "remesh/density.hpp"
#include "remesh/flips.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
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
  }
  return "unknown";
}

namespace {

using Clock = std::chrono::steady_clock;

// Weight of the boundary's 1D centroidal term relative to N h (see CmcObjective::evaluate).
constexpr double kSlideWeight = 2.0;
// Volume continuation: largest volume change per step, as a normal displacement in edge lengths,
// and the L-BFGS iterations spent on each intermediate target.
constexpr double kVolumeStepEdges = 0.5;
constexpr int kContinuationIterations = 60;
constexpr int kMaxContinuationSteps = 1000;
// A run whose area exceeds this multiple of the initial area has diverged.
constexpr double kDivergenceFactor = 1000.0;

double mean_edge_length(const Mesh& mesh) {
  double sum = 0.0;
  for (const Face& t : mesh.faces)
    for (int k = 0; k < 3; ++k) sum += (mesh.point(t[k]) - mesh.point(t[(k + 1) % 3])).norm();
  return mesh.faces.empty() ? 1.0 : sum / (3.0 * mesh.num_faces());
}

// The CVT-CMC objective on one connectivity, with boundary and volume constraints as projections.
class CmcObjective final : public optim::ProjectedProblem {
 public:
  CmcObjective(const Model& model, EnergyForm form, bool volume_constraint, double target_volume,
               double t)
      : model_(model),
        assembler_(model),
        form_(form),
        volume_constraint_(volume_constraint),
        target_volume_(target_volume),
        t_(t),
        pinned_(model.mesh.x),
        step_cap_(0.25 * mean_edge_length(model.mesh)) {
    const int n3 = static_cast<int>(model.mesh.x.size());
    // Boundary edges whose two ends slide: they carry the 1D centroidal term (see evaluate()).
    const Topology topo = build_topology(model.mesh);
    double boundary_length = 0.0;
    for (const BoundaryHalfedge& h : topo.boundary) {
      if (model.constraints[h.from].kind == VertexKind::OnCurve &&
          model.constraints[h.to].kind == VertexKind::OnCurve) {
        sliding_edges_.push_back({h.from, h.to});
        boundary_length += (model.mesh.point(h.from) - model.mesh.point(h.to)).norm();
      }
    }
    if (!sliding_edges_.empty()) {
      // Scale so that a boundary vertex's 1D cell energy is comparable with a 2D cell's
      // N sigma m^2 ~ 0.12 N h^4: w h^3 / 12 ~ N h^4, i.e. w ~ N h (see evaluate()).
      const double h = boundary_length / static_cast<double>(sliding_edges_.size());
      slide_weight_ = kSlideWeight * model.mesh.num_vertices() * h;
    }
    g_ecvt_.resize(n3);
    g_vol_.resize(n3);
    q_.resize(n3);
    tangents_.resize(n3);
    forward_.resize(n3);
    backward_.resize(n3);
  }

  double evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    values_ = assembler_.evaluate(x, {&g_ecvt_, &g_vol_, nullptr});
    evaluated_at_ = x;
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
    if (!volume_constraint_) {
      f -= t_ * 3.0 * values_.volume;
      g.noalias() -= (3.0 * t_) * g_vol_;
    }
    return f;
  }

  void project_gradient(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    refresh_tangents(x);
    project(g, Mode::GradientCone);
    if (volume_constraint_) {
      ensure_volume_gradient(x);
      q_ = g_vol_;
      project_vertices(q_);
      const double qq = q_.squaredNorm();
      if (qq > 0.0) g.noalias() -= (g.dot(q_) / qq) * q_;
    }
  }

  bool retract(Eigen::VectorXd& x) override {
    project_curves(x);
    if (!volume_constraint_) return x.allFinite();
    // Newton on the volume along the projected volume gradient, then back onto the curves.
    for (int it = 0; it < 12; ++it) {
      const energy::EnergyValues v = assembler_.evaluate(x, {nullptr, &g_vol_, nullptr, false});
      evaluated_at_.resize(0);  // g_vol_ now belongs to this x, not to the last evaluate()
      const double err = target_volume_ - v.volume;
      if (std::abs(err) <= 1e-14 * std::max(1.0, std::abs(target_volume_))) return x.allFinite();
      refresh_tangents(x);
      q_ = g_vol_;
      project_vertices(q_);
      const double qg = q_.dot(g_vol_);
      if (!(qg > 0.0) || !std::isfinite(qg)) return false;
      x.noalias() += (err / qg) * q_;
      project_curves(x);
    }
    const energy::EnergyValues v = assembler_.evaluate(x, {nullptr, nullptr, nullptr, false});
    return std::abs(target_volume_ - v.volume) <= 1e-11 * std::max(1.0, std::abs(target_volume_)) &&
           x.allFinite();
  }

  double max_step(const Eigen::VectorXd& d) override {
    double dmax = 0.0;
    for (Eigen::Index i = 0; i < d.size(); i += 3) dmax = std::max(dmax, d.segment<3>(i).norm());
    return dmax > 0.0 ? step_cap_ / dmax : 1.0;
  }

  // Scaled max per-vertex gradient: dimensionless, the same at any size of the problem.
  double scaled_gradient(const Eigen::VectorXd& g) const {
    double gmax = 0.0;
    for (Eigen::Index i = 0; i < g.size(); i += 3) gmax = std::max(gmax, g.segment<3>(i).norm());
    return scale_ > 0.0 ? gmax * std::sqrt(values_.area) / scale_ : gmax;
  }

  // t for which the current state is stationary in the least-squares sense (METHOD.md 5, with
  // our sign): <P dF, P dF_Vol> / |P dF_Vol|^2, P the boundary projection.
  double stationary_t(const Eigen::VectorXd& x) {
    Eigen::VectorXd g(x.size());
    evaluate(x, g);
    return stationary_t_last(x);
  }

  // The same from the gradients of the last evaluate(), which must have been at x.
  double stationary_t_last(const Eigen::VectorXd& x) {
    refresh_tangents(x);
    ge_ = form_ == EnergyForm::Ecvt ? g_ecvt_
                                    : Eigen::VectorXd(g_ecvt_ / (2.0 * std::sqrt(fe_total_)));
    gv_ = 3.0 * g_vol_;
    project_vertices(ge_);
    project_vertices(gv_);
    const double vv = gv_.squaredNorm();
    return vv > 0.0 ? ge_.dot(gv_) / vv : 0.0;
  }

  // Least-squares p with grad A = p grad Vol over the free directions (the discrete pressure).
  double measured_pressure(const Eigen::VectorXd& x) {
    Eigen::VectorXd ga(x.size());
    assembler_.evaluate(x, {nullptr, &g_vol_, &ga, false});
    evaluated_at_.resize(0);
    refresh_tangents(x);
    Eigen::VectorXd gv = g_vol_;
    project_vertices(ga);
    project_vertices(gv);
    const double vv = gv.squaredNorm();
    return vv > 0.0 ? ga.dot(gv) / vv : 0.0;
  }

  const energy::EnergyValues& values() const { return values_; }
  void set_t(double t) { t_ = t; }

 private:
  void refresh_tangents(const Eigen::VectorXd& x) {
    const int n = static_cast<int>(x.size() / 3);
    kink_.assign(n, 0);
    for (int v = 0; v < n; ++v) {
      const VertexConstraint& c = model_.constraints[v];
      if (c.kind != VertexKind::OnCurve) continue;
      const Curve& curve = model_.curves[c.curve];
      const Vec3 p = x.segment<3>(3 * v);
      tangents_.segment<3>(3 * v) = curve.tangent_at(p);
      Vec3 fw, bw;
      if (curve.kink_at(p, fw, bw)) {
        kink_[v] = 1;
        forward_.segment<3>(3 * v) = fw;
        backward_.segment<3>(3 * v) = bw;
      }
    }
  }

  // Gradients: a vertex on a polyline kink can move only along one of two rays, so its
  // projected gradient is that of the tangent cone (zero when both rays go uphill: a KKT
  // point), not of a tangent line; elsewhere on a curve it is the tangential part.
  enum class Mode { Linear, GradientCone, DirectionCone };
  // Tangent-line projection: for linear uses (volume gradients, least-squares estimates).
  void project_vertices(Eigen::VectorXd& g) const { project(g, Mode::Linear); }

  void project_direction(const Eigen::VectorXd& x, Eigen::VectorXd& d) override {
    refresh_tangents(x);
    project(d, Mode::DirectionCone);
    if (volume_constraint_) {
      ensure_volume_gradient(x);
      q_ = g_vol_;
      project(q_, Mode::Linear);
      const double qq = q_.squaredNorm();
      if (qq > 0.0) d.noalias() -= (d.dot(q_) / qq) * q_;
    }
  }

  void project(Eigen::VectorXd& g, Mode mode) const {
    const int n = static_cast<int>(g.size() / 3);
    for (int v = 0; v < n; ++v) {
      const VertexConstraint& c = model_.constraints[v];
      if (c.kind == VertexKind::Pinned) {
        g.segment<3>(3 * v).setZero();
      } else if (c.kind == VertexKind::OnCurve) {
        const Vec3 gv = g.segment<3>(3 * v);
        if (mode != Mode::Linear && !kink_.empty() && kink_[v]) {
          const Vec3 fw = forward_.segment<3>(3 * v), bw = backward_.segment<3>(3 * v);
          // Rate of change along each ray: for a direction, how far it moves that way; for a
          // gradient, the slope (negative = downhill).
          const double a = gv.dot(fw), b = gv.dot(bw);
          if (mode == Mode::DirectionCone) {
            g.segment<3>(3 * v) = (a >= b ? std::max(a, 0.0) * fw : std::max(b, 0.0) * bw);
          } else {
            g.segment<3>(3 * v) = (a <= b ? std::min(a, 0.0) * fw : std::min(b, 0.0) * bw);
          }
        } else {
          const Vec3 tan = tangents_.segment<3>(3 * v);
          g.segment<3>(3 * v) = tan.dot(gv) * tan;
        }
      }
    }
  }

  void project_curves(Eigen::VectorXd& x) const {
    const int n = static_cast<int>(x.size() / 3);
    for (int v = 0; v < n; ++v) {
      const VertexConstraint& c = model_.constraints[v];
      if (c.kind == VertexKind::Pinned)
        x.segment<3>(3 * v) = pinned_.segment<3>(3 * v);
      else if (c.kind == VertexKind::OnCurve)
        x.segment<3>(3 * v) = model_.curves[c.curve].closest_point(x.segment<3>(3 * v));
    }
  }

  void ensure_volume_gradient(const Eigen::VectorXd& x) {
    if (evaluated_at_.size() == x.size() && evaluated_at_ == x) return;
    assembler_.evaluate(x, {nullptr, &g_vol_, nullptr, false});
    evaluated_at_ = x;
  }

  const Model& model_;
  energy::Assembler assembler_;
  EnergyForm form_;
  bool volume_constraint_;
  double target_volume_;
  double t_;
  Eigen::VectorXd pinned_;
  double step_cap_;
  Eigen::VectorXd g_ecvt_, g_vol_, q_, tangents_, forward_, backward_, evaluated_at_, ge_, gv_;
  std::vector<char> kink_;
  energy::EnergyValues values_;
  double scale_ = 1.0;
  std::vector<std::array<int, 2>> sliding_edges_;
  double slide_weight_ = 0.0;
  double fe_total_ = 0.0;  // F_ECVT plus the boundary term at the last evaluate()
};

double implied_pressure(EnergyForm form, double t, double area, double ecvt) {
  if (!(ecvt > 0.0)) return 0.0;
  return form == EnergyForm::Ecvt ? 3.0 * t * area / (2.0 * ecvt) : 3.0 * t * area / std::sqrt(ecvt);
}

double t_for_pressure(EnergyForm form, double p, double area, double ecvt) {
  if (!(area > 0.0)) return 0.0;
  return form == EnergyForm::Ecvt ? 2.0 * p * ecvt / (3.0 * area) : p * std::sqrt(ecvt) / (3.0 * area);
}

}  // namespace

Solver::Solver(Model model, const Problem& problem, SolverOptions options)
    : model_(std::move(model)), problem_(problem), options_(options) {
  check_model(model_);
  if (model_.mesh.num_faces() == 0) throw InvalidInput("mesh", "has no faces");
  pin_feature_corners(model_);
  if (problem_.control.kind == Control::Kind::T) t_ = problem_.control.value;
}

SolveResult Solver::run(const Observer& observer, const std::atomic<bool>* cancel) {
  const auto start = Clock::now();
  const auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  const Control& control = problem_.control;
  const bool volume_mode = control.kind == Control::Kind::Volume;
  const EnergyForm form = problem_.energy;

  SolveResult result;
  IterationStatus status;
  status.vertices = model_.mesh.num_vertices();
  status.faces = model_.mesh.num_faces();
  status.components = build_topology(model_.mesh).components;
  status.orientable = is_orientable(model_.mesh);
  events_.clear();

  {  // Initial t: the control's own, the t0 estimate, or the one matching the pressure.
    CmcObjective probe(model_, form, false, 0.0, 0.0);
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
  // Density control (issue 9 item 3): the count that a fixed edge length needs on the current
  // area, or the count the run starts with (a generated mesh has about problem.vertices; the
  // model may also be a mesh file's or a warm start's, which problem.vertices does not describe).
  const int held_count = model_.mesh.num_vertices();
  bool density_on = options_.density_control;
  int density_rounds = 0;

  int regular_rounds = 0;
  for (int round = 0; !stop; ++round) {
    bool continuing = false;
    if (volume_mode && volume_target != control.value && round < kMaxContinuationSteps) {
      energy::Assembler probe(model_);
      const double area = probe.evaluate(model_.mesh.x, {nullptr, nullptr, nullptr, false}).area;
      const double max_change = kVolumeStepEdges * mean_edge_length(model_.mesh) * area;
      const double gap = control.value - volume_target;
      volume_target = std::abs(gap) <= max_change ? control.value
                                                  : volume_target + std::copysign(max_change, gap);
      continuing = volume_target != control.value;
    }
    if (!continuing && round >= kMaxContinuationSteps) volume_target = control.value;
    if (!continuing && ++regular_rounds > options_.max_rounds) break;
    CmcObjective objective(model_, form, volume_mode, volume_target, t_);
    const int remaining = problem_.max_iterations - status.iteration;
    if (remaining <= 0) {
      reason = StopReason::IterationLimit;
      message = "iteration limit reached";
      break;
    }
    optim::LbfgsOptions ro = lopt;
    ro.max_iterations =
        std::min(remaining, continuing ? kContinuationIterations : options_.max_round_iterations);
    lbfgs = optim::Lbfgs(ro);
    double last_gnorm = 0.0;
    const auto fill_status = [&](double f) {
      const auto& v = objective.values();
      status.energy = f;
      status.ecvt = v.ecvt;
      status.area = v.area;
      status.volume = v.volume;
      status.t = t_;
      status.pressure = implied_pressure(form, t_, v.area, v.ecvt);
      status.grad_norm = last_gnorm;
      status.round = round;
      status.seconds = elapsed();
    };
    optim::LbfgsCallbacks callbacks;
    callbacks.converged = [&](const Eigen::VectorXd&, double, const Eigen::VectorXd& g) {
      last_gnorm = objective.scaled_gradient(g);
      return last_gnorm <= problem_.tolerance;
    };
    callbacks.after_step = [&](const Eigen::VectorXd& xs, double f, const Eigen::VectorXd& g) {
      ++status.iteration;
      // An unstable equilibrium (a closed bubble under pressure control) runs away: stop and keep
      // the state before the step that crossed the bound.
      if (objective.values().area > kDivergenceFactor * initial_area) {
        reason = StopReason::NumericalFailure;
        std::ostringstream os;
        os << "diverged: the area grew from " << initial_area << " to "
           << objective.values().area << " (the shape control has no stable equilibrium here)";
        message = os.str();
        stop = diverged = true;
        return false;
      }
      last_gnorm = objective.scaled_gradient(g);
      if (!xs.allFinite() || !std::isfinite(f)) return true;  // never stream a NaN (cannot happen:
                                                              // L-BFGS accepts finite values only)
      if (volume_mode) t_ = objective.stationary_t_last(xs);
      model_.mesh.x = xs;
      fill_status(f);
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
      if (volume_mode) t_ = objective.stationary_t(x);
      fill_status(f);
    }
    if (stop) break;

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
      const auto edit = [&](int count, remesh::DensityOptions::EdgeSet edges, int curve) {
        remesh::DensityOptions step;
        const int now = model_.mesh.num_vertices();
        step.max_change_fraction = (std::abs(count) + 0.5) / now;
        step.target_edge_length = h;
        step.split_ratio = count > 0 ? 1.0 : 4.0 / 3.0;
        step.collapse_ratio = count > 0 ? 0.5 : 1.0;
        step.splits = count > 0;
        step.collapses = count < 0;
        step.edges = edges;
        step.boundary_curve = curve;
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
            if (on_curve[c] > 0) wanted_total += model_.curves[c].length() / h;
          // At most half the vertices on boundaries, as the initial meshes have it.
          const double scale = wanted_total > 0.5 * n ? 0.5 * n / wanted_total : 1.0;
          for (std::size_t c = 0; c < model_.curves.size() && density_on; ++c) {
            if (on_curve[c] < 3) continue;
            const double want = std::max(3.0, scale * model_.curves[c].length() / h);
            const int gap = static_cast<int>(std::lround(want)) - on_curve[c];
            if (std::abs(gap) >= 1 && std::abs(gap) > options_.boundary_band * want)
              edit(budget(gap, on_curve[c]), remesh::DensityOptions::EdgeSet::Boundary,
                   static_cast<int>(c));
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
    const remesh::FlipReport fr = remesh::delaunay_flip_pass(model_);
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
    if (!model_.is_cluster()) {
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
    const bool topology_changed = fr.topology_changed() || bridged;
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
      x = model_.mesh.x;  // vertices were added or removed: the next round starts from here
      status.vertices = model_.mesh.num_vertices();
      status.faces = model_.mesh.num_faces();
      status.components = build_topology(model_.mesh).components;
    }

    bool t_moved = false;
    if (control.kind == Control::Kind::Pressure) {
      const double t_new = t_for_pressure(form, control.value, status.area, status.ecvt);
      t_moved = std::abs(t_new - t_) > 1e-9 * std::max(1e-12, std::abs(t_new));
      t_ = t_new;
    }
    const bool converged_round = lr.status == optim::LbfgsStatus::Converged;
    if (continuing) continue;
    if (fr.flips == 0 && !t_moved && !topology_changed && !density_changed) {
      if (converged_round) {
        reason = StopReason::Converged;
        std::ostringstream os;
        os << "converged: gradient " << status.grad_norm << " <= " << problem_.tolerance
           << ", no flips";
        message = os.str();
        break;
      }
      if (lr.status == optim::LbfgsStatus::LineSearchFailed && ++stalled_rounds >= 2) {
        reason = StopReason::Stalled;
        std::ostringstream os;
        os << "stalled: the line search made no progress at gradient " << status.grad_norm
           << " (tolerance " << problem_.tolerance << ")";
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
    CmcObjective final_obj(model_, form, volume_mode, volume_target, t_);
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
    status.seconds = elapsed();
    status.vertices = model_.mesh.num_vertices();
    status.faces = model_.mesh.num_faces();
    status.components = build_topology(model_.mesh).components;
    result.pressure_measured = final_obj.measured_pressure(model_.mesh.x);
  }

  // The polish (METHOD.md section 6): only from a converged CVT-CMC state, whose tangential
  // distribution it keeps. It works on a copy and only a finite result replaces the model, so a
  // failure leaves the converged state as the result.
  if (problem_.polish && reason == StopReason::Converged) {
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
        CmcObjective after(model_, form, false, 0.0, t_);
        result.pressure_measured = after.measured_pressure(model_.mesh.x);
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
  result.model = model_;
  result.status = status;
  result.reason = reason;
  result.message = message;
  result.events = events_;
  return result;
}

}  // namespace plateau::engine
