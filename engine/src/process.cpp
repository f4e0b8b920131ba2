#include "plateau/engine/process.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/warm_start.hpp"

#include <algorithm>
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
  ProcessResult out;
  std::vector<SolverEvent> events;
  int iterations_before = 0;
  Model model = std::move(initial);
  for (int step = 0; step <= steps; ++step) {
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
    // Intermediate steps are followed, not polished: only the last state is the answer.
    if (step < steps) p.polish = false;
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
    SolveResult r = solver.run(obs, cancel);
    for (SolverEvent ev : r.events) {
      ev.iteration += iterations_before;
      events.push_back(ev);
      out.step_of_event.push_back(step);
    }
    iterations_before += r.status.iteration;
    out.per_step.push_back(r.status);
    model = r.model;
    const bool go_on = r.converged();
    out.result = std::move(r);
    if (step > 0) out.steps_done = step;
    if (!go_on) break;
  }
  out.result.events = std::move(events);
  return out;
}

}  // namespace plateau::engine
