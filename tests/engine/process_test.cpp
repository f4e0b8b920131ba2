// Boundary processes (process.hpp): the paper's Figure 12, a one-sided Moebius film whose
// boundary is pinched until the film is cut across and becomes two-sided; and the process's
// input errors.
#include "plateau/engine/process.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/quality.hpp"

#include "support/moebius.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <string>

using namespace plateau::engine;
using namespace plateau::test;

namespace {
constexpr double kPi = 3.14159265358979323846;

int euler(const Mesh& mesh) {
  return mesh.num_vertices() - build_topology(mesh).num_edges() + mesh.num_faces();
}

// Area of the ruled band p(theta, v) = R e_r + v w d(theta), v in [-1, 1], that the initial
// mesh samples (MoebiusCurve, pinch 0). p_v = w d is orthogonal to p_theta (d is a unit vector
// orthogonal to e_theta), so |p_theta x p_v| = w |p_theta|, and with d = cos(theta/2) e_r +
// sin(theta/2) e_z: |p_theta|^2 = R^2 + 2 R v w cos(theta/2) + v^2 w^2 (1/4 + cos^2(theta/2)).
// Midpoint rule (2000 x 200); R = 1, w = 0.3: 3.78439. A competitor of the minimal film, so
// the solved one-sided film has less area.
double ruled_band_area(double R, double w) {
  const int n = 2000, m = 200;
  double area = 0.0;
  for (int i = 0; i < n; ++i) {
    const double c = std::cos(kPi * (i + 0.5) / n);  // cos(theta / 2)
    for (int j = 0; j < m; ++j) {
      const double v = -1.0 + 2.0 * (j + 0.5) / m;
      area += w * std::sqrt(R * R + 2.0 * R * v * w * c + v * v * w * w * (0.25 + c * c));
    }
  }
  return area * (2.0 * kPi / n) * (2.0 / m);
}

// Length of the film's boundary polygon.
double boundary_length(const Mesh& mesh) {
  const Topology topo = build_topology(mesh);
  double length = 0.0;
  for (int e = 0; e < topo.num_edges(); ++e)
    if (topo.edge_valence(e) == 1)
      length += (mesh.point(topo.edges[e][0]) - mesh.point(topo.edges[e][1])).norm();
  return length;
}

struct Run {
  ProcessResult result;
  double curve_length = 0.0;
};

// The Figure 12 process: the band's boundary (R = 1, w0 = 0.3, 240 points) pinched at
// theta = pi in `steps` steps to `pinch` (the strands 2 * 0.3 * (1 - pinch) apart there), from
// a columns x rows band, t = 0.
Run moebius_process(int columns, int rows, int steps, double pinch, std::uint64_t seed) {
  MoebiusCurve from;
  MoebiusCurve to = from;
  to.pinch = pinch;
  Problem problem;
  problem.boundaries = {from.curve()};
  problem.process = BoundaryProcess{{to.curve()}, steps};
  problem.control = {Control::Kind::T, 0.0};
  problem.seed = seed;  // polish on: the process runs it after the last step only
  Run run;
  run.curve_length = to.curve().length();
  run.result = solve_process(moebius_band(from, columns, rows, 0.3, seed), problem, {});
  return run;
}

// Returns the step of the cut.
int check_figure_12(const Run& run, int steps) {
  const ProcessResult& r = run.result;
  CAPTURE(r.result.message);
  REQUIRE(r.per_step.size() == static_cast<std::size_t>(steps + 1));
  CHECK(r.steps_done == steps);
  CHECK(r.result.converged());
  CHECK(r.result.polish.has_value());
  // Step 0: the one-sided minimal film on the plain band's boundary.
  CHECK_FALSE(r.per_step[0].orientable);
  const double ruled = ruled_band_area(1.0, 0.3);
  CHECK(r.per_step[0].area < ruled);
  CHECK(r.per_step[0].area > 0.97 * ruled);
  // The cut: a bridge event, then the orientability event, at the same step > 0, before which
  // every step was one-sided.
  int cut_step = -1, two_sided_step = -1, bridges = 0;
  for (std::size_t e = 0; e < r.result.events.size(); ++e) {
    const std::string& d = r.result.events[e].description;
    if (d.find("bridge cut") != std::string::npos) {
      ++bridges;
      cut_step = r.step_of_event[e];
    }
    if (d == "the film became two-sided (orientable)") two_sided_step = r.step_of_event[e];
    CHECK(d != "the film became one-sided (not orientable)");
  }
  CHECK(bridges == 1);
  REQUIRE(two_sided_step > 0);
  CHECK(cut_step == two_sided_step);
  for (int s = 0; s < two_sided_step; ++s) CHECK_FALSE(r.per_step[s].orientable);
  for (int s = two_sided_step; s <= steps; ++s) CHECK(r.per_step[s].orientable);
  // The final film: a two-sided disk, one piece, spanning the whole curve: its boundary polygon
  // is inscribed in the curve but for the contact at the cut, where it crosses the 0.03 gap, so
  // within -1 % and +2 % of the curve's length (measured -0.05 % to -0.1 %). A film retracting
  // from the cut leaves stretches of the curve bare (measured -13 % with BridgeEnds::Sliding).
  const Mesh& mesh = r.result.model.mesh;
  CHECK(is_orientable(mesh));
  CHECK(euler(mesh) == 1);
  const Topology topo = build_topology(mesh);
  CHECK(topo.components == 1);
  CHECK(topo.non_manifold_edges == 0);
  CHECK(topo.non_manifold_vertices == 0);
  CHECK(boundary_length(mesh) > 0.99 * run.curve_length);
  CHECK(boundary_length(mesh) < 1.02 * run.curve_length);
  // The area falls steadily as the pinch closes; the cut costs the film no jump in area (it
  // removes two faces a rung wide), so the drop at the cut's step is like the steps' before.
  for (int s = 1; s <= steps; ++s) CHECK(r.per_step[s].area < r.per_step[s - 1].area);
  if (two_sided_step >= 2) {
    const int k = two_sided_step;
    const double drop = r.per_step[k].area - r.per_step[k - 1].area;
    const double typical = (r.per_step[k - 1].area - r.per_step[0].area) / (k - 1);
    CHECK(drop < 0.0);
    CHECK(drop > 1.5 * typical);
  }
  return two_sided_step;
}

}  // namespace

TEST_CASE("process: the Moebius film pinched at one place becomes two-sided (paper Figure 12)") {
  // Pinch 0.95 in 10 steps: the gap at theta = pi is 0.6 (1 - 0.095 k) at step k, 0.087
  // (0.83 h, h = 0.105) at step 9 and 0.03 at step 10, where the cut happens.
  const int steps = 10;
  const Run run = moebius_process(48, 6, steps, 0.95, 1);
  const ProcessResult& r = run.result;
  CAPTURE(r.result.message);
  MESSAGE("Moebius process: areas " << r.per_step.front().area << " -> "
                                    << r.per_step.back().area << ", vertices "
                                    << r.per_step.front().vertices << " -> "
                                    << r.per_step.back().vertices);
  CHECK(check_figure_12(run, steps) == steps);
}

TEST_CASE("process: a coarser band (another seed) carries the cut film through the last step") {
  // Pinch 0.99 in 20 steps: the gap is 0.6 (1 - 0.0495 k), 0.065 (0.53 h, h = 0.124) at step
  // 18, 0.036 at step 19 and 0.006 at step 20: the cut comes before the last step (measured:
  // at step 19), which is solved warm from the cut film.
  const int steps = 20;
  const Run run = moebius_process(40, 5, steps, 0.99, 7);
  CHECK(check_figure_12(run, steps) < steps);
}

TEST_CASE("process: curves that cannot be interpolated are rejected naming the field") {
  const Curve ring = Curve::circle(Vec3::Zero(), Vec3::UnitZ(), 1.0);
  const Curve square = Curve::polyline(
      {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(1, 1, 0), Vec3(0, 1, 0)}, true);
  const Curve pentagon = Curve::polyline(
      {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(1.5, 0.5, 0), Vec3(1, 1, 0), Vec3(0, 1, 0)}, true);
  MoebiusCurve band;
  band.points = 24;
  const Model model = moebius_band(band, 12, 2, 0.0, 1);  // never solved: the checks come first
  const auto field_of = [&](const Problem& p) {
    try {
      solve_process(model, p, {});
    } catch (const InvalidInput& e) {
      return e.field();
    }
    return std::string("(no error)");
  };
  Problem p;
  p.boundaries = {square};
  p.process = BoundaryProcess{{square, square}, 4};
  CHECK(field_of(p) == "/process/to");
  p.process = BoundaryProcess{{}, 4};
  CHECK(field_of(p) == "/process/to");
  p.process = BoundaryProcess{{ring}, 4};
  CHECK(field_of(p) == "/process/to/0");
  p.process = BoundaryProcess{{pentagon}, 4};
  CHECK(field_of(p) == "/process/to/0/points");
  p.process = BoundaryProcess{{square}, 0};
  CHECK(field_of(p) == "/process/steps");
  p.process = BoundaryProcess{{square}, 10001};
  CHECK(field_of(p) == "/process/steps");
  p.boundaries = {ring};
  // A ring turned over: at step 2 of 4 its normal would vanish. Rejected before any solve (the
  // model here does not even span the ring).
  p.process = BoundaryProcess{{Curve::circle(Vec3(0, 0, 1), -Vec3::UnitZ(), 1.0)}, 4};
  CHECK(field_of(p) == "/process/to/0/normal");
  // A polyline against a ring, with the rings second: the count matches, the kind does not.
  p.boundaries = {ring, square};
  p.process = BoundaryProcess{{ring, ring}, 4};
  CHECK(field_of(p) == "/process/to/1");
}
