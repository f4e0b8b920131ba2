// Engine benchmark: energy+gradient evaluation time against vertex count (1 and 2 threads side by
// side), and time to converge on the catenoid and the V = 4 cap. Prints markdown tables.
//
//   build/bench/plateau_bench_engine [--quick] [--plateau-density off]
#include "energy/objective.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/engine/solver.hpp"
#include "support/solver_cases.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

using namespace plateau::engine;

namespace {

using Clock = std::chrono::steady_clock;

// SolverOptions::density_control is new; detect it rather than require it.
template <class O, class = void>
struct HasDensity : std::false_type {};
template <class O>
struct HasDensity<O, std::void_t<decltype(std::declval<O&>().density_control = true)>>
    : std::true_type {};
template <class O>
void set_density(O& o, bool on) {
  if constexpr (HasDensity<O>::value) o.density_control = on;
  else (void)o, (void)on;
}

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

Problem catenoid(int vertices) {
  Problem p = plateau::test::catenoid_problem(0.6, vertices);
  p.max_iterations = 100000;
  return p;
}

Problem cap(int vertices, double volume) {
  Problem p = plateau::test::cap_problem(volume, vertices);
  p.max_iterations = 100000;
  return p;
}

// Median time of one energy+gradient evaluation, in milliseconds.
double time_evaluation(const Model& model, int threads) {
  omp_set_num_threads(threads);
  energy::Assembler asmb(model);
  Eigen::VectorXd ge(model.mesh.x.size()), gv(model.mesh.x.size());
  asmb.evaluate(model.mesh.x, {&ge, &gv});
  std::vector<double> samples;
  const auto total0 = Clock::now();
  while (samples.size() < 7 || (seconds_since(total0) < 1.0 && samples.size() < 200)) {
    const auto t0 = Clock::now();
    asmb.evaluate(model.mesh.x, {&ge, &gv});
    samples.push_back(seconds_since(t0) * 1e3);
  }
  std::sort(samples.begin(), samples.end());
  return samples[samples.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  bool quick = false, density_off = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--quick") == 0) quick = true;
    if (std::strcmp(argv[i], "--plateau-density") == 0 && i + 1 < argc)
      density_off = std::strcmp(argv[++i], "off") == 0;
  }
  const int max_threads = omp_get_max_threads();

  std::printf("## Energy + gradient (F_ECVT, Vol, exact gradients), median of repeats\n\n");
  std::printf("| vertices | faces | 1 thread ms | %d threads ms | ns/face (%d thr) |\n", max_threads,
              max_threads);
  std::printf("|---|---|---|---|---|\n");
  std::vector<std::pair<double, double>> scaling;
  for (int n : {1000, 10000, 100000}) {
    Problem p = catenoid(n);
    const Model model = build_initial_model(p);
    const double t1 = time_evaluation(model, 1);
    const double tn = time_evaluation(model, max_threads);
    scaling.emplace_back(model.mesh.num_vertices(), tn);
    std::printf("| %d | %d | %.3f | %.3f | %.1f |\n", model.mesh.num_vertices(),
                model.mesh.num_faces(), t1, tn, tn * 1e6 / model.mesh.num_faces());
  }
  omp_set_num_threads(max_threads);
  const double exponent = std::log(scaling.back().second / scaling.front().second) /
                          std::log(scaling.back().first / scaling.front().first);
  std::printf("\nscaling exponent (time ~ N^k, 1k -> 100k): k = %.2f\n\n", exponent);

  std::printf("## Time to converge (tolerance 1e-7, %d threads, density control %s)\n\n",
              max_threads, !HasDensity<SolverOptions>::value ? "absent" : density_off ? "off" : "on");
  std::printf("| case | vertices | iterations | flips | seconds | area | analytic | rel. err | min angle |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  const double kPi = 3.14159265358979323846;
  const double cat_area = kPi * (1.2 + std::sinh(1.2));
  // Cap of volume 4 on the unit circle: h solves V = pi h (3 + h^2) / 6, area pi (1 + h^2).
  double h = 1.0;
  for (int i = 0; i < 60; ++i) h -= (kPi * h * (3 + h * h) / 6 - 4.0) / (kPi * (1 + h * h) / 2);
  const double cap_area = kPi * (1 + h * h);
  std::vector<int> sizes = quick ? std::vector<int>{1000} : std::vector<int>{1000, 10000};
  for (int n : sizes)
    for (int which = 0; which < 2; ++which) {
      const Problem p = which == 0 ? catenoid(n) : cap(n, 4.0);
      const Model model = build_initial_model(p);
      const auto t0 = Clock::now();
      SolverOptions options;
      if (density_off) set_density(options, false);
      Solver solver(model, p, options);
      const SolveResult r = solver.run();
      const double secs = seconds_since(t0);
      const double ref = which == 0 ? cat_area : cap_area;
      const AngleStats a = angle_stats(r.model.mesh);
      std::printf("| %s | %d | %d | %d | %.2f | %.6f | %.6f | %+.2e | %.1f |%s\n",
                  which == 0 ? "catenoid z=+-0.6" : "cap V=4", r.status.vertices,
                  r.status.iteration, r.status.flips, secs, r.status.area, ref,
                  (r.status.area - ref) / ref, a.min_angle_deg,
                  r.converged() ? "" : (" " + std::string(to_string(r.reason))).c_str());
    }
  return 0;
}
