#include "plateau/engine/polish.hpp"

#include "energy/objective.hpp"
#include "energy/terms/area_term.hpp"
#include "energy/terms/term_sum.hpp"
#include "energy/terms/volume_term.hpp"
#include "optim/lbfgs.hpp"
#include "plateau/engine/errors.hpp"
#include "plateau/engine/quality.hpp"

#include <Eigen/SparseCholesky>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

namespace plateau::engine {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Newton steps of the volume retraction, and its tolerance relative to the volume scale.
constexpr int kVolumeNewtonSteps = 20;
constexpr double kVolumeTolerance = 1e-14;
constexpr double kVolumeAccept = 1e-12;
// Below this many faces the OpenMP fork/join of the angle check costs more than it saves.
constexpr int kParallelFaces = 4000;
// Consecutive L-BFGS steps without a decrease above round-off that end a pass.
constexpr int kFlatSteps = 3;
constexpr double kAngleSlackDeg = 1e-7;

enum class Condition { Volume, Pressure };

double mean_edge_length(const Mesh& mesh) {
  double sum = 0.0;
  for (const Face& t : mesh.faces)
    for (int k = 0; k < 3; ++k) sum += (mesh.point(t[k]) - mesh.point(t[(k + 1) % 3])).norm();
  return mesh.faces.empty() ? 1.0 : sum / (3.0 * mesh.num_faces());
}

// Vertices the polish may move: Free, on faces, and on no boundary or non-manifold edge (the
// area-weighted normal means nothing there, and an open edge's vertex would leave its curve).
// Contact-line vertices on a plane support move too, along the plane's conormal to the contact
// line (a free boundary's natural condition, the contact angle, is part of the stationarity),
// listed with their boundary neighbours (prev, next); interior ones carry {-1, -1}.
struct Movable {
  std::vector<int> vertices;
  std::vector<std::array<int, 2>> along;
};

Movable movable_vertices(const Model& model, const Topology& topo) {
  const int n = model.mesh.num_vertices();
  std::vector<char> held(n, 0), non_manifold(n, 0);
  std::vector<std::array<int, 2>> along(n, {-1, -1});
  for (const BoundaryHalfedge& h : topo.boundary) {
    held[h.from] = held[h.to] = 1;
    along[h.from][1] = h.to;
    along[h.to][0] = h.from;
  }
  for (int e = 0; e < topo.num_edges(); ++e)
    if (topo.edge_valence(e) > 2) non_manifold[topo.edges[e][0]] = non_manifold[topo.edges[e][1]] = 1;
  Movable movable;
  for (int v = 0; v < n; ++v) {
    if (non_manifold[v] || topo.vertex_face_offsets[v + 1] == topo.vertex_face_offsets[v]) continue;
    const VertexConstraint& c = model.constraints[v];
    if (!held[v] && c.kind == VertexKind::Free) {
      movable.vertices.push_back(v);
      movable.along.push_back({-1, -1});
    } else if (held[v] && c.kind == VertexKind::OnSurface && along[v][0] >= 0 && along[v][1] >= 0 &&
               model.surfaces[c.surface].kind() == Surface::Kind::Plane) {
      movable.vertices.push_back(v);
      movable.along.push_back(along[v]);
    }
  }
  return movable;
}

// A - p Vol (or A under Vol = V) as a function of the normal offsets s_k of the movable vertices
// v_k: x(s) = x0 + sum_k s_k n_k e_{v_k}. Its gradient is the chain rule
// df/ds_k = n_k . (grad A - p grad Vol)_{v_k}; the volume condition is a projection of that
// gradient onto q_k = n_k . (grad Vol)_{v_k} and a Newton retraction along q (docs/METHOD.md section 6).
class NormalOffsetProblem final : public optim::ProjectedProblem {
 public:
  NormalOffsetProblem(const Model& model, const Topology& topo, Movable movable,
                      Condition condition, double pressure, double volume, double angle_floor_deg,
                      double step_cap, double max_displacement)
      : faces_(model.mesh.faces),
        topo_(topo),
        assembler_(model),
        movable_(std::move(movable.vertices)),
        along_(std::move(movable.along)),
        surfaces_(model.surfaces),
        constraints_(model.constraints),
        condition_(condition),
        pressure_(pressure),
        target_volume_(volume),
        step_cap_(step_cap),
        max_displacement_(max_displacement) {
    const int n3 = static_cast<int>(model.mesh.x.size());
    const int k = static_cast<int>(movable_.size());
    x0_.resize(n3);
    x_.resize(n3);
    grad_area_.resize(n3);
    grad_volume_.resize(n3);
    normals_.resize(3 * k);
    shares_.resize(k);
    q_.resize(k);
    q_at_.resize(k);
    // A hair below the floor, so that a face sitting exactly on it (the pre-polish minimum, with
    // max_angle_drop_deg = 0) passes despite the round-off between this test and angle_stats.
    const double c = std::cos((angle_floor_deg - kAngleSlackDeg) * kPi / 180.0);
    cos2_floor_ = c * c;
    // Only faces touching a movable vertex can change their angles.
    std::vector<char> moves(model.mesh.num_vertices(), 0);
    for (int v : movable_) moves[v] = 1;
    for (int f = 0; f < model.mesh.num_faces(); ++f) {
      const Face& t = faces_[f];
      if (moves[t[0]] || moves[t[1]] || moves[t[2]]) guarded_faces_.push_back(f);
    }
  }

  int size() const { return static_cast<int>(movable_.size()); }

  // Freezes the normals and vertex area shares at x (the start of an outer pass).
  void begin_pass(const Eigen::VectorXd& x) {
    x0_ = x;
    for (int k = 0; k < size(); ++k) {
      const int v = movable_[k];
      Vec3 normal = Vec3::Zero();
      double area = 0.0;
      for (int i = topo_.vertex_face_offsets[v]; i < topo_.vertex_face_offsets[v + 1]; ++i) {
        const Face& t = faces_[topo_.vertex_face_list[i][0]];
        const Vec3 a = x.segment<3>(3 * t[0]);
        const Vec3 cross = (x.segment<3>(3 * t[1]) - a).cross(x.segment<3>(3 * t[2]) - a);
        normal += cross;  // 2 S_T n_T
        area += cross.norm() / 6.0;
      }
      if (along_[k][0] >= 0) {
        // In the support plane, across the contact line.
        const Vec3 ns = surfaces_[constraints_[v].surface].normal_at(x.segment<3>(3 * v));
        normal = ns.cross(x.segment<3>(3 * along_[k][1]) - x.segment<3>(3 * along_[k][0]));
      }
      const double len = normal.norm();
      normals_.segment<3>(3 * k) = len > 0.0 ? Vec3(normal / len) : Vec3::Zero();
      shares_[k] = area;
    }
    q_valid_ = false;
  }

  // The positions x(s); the reference stays valid until the next call into the problem.
  const Eigen::VectorXd& positions(const Eigen::VectorXd& s) {
    x_ = x0_;
    for (int k = 0; k < size(); ++k)
      x_.segment<3>(3 * movable_[k]) += s[k] * normals_.segment<3>(3 * k);
    return x_;
  }

  double evaluate(const Eigen::VectorXd& s, Eigen::VectorXd& g) override {
    // A NaN makes the line search back off: the displacement bound and the angle floor are hard.
    if (guards_ && s.size() > 0 && s.cwiseAbs().maxCoeff() > max_displacement_) return kNaN;
    positions(s);
    if (guards_ && !angles_above_floor(x_)) return kNaN;
    values_ = assembler_.evaluate(x_, {nullptr, &grad_volume_, &grad_area_, false});
    for (int k = 0; k < size(); ++k) {
      const Vec3 n = normals_.segment<3>(3 * k);
      const int v = movable_[k];
      const double ga = n.dot(grad_area_.segment<3>(3 * v));
      q_[k] = n.dot(grad_volume_.segment<3>(3 * v));
      g[k] = condition_ == Condition::Pressure ? ga - pressure_ * q_[k] : ga;
    }
    q_at_ = s;
    q_valid_ = true;
    return condition_ == Condition::Pressure ? values_.area - pressure_ * values_.volume
                                             : values_.area;
  }

  void project_gradient(const Eigen::VectorXd& s, Eigen::VectorXd& g) override {
    if (condition_ != Condition::Volume) return;
    ensure_volume_gradient(s);
    const double qq = q_.squaredNorm();
    if (qq > 0.0) g.noalias() -= (g.dot(q_) / qq) * q_;
  }

  bool retract(Eigen::VectorXd& s) override {
    if (!s.allFinite()) return false;
    if (condition_ != Condition::Volume) return true;
    // Newton on Vol(s) = V along q = dVol/ds: Vol(s + a q) = Vol + a |q|^2 + O(a^2).
    for (int it = 0; it < kVolumeNewtonSteps; ++it) {
      const double volume = volume_and_gradient(s);
      const double err = target_volume_ - volume;
      if (std::abs(err) <= kVolumeTolerance * volume_scale_) return true;
      const double qq = q_.squaredNorm();
      if (!(qq > 0.0) || !std::isfinite(qq)) return false;
      s.noalias() += (err / qq) * q_;
      q_valid_ = false;
    }
    const double volume = volume_and_gradient(s);
    return std::abs(target_volume_ - volume) <= kVolumeAccept * volume_scale_ && s.allFinite();
  }

  double max_step(const Eigen::VectorXd& d) override {
    const double dmax = d.size() > 0 ? d.cwiseAbs().maxCoeff() : 0.0;
    return dmax > 0.0 ? step_cap_ / dmax : 1.0;
  }

  // max_k |g_k| / a_k for a projected gradient g: |2H - p| per vertex, units 1/length.
  double residual(const Eigen::VectorXd& g) const {
    double worst = 0.0;
    for (int k = 0; k < size(); ++k)
      if (shares_[k] > 0.0) worst = std::max(worst, std::abs(g[k]) / shares_[k]);
    return worst;
  }

  // The pressure of the condition, or for the volume condition the least-squares multiplier
  // <dA/ds, q> / |q|^2 at the last evaluate() (exact at a constrained stationary point).
  double pressure(const Eigen::VectorXd& g_unprojected) const {
    if (condition_ == Condition::Pressure) return pressure_;
    const double qq = q_.squaredNorm();
    return qq > 0.0 ? g_unprojected.dot(q_) / qq : 0.0;
  }

  void set_volume_scale(double scale) { volume_scale_ = scale; }
  double volume_scale() const { return volume_scale_; }
  Condition condition() const { return condition_; }
  double target_volume() const { return target_volume_; }
  double fixed_pressure() const { return pressure_; }
  const std::vector<int>& movable() const { return movable_; }
  /// dVol/ds at the last evaluation, and the vertex area shares of the pass.
  const Eigen::VectorXd& volume_gradient() const { return q_; }
  const Eigen::VectorXd& shares() const { return shares_; }
  /// The pass's directions as a 3N vector (zero rows for held vertices).
  void directions(Eigen::VectorXd& dirs) const {
    dirs.setZero(x0_.size());
    for (int k = 0; k < size(); ++k) dirs.segment<3>(3 * movable_[k]) = normals_.segment<3>(3 * k);
  }
  /// Whether the angle guard passes at positions x.
  bool angles_ok(const Eigen::VectorXd& x) const { return angles_above_floor(x); }
  // Measurements evaluate without the guards (they constrain steps, not states).
  void set_guards(bool on) { guards_ = on; }
  const energy::EnergyValues& values() const { return values_; }

 private:
  // Smallest angle of every guarded face at or above the floor: angle < floor exactly when
  // u.v > 0 and (u.v)^2 > cos^2(floor) |u|^2 |v|^2 for the corner's edge vectors u, v.
  bool angles_above_floor(const Eigen::VectorXd& x) const {
    const int m = static_cast<int>(guarded_faces_.size());
    int bad = 0;
#pragma omp parallel for schedule(static) reduction(+ : bad) if (m >= kParallelFaces)
    for (int i = 0; i < m; ++i) {
      const Face& t = faces_[guarded_faces_[i]];
      const Vec3 a = x.segment<3>(3 * t[0]), b = x.segment<3>(3 * t[1]),
                 c = x.segment<3>(3 * t[2]);
      const Vec3 ab = b - a, bc = c - b, ca = a - c;
      const double lab = ab.squaredNorm(), lbc = bc.squaredNorm(), lca = ca.squaredNorm();
      const double da = -ab.dot(ca), db = -bc.dot(ab), dc = -ca.dot(bc);
      const bool sharp = (da > 0.0 && da * da > cos2_floor_ * lab * lca) ||
                         (db > 0.0 && db * db > cos2_floor_ * lab * lbc) ||
                         (dc > 0.0 && dc * dc > cos2_floor_ * lbc * lca) ||
                         !(lab > 0.0 && lbc > 0.0 && lca > 0.0);
      bad += sharp ? 1 : 0;
    }
    return bad == 0;
  }

  double volume_and_gradient(const Eigen::VectorXd& s) {
    positions(s);
    const energy::EnergyValues v =
        assembler_.evaluate(x_, {nullptr, &grad_volume_, nullptr, false});
    for (int k = 0; k < size(); ++k)
      q_[k] = normals_.segment<3>(3 * k).dot(grad_volume_.segment<3>(3 * movable_[k]));
    q_at_ = s;
    q_valid_ = true;
    return v.volume;
  }

  void ensure_volume_gradient(const Eigen::VectorXd& s) {
    if (q_valid_ && q_at_ == s) return;
    volume_and_gradient(s);
  }

  const std::vector<Face>& faces_;
  const Topology& topo_;
  energy::Assembler assembler_;
  std::vector<int> movable_;
  std::vector<std::array<int, 2>> along_;
  std::vector<Surface> surfaces_;
  std::vector<VertexConstraint> constraints_;
  std::vector<int> guarded_faces_;
  Condition condition_;
  double pressure_;
  double target_volume_;
  double volume_scale_ = 1.0;
  double step_cap_;
  double max_displacement_;
  double cos2_floor_ = 0.0;
  Eigen::VectorXd x0_, x_, grad_area_, grad_volume_, normals_, shares_, q_, q_at_;
  bool q_valid_ = false;
  bool guards_ = true;
  energy::EnergyValues values_;
};

struct RunEnd {
  bool guard = false;     // the line search met a guard or made no progress
  bool limit = false;     // the iteration limit
  bool singular = false;  // no usable Newton step (the shifted system stayed singular)
  bool stalled = false;   // the residual stopped falling
  bool unstable = false;  // the last Newton system needed a shift: no minimum near this state
};

// The L-BFGS polish: per pass, normals frozen, L-BFGS on the offsets with the volume condition
// as a projection and retraction (kept for comparison; PolishMethod::Lbfgs).
void run_lbfgs(NormalOffsetProblem& problem, Mesh& mesh, const PolishOptions& options,
               double length_scale, PolishResult& result, RunEnd& end) {
  Eigen::VectorXd s = Eigen::VectorXd::Zero(problem.size());
  Eigen::VectorXd g(problem.size());
  optim::LbfgsOptions lopt;
  lopt.memory = options.lbfgs_memory;
  optim::LbfgsCallbacks callbacks;
  double pass_residual = 0.0;
  callbacks.converged = [&](const Eigen::VectorXd&, double, const Eigen::VectorXd& gp) {
    pass_residual = problem.residual(gp) * length_scale;
    return pass_residual <= options.tolerance;
  };
  // Near the optimum the decrease of f falls below its round-off (about 1e-16 |f|, reached near a
  // scaled residual of 1e-6): the Armijo search then accepts steps that change nothing. Stop there.
  int flat_steps = 0;
  double f_last = 0.0;
  int pass_iterations = 0;
  callbacks.after_step = [&](const Eigen::VectorXd& sp, double f, const Eigen::VectorXd& gp) {
    ++pass_iterations;
    if (options.progress) {
      const Eigen::VectorXd& xp = problem.positions(sp);
      if (xp.allFinite() &&
          !options.progress(xp, result.iterations + pass_iterations,
                            problem.residual(gp) * length_scale)) {
        result.stopped = true;
        return false;
      }
    }
    const double noise = 64.0 * std::numeric_limits<double>::epsilon() * std::abs(f);
    flat_steps = f_last - f <= noise ? flat_steps + 1 : 0;
    f_last = f;
    return flat_steps < kFlatSteps;
  };
  optim::LbfgsStatus last_status = optim::LbfgsStatus::Converged;
  for (int pass = 0; pass < options.max_passes; ++pass) {
    const int remaining = options.max_iterations - result.iterations;
    if (remaining <= 0) break;
    lopt.max_iterations = remaining;
    optim::Lbfgs lbfgs(lopt);
    problem.begin_pass(mesh.x);
    s.setZero();
    f_last = std::numeric_limits<double>::infinity();
    flat_steps = 0;
    pass_iterations = 0;
    const optim::LbfgsResult lr = lbfgs.minimize(problem, s, callbacks);
    ++result.passes;
    result.iterations += lr.iterations;
    last_status = lr.status;
    // L-BFGS keeps the best accepted point, which passed every guard; a failed first retraction
    // leaves s unusable, so only a finite, evaluable s replaces the positions.
    if (!problem.retract(s) || !std::isfinite(problem.evaluate(s, g))) break;
    mesh.x = problem.positions(s);
    if (lr.status == optim::LbfgsStatus::Converged && lr.iterations == 0) {
      break;  // converged in the normals of this very state: nothing more to gain
    }
    if (lr.status == optim::LbfgsStatus::LineSearchFailed) break;  // a guard is active
    if (result.stopped) break;
  }

  end.guard = last_status == optim::LbfgsStatus::LineSearchFailed;
  end.limit = result.iterations >= options.max_iterations;
}

// The Newton polish. Every iteration takes the normals of its start state (x = x0 + s n) and
// solves the sparse symmetric system of area - p Vol in the offsets s:
//   pressure: K ds = -g,                        g_k = n_k . (grad A - p grad Vol)
//   volume:   [K q; q^T 0] [ds; -p'] = -[g; V - V0],  g_k = n_k . grad A, q_k = n_k . grad Vol
// with K_kl = n_k^T (H_A - p H_V)_kl n_l (energy::ReducedHessian over AreaTerm and VolumeTerm,
// both exact), factored once per iteration by SimplicialLDLT (pattern analysed once); the volume
// case solves K y1 = g, K y2 = q and takes the one multiplier from the Schur complement,
// p' = (V0 - V + q.y1) / q.y2, ds = p' y2 - y1. The step must be a descent step of a minimum:
// pressure: K positive definite (no negative pivot of D); volume: K positive definite on
// q-orthogonal offsets, which by the inertia of the KKT matrix (Haynsworth) means exactly one of
// "a negative pivot" and "q.y2 > 0" (docs/METHOD.md section 10: a cap past the hemisphere has index 1 under
// fixed pressure and 0 under fixed volume). Otherwise K + mu M (M the vertex area shares) with
// mu raised by decades. The line search backtracks on the polish's own merit (A - p Vol, or A
// after the volume retraction) under the angle guard and the displacement bound.
void run_newton(NormalOffsetProblem& problem, const Model& model, Mesh& mesh,
                const PolishOptions& options, double edge, double area, double length_scale,
                PolishResult& result, RunEnd& end) {
  constexpr int kShifts = 9;        // mu = mu0 10^(j - 3), j = 0 .. kShifts - 1
  constexpr int kBacktracks = 30;
  constexpr double kArmijo = 1e-4;
  constexpr int kStallSteps = 3;    // steps without a 10 % residual drop that end the polish
  const int n = mesh.num_vertices();
  const int k = problem.size();
  const bool volume = problem.condition() == Condition::Volume;
  std::vector<int> unknown(n, -1);
  for (int i = 0; i < k; ++i) unknown[problem.movable()[i]] = i;
  energy::TermSum sum(n);
  sum.add(std::make_unique<energy::AreaTerm>(mesh), 1.0);
  const int volume_term = sum.add(std::make_unique<energy::VolumeTerm>(model), 0.0);
  energy::ReducedHessian reduced(sum, unknown, k);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
  bool analysed = false;
  Eigen::SparseMatrix<double> shifted;
  std::vector<int> diagonal;
  Eigen::VectorXd s(k), g(k), gp(k), gt(k), ds(k), y1(k), y2(k), dirs, trial(k);
  const Eigen::VectorXd x_input = mesh.x;
  const double max_disp = options.max_displacement_edges * edge;
  const double step_cap = options.newton_max_step_edges * edge;
  // Shift scale: K u = lambda M u has eigenvalues of order 1/length^2; the closed sphere's unstable
  // mode under fixed pressure is -2/R^2 = -8 pi / A, below mu0 10^1.
  const double mu0 = 16.0 / area;

  // Volume condition: start on Vol = V0.
  problem.begin_pass(mesh.x);
  if (volume) {
    s.setZero();
    if (!problem.retract(s)) {
      end.singular = true;
      return;
    }
    mesh.x = problem.positions(s);
  }
  const auto within_bound = [&](const Eigen::VectorXd& x) {
    for (int v : problem.movable())
      if ((x.segment<3>(3 * v) - x_input.segment<3>(3 * v)).squaredNorm() > max_disp * max_disp)
        return false;
    return true;
  };
  const auto projected_residual = [&](const Eigen::VectorXd& grad) {
    gp = grad;
    if (volume) {
      const Eigen::VectorXd& q = problem.volume_gradient();
      const double qq = q.squaredNorm();
      if (qq > 0.0) gp.noalias() -= (gp.dot(q) / qq) * q;
    }
    return problem.residual(gp) * length_scale;
  };

  double best = std::numeric_limits<double>::infinity();
  int stall = 0;
  bool guarded = false;  // the last line search had a trial refused by a guard
  while (true) {
    problem.begin_pass(mesh.x);
    s.setZero();
    problem.set_guards(false);
    const double f0 = problem.evaluate(s, g);
    problem.set_guards(true);
    if (!std::isfinite(f0) || !g.allFinite()) {
      end.singular = true;
      return;
    }
    const double res = projected_residual(g);
    if (res <= options.tolerance) return;
    if (result.iterations >= options.max_newton_iterations) {
      end.limit = true;
      return;
    }
    stall = res < 0.9 * best ? 0 : stall + 1;
    best = std::min(best, res);
    if (stall >= kStallSteps) {
      (guarded ? end.guard : end.stalled) = true;
      return;
    }
    const Eigen::VectorXd q = problem.volume_gradient();
    const double p = volume ? problem.pressure(g) : problem.fixed_pressure();
    const double volume_now = problem.values().volume;

    sum.set_weight(volume_term, -p);
    problem.directions(dirs);
    const Eigen::SparseMatrix<double>& K =
        reduced.assemble(sum, mesh.x, dirs, energy::HessianKind::Exact);
    if (diagonal.empty()) {
      diagonal.resize(k);
      for (int i = 0; i < k; ++i) {
        const int* rows = K.innerIndexPtr();
        const int* at = std::lower_bound(rows + K.outerIndexPtr()[i], rows + K.outerIndexPtr()[i + 1], i);
        diagonal[i] = static_cast<int>(at - rows);
      }
    }
    bool ok = false;
    double slope = 0.0;
    int j = 0;
    for (; j < kShifts && !ok; ++j) {
      const double mu = j == 0 ? 0.0 : mu0 * std::pow(10.0, j - 4);
      shifted = K;
      for (int i = 0; i < k; ++i) shifted.valuePtr()[diagonal[i]] += mu * problem.shares()[i];
      if (!analysed) {
        ldlt.analyzePattern(shifted);
        analysed = true;
      }
      ldlt.factorize(shifted);
      if (ldlt.info() != Eigen::Success) continue;
      const Eigen::VectorXd& D = ldlt.vectorD();
      const double dmax = D.cwiseAbs().maxCoeff();
      int negative = 0;
      bool tiny = false;
      for (int i = 0; i < k; ++i) {
        negative += D[i] < 0.0 ? 1 : 0;
        tiny = tiny || !(std::abs(D[i]) > 1e-14 * dmax);
      }
      if (tiny) continue;
      if (volume) {
        y1 = ldlt.solve(g);
        y2 = ldlt.solve(q);
        const double qy2 = q.dot(y2);
        if (negative + (qy2 > 0.0 ? 1 : 0) != 1 || !(std::abs(qy2) > 0.0)) continue;
        const double multiplier = (problem.target_volume() - volume_now + q.dot(y1)) / qy2;
        ds = multiplier * y2 - y1;
      } else {
        if (negative > 0) continue;
        ds = -ldlt.solve(g);
      }
      slope = g.dot(ds);
      ok = ds.allFinite() && slope < 0.0;
    }
    end.unstable = j > 1;  // the unshifted system was not that of a minimum
    if (!ok) {
      end.singular = true;
      return;
    }

    const double dmax = ds.cwiseAbs().maxCoeff();
    double alpha = dmax > step_cap ? step_cap / dmax : 1.0;
    const double noise = 64.0 * std::numeric_limits<double>::epsilon() * std::abs(f0);
    bool accepted = false;
    guarded = false;
    double ft = 0.0;
    for (int b = 0; b < kBacktracks && !accepted; ++b, alpha *= 0.5) {
      trial = alpha * ds;
      if (volume && !problem.retract(trial)) continue;
      if (!within_bound(problem.positions(trial))) {
        guarded = true;
        continue;
      }
      ft = problem.evaluate(trial, gt);  // NaN when a guard fails
      guarded = guarded || !std::isfinite(ft);
      accepted = std::isfinite(ft) && ft <= f0 + kArmijo * alpha * slope + noise;
    }
    if (!accepted) {
      end.guard = true;
      return;
    }
    mesh.x = problem.positions(trial);
    ++result.iterations;
    ++result.passes;
    if (options.progress && !options.progress(mesh.x, result.iterations, projected_residual(gt))) {
      result.stopped = true;
      return;
    }
  }
}

}  // namespace

PolishResult polish(Model& model, const Control& control, const PolishOptions& options) {
  check_model(model);
  Mesh& mesh = model.mesh;
  if (mesh.num_faces() == 0) throw InvalidInput("mesh", "has no faces");
  if (options.max_passes < 1) throw InvalidInput("max_passes", "must be at least 1");
  if (!(options.tolerance > 0.0)) throw InvalidInput("tolerance", "must be positive");

  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Face& t = mesh.faces[f];
    const Vec3 a = mesh.point(t[0]);
    const Vec3 u = mesh.point(t[1]) - a, v = mesh.point(t[2]) - a;
    // Relative test: a face whose area is round-off of its edge lengths is degenerate.
    if (!(u.cross(v).norm() > 1e-12 * (u.squaredNorm() + v.squaredNorm())))
      throw InvalidInput("face " + std::to_string(f), "has zero area");
  }

  PolishResult result;
  const Topology topo = build_topology(mesh);
  const AngleStats angles_before = angle_stats(mesh);
  result.min_angle_before_deg = angles_before.min_angle_deg;
  // Lose at most max_angle_drop_deg, and never cross min_angle_floor_deg from above.
  const double pre = angles_before.min_angle_deg;
  const double dropped = std::max(0.0, pre - options.max_angle_drop_deg);
  result.angle_floor_deg =
      pre >= options.min_angle_floor_deg ? std::max(options.min_angle_floor_deg, dropped) : dropped;

  energy::Assembler probe(model);
  const energy::EnergyValues before = probe.evaluate(mesh.x, {nullptr, nullptr, nullptr, false});
  result.area_before = before.area;
  result.volume_before = before.volume;
  if (!std::isfinite(before.area) || !std::isfinite(before.volume) || !(before.area > 0.0))
    throw InvalidInput("mesh", "non-finite or zero area");

  // The condition (see polish.hpp for why a t-run holds its volume).
  Condition condition = Condition::Volume;
  double pressure = 0.0;
  double volume = before.volume;
  switch (control.kind) {
    case Control::Kind::Volume: volume = control.value; break;
    case Control::Kind::Pressure:
      condition = Condition::Pressure;
      pressure = control.value;
      break;
    case Control::Kind::T:
      if (control.value == 0.0) condition = Condition::Pressure;
      break;
    case Control::Kind::TAuto: break;
  }

  const double edge = mean_edge_length(mesh);
  NormalOffsetProblem problem(model, topo, movable_vertices(model, topo), condition, pressure,
                              volume, result.angle_floor_deg, options.max_step_edges * edge,
                              options.max_displacement_edges * edge);
  // Natural volume scale: the volume of the sphere with this area, A^(3/2) / (6 sqrt(pi)).
  problem.set_volume_scale(
      std::max(std::abs(volume), std::pow(before.area, 1.5) / (6.0 * std::sqrt(kPi))));
  const double length_scale = std::sqrt(before.area);

  const Eigen::VectorXd x_input = mesh.x;
  Eigen::VectorXd s = Eigen::VectorXd::Zero(problem.size());
  Eigen::VectorXd g(problem.size());

  // Residual and pressure at the positions x with normals frozen there.
  const auto measure = [&](const Eigen::VectorXd& x, double& res, double& p) {
    problem.begin_pass(x);
    s.setZero();
    problem.set_guards(false);
    const double f = problem.evaluate(s, g);
    problem.set_guards(true);
    if (!std::isfinite(f) || !g.allFinite()) return false;
    p = problem.pressure(g);
    problem.project_gradient(s, g);
    res = problem.residual(g);
    return true;
  };

  if (problem.size() == 0) {
    result.area_after = before.area;
    result.volume_after = before.volume;
    result.min_angle_after_deg = angles_before.min_angle_deg;
    result.converged = true;
    result.message = "no movable vertex";
    return result;
  }
  if (!measure(mesh.x, result.residual_before, result.pressure))
    throw InvalidInput("mesh", "the area gradient is not finite (degenerate faces?)");

  RunEnd end;
  if (options.method == PolishMethod::Lbfgs) {
    run_lbfgs(problem, mesh, options, length_scale, result, end);
  } else {
    run_newton(problem, model, mesh, options, edge, before.area, length_scale, result, end);
  }

  if (!mesh.x.allFinite()) {  // cannot happen by construction; never let a NaN out
    mesh.x = x_input;
    throw NumericalFailure("polish: non-finite positions");
  }

  // Final metrics with the normals of the final state. A run that ends worse than it started (an
  // unstable equilibrium ran into the displacement bound) gives the input back.
  measure(mesh.x, result.residual, result.pressure);
  bool restored = false;
  if (result.residual * length_scale > options.tolerance &&
      (!(result.residual < result.residual_before) || end.unstable)) {
    mesh.x = x_input;
    measure(mesh.x, result.residual, result.pressure);
    restored = true;
  }
  result.area_after = problem.values().area;
  result.volume_after = problem.values().volume;
  result.scaled_residual = result.residual * length_scale;
  result.min_angle_after_deg = angle_stats(mesh).min_angle_deg;
  for (int v = 0; v < mesh.num_vertices(); ++v)
    result.max_displacement =
        std::max(result.max_displacement, (mesh.point(v) - x_input.segment<3>(3 * v)).norm());
  result.converged = result.scaled_residual <= options.tolerance;

  std::ostringstream os;
  if (result.stopped) {
    os << "stopped by the caller at residual " << result.scaled_residual;
  } else if (restored && end.unstable) {
    os << "not converged (residual " << result.residual_before * length_scale
       << " at the input), input kept: the Newton system has no minimum here, an unstable "
          "equilibrium (fixed pressure on a closed bubble or past a cap's hemisphere)";
  } else if (restored) {
    os << "no improvement on the input's residual " << result.residual_before * length_scale
       << ", input kept: every step met a guard, or an unstable equilibrium (fixed pressure on a "
          "closed bubble or past a cap's hemisphere) ran into the displacement bound";
  } else if (result.converged) {
    os << "converged: residual " << result.scaled_residual << " <= " << options.tolerance;
  } else if (end.guard) {
    os << "stopped at residual " << result.scaled_residual
       << ": the line search met a guard (angle floor " << result.angle_floor_deg
       << " deg or displacement bound) or made no progress";
  } else if (end.limit) {
    os << "iteration limit at residual " << result.scaled_residual;
  } else if (end.singular) {
    os << "stopped at residual " << result.scaled_residual
       << ": no descent step (the Newton system stayed singular under every shift)";
  } else if (end.stalled) {
    os << "stopped at residual " << result.scaled_residual << ": the residual stopped falling";
  } else {
    os << "pass limit at residual " << result.scaled_residual;
  }
  if (options.method == PolishMethod::Lbfgs)
    os << " (L-BFGS: " << result.passes << " passes, " << result.iterations << " iterations)";
  else
    os << " (Newton: " << result.iterations << " iterations)";
  result.message = os.str();
  return result;
}

}  // namespace plateau::engine
