// Sweeps and the end of a branch (process.hpp: solve_sweep, solve_process with stability).
// Analytic answers (docs/METHOD.md section 8):
//  - A cap on the unit circle has pressure p = 2 / R = 4h / (1 + h^2): at most 2, at the
//    hemisphere (h = 1, V = 2 pi / 3). Under pressure control the branch of small caps ends
//    there: no equilibrium exists for p > 2, and the hemisphere's fixed-pressure eigenvalue is 0.
//    Volume control follows the whole branch, the pressure rising to 2 and falling again.
//  - Catenoid between coaxial unit rings at separation d: none exists beyond d_c = 1.3255; the
//    lowest eigenvalue of the Jacobi operator goes like sqrt(d_c - d) (a fold), so lambda^2
//    extrapolated linearly to zero predicts d_c (METHOD.md section 10: 1.3259 from 1.31 / 1.32).
#include "plateau/engine/process.hpp"

#include "plateau/engine/initial.hpp"
#include "plateau/engine/solver.hpp"

#include "support/solver_cases.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

using namespace plateau::engine;
using namespace plateau::test;

namespace {

Problem unit_circle(int vertices) {
  Problem p;
  p.boundaries = {Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 1.0)};
  p.vertices = vertices;
  return p;
}

Problem rings(double separation, int vertices) {
  Problem p;
  p.boundaries = {Curve::circle(Vec3(0, 0, separation / 2), Vec3::UnitZ(), 1.0),
                  Curve::circle(Vec3(0, 0, -separation / 2), Vec3::UnitZ(), 1.0)};
  p.vertices = vertices;
  p.control = {Control::Kind::T, 0.0};
  p.stability = true;
  return p;
}

BoundaryProcess pull_to(double separation, int steps, AtBranchEnd at_end) {
  BoundaryProcess bp;
  bp.to = {Curve::circle(Vec3(0, 0, separation / 2), Vec3::UnitZ(), 1.0),
           Curve::circle(Vec3(0, 0, -separation / 2), Vec3::UnitZ(), 1.0)};
  bp.steps = steps;
  bp.at_branch_end = at_end;
  return bp;
}

double judged(const StabilityResult& s) {
  return s.judged_under == "fixed_volume" ? s.fixed_volume->lowest_nonrigid
                                          : s.fixed_pressure.lowest_nonrigid;
}

}  // namespace

TEST_CASE("sweep: pressure 0.5 .. 2.5 on the unit circle ends at the hemisphere") {
  Problem p = unit_circle(500);
  p.sweep = Sweep{Sweep::Kind::Pressure, 0.5, 2.5, 20, AtBranchEnd::Stop};
  p.control = {Control::Kind::Pressure, 0.5};
  const ProcessResult r = solve_sweep(build_initial_model(p), p, {});
  REQUIRE(r.per_step.size() == r.per_step_converged.size());
  for (std::size_t i = 0; i < r.per_step.size(); ++i) {
    const double value = r.per_step_parameter[i];
    MESSAGE("p " << value << ": converged " << r.per_step_converged[i] << ", area "
                 << r.per_step[i].area << ", volume " << r.per_step[i].volume << ", lowest "
                 << (r.per_step_stability[i] ? judged(*r.per_step_stability[i]) : NAN));
    if (value <= 1.9 + 1e-9) CHECK(r.per_step_converged[i]);
    if (value > 2.02) CHECK_FALSE(r.per_step_converged[i]);
  }
  MESSAGE(r.result.message);
  CHECK(r.per_step_parameter.back() > 1.9 + 1e-9);  // it went to the end of the branch
  CHECK(r.branch_end);
  CHECK(r.stopped_at_branch_end);
  CHECK(r.branch_message.find("no stable equilibrium beyond pressure") == 0);
  CHECK(r.result.message.find("no stable equilibrium beyond pressure") == 0);
  // The last stable cap: converged, a cap below the hemisphere (area <= 2 pi, pressure <= 2).
  CHECK(r.result.converged());
  CHECK(r.last_stable_parameter >= 1.9 - 1e-9);
  CHECK(r.last_stable_parameter <= 2.0 + 1e-9);
  CHECK(r.result.status.area < 2.0 * 3.14159265358979 * 1.02);
  CHECK(r.result.model.mesh.x.allFinite());
}

TEST_CASE("sweep: volume 0.5 .. 4 passes the hemisphere, the pressure peaking at 2") {
  Problem p = unit_circle(500);
  p.sweep = Sweep{Sweep::Kind::Volume, 0.5, 4.0, 14, AtBranchEnd::Stop};
  p.control = {Control::Kind::Volume, 0.5};
  const ProcessResult r = solve_sweep(build_initial_model(p), p, {});
  REQUIRE(r.per_step.size() == 15);
  CHECK_FALSE(r.branch_end);
  std::vector<double> pressures;
  for (std::size_t i = 0; i < r.per_step.size(); ++i) {
    REQUIRE(r.per_step_stability[i].has_value());
    pressures.push_back(r.per_step_stability[i]->pressure);
    MESSAGE("V " << r.per_step_parameter[i] << ": p " << pressures.back() << ", fixed volume index "
                 << r.per_step_stability[i]->fixed_volume->index << ", fixed pressure index "
                 << r.per_step_stability[i]->fixed_pressure.index);
    CHECK(r.per_step_converged[i]);
    CHECK(r.per_step_stability[i]->stable);
  }
  const auto top = std::max_element(pressures.begin(), pressures.end());
  CHECK(top != pressures.begin());
  CHECK(top + 1 != pressures.end());
  CHECK(*top == doctest::Approx(2.0).epsilon(0.01));
  CHECK(pressures.back() < pressures.front() + 1.0);  // falling again past the hemisphere
  // Past the hemisphere: index 1 under fixed pressure, 0 under fixed volume.
  CHECK(r.per_step_stability.back()->fixed_pressure.index == 1);
}

TEST_CASE("process: the catenoid fold, lambda falling to zero, stop and continue") {
  // Separation 1.0 -> 1.28 in steps of 0.07, then 1.28 -> 1.35 in steps of 0.01.
  Problem first = rings(1.0, 600);
  first.process = pull_to(1.28, 4, AtBranchEnd::Stop);
  const ProcessResult a = solve_process(build_initial_model(first), first, {});
  REQUIRE(a.result.converged());
  REQUIRE_FALSE(a.branch_end);
  std::vector<double> lambdas;
  for (const auto& s : a.per_step_stability) lambdas.push_back(judged(*s));

  Problem second = rings(1.28, 600);
  second.process = pull_to(1.35, 7, AtBranchEnd::Stop);
  const ProcessResult b = solve_process(a.result.model, second, {});
  for (std::size_t i = 0; i < b.per_step.size(); ++i) {
    const double d = 1.28 + 0.07 * b.per_step_parameter[i];
    MESSAGE("d " << d << ": converged " << b.per_step_converged[i] << ", components "
                 << b.per_step[i].components << ", lowest "
                 << (b.per_step_stability[i] ? judged(*b.per_step_stability[i]) : NAN));
    // Step 0 repeats the first process's last separation.
    if (i > 0 && b.per_step_stability[i] && static_cast<int>(i) < (b.branch_end ? b.branch_end_step : 99))
      lambdas.push_back(judged(*b.per_step_stability[i]));
  }
  for (std::size_t i = 1; i < lambdas.size(); ++i) CHECK(lambdas[i] < lambdas[i - 1]);
  MESSAGE(b.result.message);
  CHECK(b.branch_end);
  CHECK(b.stopped_at_branch_end);
  REQUIRE(b.branch_end_estimate.has_value());
  const double dc = 1.28 + 0.07 * *b.branch_end_estimate;
  MESSAGE("predicted critical separation " << dc << " (analytic 1.3255)");
  CHECK(std::abs(dc / 1.3255 - 1.0) < 0.01);
  // Stop keeps the last stable film: one tube, converged.
  CHECK(b.result.converged());
  CHECK(b.result.status.components == 1);
  CHECK(b.result.message.find("no stable equilibrium beyond fraction") == 0);

  // Continue: the end of the branch is an event, and the neck cut follows (the CVT-CMC energy
  // holds the tube a little past the fold; docs/METHOD.md section 7: it pinches by 1.40).
  second.process = pull_to(1.46, 9, AtBranchEnd::Continue);
  const ProcessResult c = solve_process(a.result.model, second, {});
  for (std::size_t i = 0; i < c.per_step.size(); ++i)
    MESSAGE("continue, d " << 1.28 + 0.18 * c.per_step_parameter[i] << ": converged "
                           << c.per_step_converged[i] << ", components " << c.per_step[i].components);
  CHECK(c.branch_end);
  CHECK_FALSE(c.stopped_at_branch_end);
  int branch_event = -1, cut_after = -1;
  for (std::size_t i = 0; i < c.result.events.size(); ++i) {
    if (c.result.events[i].kind == SolverEvent::Kind::BranchEnd && branch_event < 0) branch_event = static_cast<int>(i);
    if (c.result.events[i].kind == SolverEvent::Kind::Topology && branch_event >= 0 && cut_after < 0)
      cut_after = static_cast<int>(i);
  }
  MESSAGE(c.result.message);
  CHECK(branch_event >= 0);
  CHECK(cut_after > branch_event);
  CHECK(c.result.status.components == 2);
}
