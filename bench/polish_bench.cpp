// The polish on the bench cases (the catenoid, the caps and cube -> sphere of compare_bench): one CVT-CMC solve
// per case with the polish off, then the Newton polish (the default) and the L-BFGS polish on
// copies of the same state. Prints one markdown row per polish: steps, residual, area against the
// analytic one, max distance to the analytic surface, smallest angle, wall time of the polish.
//   plateau_bench_polish [--cases catenoid2k,catenoid8k,cap05,cap2,cap4,cube] (default: all)
#include "plateau/engine/initial.hpp"
#include "plateau/engine/polish.hpp"
#include "plateau/engine/solver.hpp"

#include "support/solver_cases.hpp"
#include "support/test_meshes.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

using namespace plateau;
using namespace plateau::engine;

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Case {
  std::string key, label;
  Problem problem;
  double area;  // analytic
  double (*distance)(const Mesh&, double);
  double volume;
};

double catenoid_distance(const Mesh& m, double) { return test::max_distance_to_catenoid(m); }
double cap_distance(const Mesh& m, double v) { return test::max_distance_to_cap_sphere(m, v); }
// Sphere of volume v about the volume centroid of the mesh.
double sphere_distance(const Mesh& m, double v) {
  Vec3 c = Vec3::Zero();
  double vol = 0.0;
  for (const Face& t : m.faces) {
    const Vec3 a = m.point(t[0]), b = m.point(t[1]), d = m.point(t[2]);
    const double tv = a.dot(b.cross(d)) / 6.0;
    vol += tv;
    c += tv * (a + b + d) / 4.0;
  }
  c /= vol;
  const double r = std::cbrt(3.0 * v / (4.0 * kPi));
  double worst = 0.0;
  for (int i = 0; i < m.num_vertices(); ++i) worst = std::max(worst, std::abs((m.point(i) - c).norm() - r));
  return worst;
}

std::vector<Case> cases() {
  std::vector<Case> out;
  out.push_back({"catenoid2k", "catenoid z=+-0.6", test::catenoid_problem(0.6, 2180),
                 test::catenoid_area(0.6), catenoid_distance, 0.0});
  out.push_back({"catenoid8k", "catenoid z=+-0.6", test::catenoid_problem(0.6, 8471),
                 test::catenoid_area(0.6), catenoid_distance, 0.0});
  for (double v : {0.5, 2.0943951023931953, 4.0}) {
    const std::string key = v == 0.5 ? "cap05" : (v == 4.0 ? "cap4" : "cap2");
    out.push_back({key, "cap V=" + std::to_string(v), test::cap_problem(v, 1769), test::cap_area(v),
                   cap_distance, v});
  }
  Problem cube;
  const int n = 18;  // 6 n^2 + 2 = 1946 vertices
  cube.control = {Control::Kind::Volume, 1.0};
  cube.initial.kind = InitialSpec::Kind::Mesh;
  cube.initial.mesh = test::cube_mesh(n, 1.0, 0.2, 3);
  cube.vertices = 6 * n * n + 2;
  out.push_back({"cube", "cube -> sphere V=1", cube, std::cbrt(36.0 * kPi), sphere_distance, 1.0});
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::string only;
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], "--cases") == 0) only = argv[i + 1];
  std::printf("| case | N | polish | steps | residual | converged | area rel.err | maxd before -> after | "
              "min angle before -> after | polish s | message |\n|---|---:|---|---:|---:|---|---:|---|---|---:|---|\n");
  for (Case& c : cases()) {
    if (!only.empty() && ("," + only + ",").find("," + c.key + ",") == std::string::npos) continue;
    c.problem.polish = false;
    Solver solver(build_initial_model(c.problem), c.problem);
    const SolveResult r = solver.run();
    if (!r.converged()) {
      std::printf("| %s | %d | (solve did not converge: %s) |\n", c.label.c_str(),
                  r.model.mesh.num_vertices(), r.message.c_str());
      continue;
    }
    for (PolishMethod method : {PolishMethod::Newton, PolishMethod::Lbfgs}) {
      Model model = r.model;
      PolishOptions opt;
      opt.method = method;
      const auto t0 = std::chrono::steady_clock::now();
      const PolishResult p = polish(model, c.problem.control, opt);
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::printf("| %s | %d | %s | %d | %.2e | %s | %+.3e | %.2e -> %.2e | %.1f -> %.1f | %.3f | %s |\n",
                  c.label.c_str(), model.mesh.num_vertices(),
                  method == PolishMethod::Newton ? "Newton" : "L-BFGS", p.iterations,
                  p.scaled_residual, p.converged ? "yes" : "no", (p.area_after - c.area) / c.area,
                  c.distance(r.model.mesh, c.volume), c.distance(model.mesh, c.volume),
                  p.min_angle_before_deg, p.min_angle_after_deg, secs, p.message.c_str());
      std::fflush(stdout);
    }
  }
  return 0;
}
