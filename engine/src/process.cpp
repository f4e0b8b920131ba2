#include "plateau/engine/process.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/warm_start.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

namespace plateau::engine {
namespace {

constexpr int kMovedSupportRoundIterations = 200;

// The curve at fraction s between a and b (same kind; polylines with equal point counts).
Curve interpolate(const Curve& a, const Curve& b, double s, int index) {
  const std::string field = "/process/to/" + std::to_string(index);
  if (a.kind() != b.kind() || a.closed() != b.closed())
    throw InvalidInput(field, "must be the same kind of curve as /boundaries/" + std::to_string(index));
  if (a.kind() == Curve::Kind::Circle) {
    const Vec3 n = (1.0 - s) * a.normal() + s * b.normal();
    if (!(n.norm() > 1e-12)) throw InvalidInput(field + "/normal", "cannot turn a ring's normal by 180 degrees");
    return Curve::circle((1.0 - s) * a.center() + s * b.center(), n,
                         (1.0 - s) * a.radius() + s * b.radius());
  }
  if (a.points().size() != b.points().size())
    throw InvalidInput(field + "/points", "needs " + std::to_string(a.points().size()) +
                                              " points, as /boundaries/" + std::to_string(index) + " has");
  std::vector<Vec3> pts(a.points().size());
  for (std::size_t i = 0; i < pts.size(); ++i) pts[i] = (1.0 - s) * a.points()[i] + s * b.points()[i];
  return Curve::polyline(std::move(pts), a.closed());
}

// The judged lowest eigenvalue of a step: under the constraint matching its control.
double judged_lowest(const StabilityResult& s) {
  const StabilityCount& c =
      s.judged_under == "fixed_volume" && s.fixed_volume ? *s.fixed_volume : s.fixed_pressure;
  return c.lowest_nonrigid;
}

std::string format(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

// Follows a branch step by step: solve(step) runs one step from the model it is given; tracks
// stability and the end of the branch (process.hpp).
template <class Step>
ProcessResult follow_branch(Model model, int steps, bool judge, AtBranchEnd at_end,
                            const std::string& parameter, const std::vector<double>& values,
                            Step&& solve_step) {
  ProcessResult out;
  out.parameter = parameter;
  std::vector<SolverEvent> events;
  int iterations_before = 0;
  int last_stable = -1;
  std::optional<SolveResult> stable_result;
  std::vector<double> stable_values, stable_lambdas;
  for (int step = 0; step <= steps; ++step) {
    SolveResult r = solve_step(step, std::move(model));
    for (SolverEvent ev : r.events) {
      ev.iteration += iterations_before;
      events.push_back(ev);
      out.step_of_event.push_back(step);
    }
    iterations_before += r.status.iteration;
    out.per_step.push_back(r.status);
    out.per_step_parameter.push_back(values[step]);
    out.per_step_converged.push_back(r.converged());
    out.per_step_stability.push_back(r.stability);
    model = r.model;
    const bool cancelled = r.reason == StopReason::Cancelled || r.reason == StopReason::TimeLimit;
    bool at_branch_end = false;
    std::string why;
    if (!judge) {
      at_branch_end = !r.converged();
    } else if (!cancelled) {
      if (!r.converged()) {
        at_branch_end = true;
        why = "the step at " + parameter + " " + format(values[step]) + " did not converge (" +
              std::string(to_string(r.reason)) + ")";
      } else if (r.polish && !r.polish->converged) {
        // The CVT-CMC energy can hold a state past the end of the area's branch (a catenoid
        // beyond the fold): the polish then finds no area equilibrium near it.
        at_branch_end = true;
        why = "the step at " + parameter + " " + format(values[step]) +
              " is no equilibrium of the area (the polish stopped at residual " +
              format(r.polish->scaled_residual) + ")";
      } else if (!r.stability) {
        at_branch_end = true;
        why = "the step at " + parameter + " " + format(values[step]) +
              " could not be analysed: " + r.stability_error;
      } else {
        const double lambda = judged_lowest(*r.stability);
        if (!r.stability->stable || !(lambda > 0.0)) {
          at_branch_end = true;
          why = "at " + parameter + " " + format(values[step]) + " the lowest eigenvalue under " +
                r.stability->judged_under + " is " + format(lambda);
        } else if (!out.branch_end) {
          stable_values.push_back(values[step]);
          stable_lambdas.push_back(lambda);
        }
      }
    }
    if (!at_branch_end && !cancelled) {
      last_stable = step;
      if (judge && !out.branch_end) stable_result = r;
    }
    const bool first_end = judge && at_branch_end && !out.branch_end;
    if (first_end) {
      out.branch_end = true;
      out.branch_end_step = step;
      if (last_stable >= 0) {
        out.last_stable_parameter = values[last_stable];
        out.branch_message = "no stable equilibrium beyond " + parameter + " " +
                             format(values[last_stable]) + ": " + why;
      } else {
        out.branch_message = "no stable equilibrium at " + parameter + " " + format(values[0]) +
                             ": " + why;
      }
      const std::size_t m = stable_lambdas.size();
      if (m >= 2 && stable_lambdas[m - 1] < stable_lambdas[m - 2]) {
        const double l1 = stable_lambdas[m - 2] * stable_lambdas[m - 2];
        const double l2 = stable_lambdas[m - 1] * stable_lambdas[m - 1];
        const double p1 = stable_values[m - 2], p2 = stable_values[m - 1];
        out.branch_end_estimate = p2 + (p2 - p1) * l2 / (l1 - l2);
      }
      if (at_end == AtBranchEnd::Continue) {
        SolverEvent ev;
        ev.kind = SolverEvent::Kind::BranchEnd;
        ev.iteration = iterations_before;
        ev.description = out.branch_message;
        ev.vertices_before = ev.vertices_after = r.status.vertices;
        events.push_back(ev);
        out.step_of_event.push_back(step);
      }
    }
    out.result = std::move(r);
    if (step > 0) out.steps_done = step;
    if (cancelled) break;
    if (judge && at_branch_end && at_end == AtBranchEnd::Stop) {
      out.stopped_at_branch_end = true;
      if (stable_result) {
        out.result = std::move(*stable_result);
        out.result.message = out.branch_message + "; the last stable state is kept (" +
                             out.result.message + ")";
      } else {
        out.result.message = out.branch_message + " (" + out.result.message + ")";
      }
      break;
    }
    if (!judge && at_branch_end) break;
  }
  // Without an end of the branch, the estimate still tells where a falling eigenvalue goes.
  if (!out.branch_end_estimate && stable_lambdas.size() >= 2) {
    const std::size_t m = stable_lambdas.size();
    if (stable_lambdas[m - 1] < stable_lambdas[m - 2]) {
      const double l1 = stable_lambdas[m - 2] * stable_lambdas[m - 2];
      const double l2 = stable_lambdas[m - 1] * stable_lambdas[m - 1];
      out.branch_end_estimate =
          stable_values[m - 1] + (stable_values[m - 1] - stable_values[m - 2]) * l2 / (l1 - l2);
    }
  }
  if (judge && out.branch_end && !out.stopped_at_branch_end && out.result.message.find(out.branch_message) == std::string::npos)
    out.result.message += "; " + out.branch_message + " (the run went on)";
  out.result.events = std::move(events);
  return out;
}

}  // namespace

ProcessResult solve_process(Model initial, const Problem& problem, const SolverOptions& options,
                            const ProcessObserver& observer, const std::atomic<bool>* cancel) {
  const int steps = problem.process ? problem.process->steps : 0;
  if (problem.process) {
    if (problem.process->to.size() != problem.boundaries.size())
      throw InvalidInput("/process/to", "needs " + std::to_string(problem.boundaries.size()) +
                                            " curves, as /boundaries has");
    if (steps < 1 || steps > 10000) throw InvalidInput("/process/steps", "must be between 1 and 10000");
    const std::vector<Surface>& supports = problem.process->supports_to;
    if (!supports.empty() && supports.size() != problem.surface_boundaries.size())
      throw InvalidInput("/process/to", "needs " + std::to_string(problem.surface_boundaries.size()) +
                                            " supports, as /boundaries has on_surface boundaries");
    if (problem.boundaries.empty() && supports.empty())
      throw InvalidInput("/process/to", "moves nothing: the problem has no curves and no supports to move");
    for (std::size_t k = 0; k < supports.size(); ++k)
      for (int step = 1; step <= steps; ++step)
        interpolate_surface(problem.surface_boundaries[k].surface, supports[k],
                            static_cast<double>(step) / steps,
                            "/process/supports_to/" + std::to_string(k));
    // Every curve of every step, before anything is solved: a ring turned by 180 degrees fails
    // only halfway, and must not end a long process there.
    for (std::size_t c = 0; c < problem.boundaries.size(); ++c) {
      const Curve& a = problem.boundaries[c];
      const Curve& b = problem.process->to[c];
      const bool ring = a.kind() == Curve::Kind::Circle && b.kind() == Curve::Kind::Circle;
      for (int step = ring ? 1 : steps; step <= steps; ++step)
        interpolate(a, b, static_cast<double>(step) / steps, static_cast<int>(c));
    }
  }
  std::vector<double> values;
  for (int step = 0; step <= steps; ++step) values.push_back(steps > 0 ? static_cast<double>(step) / steps : 0.0);
  const bool judge = problem.stability;
  const AtBranchEnd at_end = problem.process ? problem.process->at_branch_end : AtBranchEnd::Stop;
  return follow_branch(std::move(initial), steps, judge, at_end, "fraction", values,
                       [&](int step, Model model) {
    if (step > 0) {
      std::vector<Curve> curves;
      const double s = static_cast<double>(step) / steps;
      for (std::size_t c = 0; c < problem.boundaries.size(); ++c)
        curves.push_back(interpolate(problem.boundaries[c], problem.process->to[c], s, static_cast<int>(c)));
      model = with_boundaries(model, curves);
      const std::vector<Surface>& supports = problem.process->supports_to;
      if (!supports.empty()) {
        std::vector<Surface> now;
        for (std::size_t k = 0; k < supports.size(); ++k)
          now.push_back(interpolate_surface(problem.surface_boundaries[k].surface, supports[k], s,
                                            "/process/supports_to/" + std::to_string(k)));
        model = with_supports(model, now);
      }
    }
    Problem p = problem;
    // Intermediate steps are followed, not polished: only the last state is the answer. With
    // stability on every step is polished and analysed (the branch is judged at each).
    if (step < steps && !judge) p.polish = false;
    if (step < steps && !judge) p.stability = false;
    SolverOptions so = options;
    if (step > 0) so.initial_from_problem = false;  // a warm start: no coarse level
    // Moved supports change the contact lines' lengths: short rounds let the density control
    // give them their vertex counts soon (measured on a bridge pulled from h = 1.2 to 1.4 at 400
    // vertices: 3803 L-BFGS iterations with the default rounds, 429 with rounds of 200).
    if (step > 0 && !problem.process->supports_to.empty())
      so.max_round_iterations = std::min(so.max_round_iterations, kMovedSupportRoundIterations);
    Solver solver(std::move(model), p, so);
    Observer obs;
    if (observer) obs = [&](const Model& m, const IterationStatus& st) { observer(step, m, st); };
    return solver.run(obs, cancel);
  });
}

ProcessResult solve_sweep(Model initial, const Problem& problem, const SolverOptions& options,
                          const ProcessObserver& observer, const std::atomic<bool>* cancel) {
  if (!problem.sweep) throw InvalidInput("/sweep", "is missing");
  const Sweep& sw = *problem.sweep;
  if (sw.steps < 1 || sw.steps > 10000) throw InvalidInput("/sweep/steps", "must be between 1 and 10000");
  if (!std::isfinite(sw.from)) throw InvalidInput("/sweep/from", "must be finite");
  if (!std::isfinite(sw.to)) throw InvalidInput("/sweep/to", "must be finite");
  if (problem.process) throw InvalidInput("/sweep", "cannot be combined with a process");
  if (!problem.bodies.empty()) throw InvalidInput("/sweep", "is not available for bubble clusters");
  if (sw.control == Sweep::Kind::Volume && problem.boundaries.empty() &&
      problem.surface_boundaries.empty() && problem.cables.empty() && !(std::min(sw.from, sw.to) > 0.0))
    throw InvalidInput("/sweep/from", "a closed surface's volume must stay positive");
  std::vector<double> values;
  for (int k = 0; k <= sw.steps; ++k) values.push_back(sw.from + (sw.to - sw.from) * k / sw.steps);
  const char* name = sw.control == Sweep::Kind::T ? "t" : sw.control == Sweep::Kind::Pressure ? "pressure" : "volume";
  const Control::Kind kind = sw.control == Sweep::Kind::T        ? Control::Kind::T
                             : sw.control == Sweep::Kind::Pressure ? Control::Kind::Pressure
                                                                  : Control::Kind::Volume;
  return follow_branch(std::move(initial), sw.steps, true, sw.at_branch_end, name, values,
                       [&](int step, Model model) {
    Problem p = problem;
    p.sweep.reset();
    p.control = {kind, values[step]};
    p.stability = true;
    SolverOptions so = options;
    if (step > 0) so.initial_from_problem = false;  // a warm start: no coarse level
    Solver solver(std::move(model), p, so);
    Observer obs;
    if (observer) obs = [&](const Model& m, const IterationStatus& st) { observer(step, m, st); };
    return solver.run(obs, cancel);
  });
}

}  // namespace plateau::engine
