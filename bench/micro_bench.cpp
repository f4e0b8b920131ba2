// Microbenchmarks: energy+gradient, one Delaunay flip pass, one polish iteration and one
// frame encode at about 1k, 10k and 100k vertices, on 1 thread and on all threads, with the
// scaling exponent k of time ~ N^k (least squares on log-log). Prints markdown tables.
//
//   plateau_bench_micro [--quick]      (--quick: 1k and 10k only)
#include "energy/objective.hpp"
#include "remesh/flips.hpp"

#include "plateau/engine/initial.hpp"
#include "plateau/engine/polish.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/protocol/frame.hpp"
#include "support/solver_cases.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <random>
#include <string>
#include <vector>

using namespace plateau;
using namespace plateau::engine;

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

Problem catenoid(int vertices) { return plateau::test::catenoid_problem(0.6, vertices); }

// Median of `reps` timings of f (after `setup`, which is not timed), at least 3, up to ~1 s.
double median_ms(const std::function<void()>& setup, const std::function<void()>& f, int max_reps) {
  std::vector<double> ms;
  const auto start = Clock::now();
  while (int(ms.size()) < 3 ||
         (int(ms.size()) < max_reps && ms_since(start) < 1000.0)) {
    setup();
    const auto t0 = Clock::now();
    f();
    ms.push_back(ms_since(t0));
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

double mean_edge(const Mesh& m) {
  double s = 0;
  for (const Face& f : m.faces)
    for (int k = 0; k < 3; ++k) s += (m.point(f[k]) - m.point(f[(k + 1) % 3])).norm();
  return s / (3.0 * m.num_faces());
}

// Free vertices moved by up to 0.3 mean edges within the tube's tangent plane (the catenoid's
// initial mesh is a tube about z): the next flip pass then has a few percent of edges to flip,
// as in a solver round, without folding triangles over.
Model jittered(const Model& base, std::uint64_t seed) {
  Model m = base;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double h = 0.3 * mean_edge(m.mesh);
  for (int v = 0; v < m.mesh.num_vertices(); ++v)
    if (m.constraints[v].kind == VertexKind::Free) {
      const Vec3 p = m.mesh.point(v);
      const Vec3 around = Vec3(-p.y(), p.x(), 0.0).normalized();
      m.mesh.set_point(v, p + h * (u(rng) * around + u(rng) * Vec3::UnitZ()));
    }
  return m;
}

struct Row {
  int n = 0, faces = 0;
  double eval[2], flip[2], polish_setup[2], polish_iter[2], frame[2];
  int flips = 0;
  std::size_t draco_bytes = 0, glb_bytes = 0;
};

double slope(const std::vector<double>& n, const std::vector<double>& t) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int k = 0;
  for (std::size_t i = 0; i < n.size(); ++i) {
    if (!(t[i] > 0) || !std::isfinite(t[i])) continue;
    const double x = std::log(n[i]), y = std::log(t[i]);
    sx += x, sy += y, sxx += x * x, sxy += x * y, ++k;
  }
  if (k < 2) return std::nan("");
  return (k * sxy - sx * sy) / (k * sxx - sx * sx);
}

std::string f2(double v, const char* fmt = "%.3f") {
  if (!std::isfinite(v)) return "–";
  char b[32];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  const std::vector<int> sizes = quick ? std::vector<int>{1000, 10000}
                                       : std::vector<int>{1000, 10000, 100000};
  const int threads[2] = {1, omp_get_max_threads()};
  std::vector<Row> rows;
  for (int n : sizes) {
    Row row;
    const Problem p = catenoid(n);
    const Model base = build_initial_model(p);
    row.n = base.mesh.num_vertices();
    row.faces = base.mesh.num_faces();
    const int reps = n >= 100000 ? 7 : 30;
    for (int ti = 0; ti < 2; ++ti) {
      omp_set_num_threads(threads[ti]);
      // Energy + gradient: F_ECVT and Vol with both gradients (what one L-BFGS evaluation costs).
      {
        energy::Assembler asmb(base);
        Eigen::VectorXd ge(base.mesh.x.size()), gv(base.mesh.x.size());
        asmb.evaluate(base.mesh.x, {&ge, &gv});
        row.eval[ti] = median_ms([] {}, [&] { asmb.evaluate(base.mesh.x, {&ge, &gv}); }, reps * 4);
      }
      // One flip pass on a jittered copy of the mesh.
      {
        Model m;
        std::uint64_t seed = 1;
        row.flip[ti] = median_ms([&] { m = jittered(base, seed++); },
                                 [&] { row.flips = remesh::delaunay_flip_pass(m).flips; }, reps);
      }
      // Polish: one pass of 1 iteration (normals, set-up, one step) and of 11 iterations; the
      // difference over the extra iterations is the cost of one iteration.
      {
        Model m;  // the initial mesh is off the optimum, so every step moves
        int it1 = 0, it11 = 0;
        PolishOptions o1;
        o1.max_passes = 1;
        o1.max_iterations = 1;
        o1.tolerance = 1e-14;
        PolishOptions o11 = o1;
        o11.max_iterations = 11;
        const int preps = n >= 100000 ? 3 : 7;
        const double t1 = median_ms([&] { m = base; },
                                    [&] { it1 = polish(m, p.control, o1).iterations; }, preps);
        const double t11 = median_ms([&] { m = base; },
                                     [&] { it11 = polish(m, p.control, o11).iterations; }, preps);
        row.polish_setup[ti] = t1;
        row.polish_iter[ti] = it11 > it1 ? (t11 - t1) / (it11 - it1) : std::nan("");
      }
      // One frame: Draco .glb with the default options (normals and curvature included).
      {
        const nlohmann::json extras = protocol::frame_extras(engine::IterationStatus{});
        protocol::FrameOptions draco;
        protocol::FrameOptions plain;
        plain.format = protocol::FrameFormat::Glb;
        row.frame[ti] = median_ms(
            [] {}, [&] { row.draco_bytes = protocol::encode_mesh_glb(base.mesh, draco, extras).size(); },
            reps);
        row.glb_bytes = protocol::encode_mesh_glb(base.mesh, plain, extras).size();
      }
    }
    rows.push_back(row);
  }
  omp_set_num_threads(threads[1]);

  std::printf("## Microbenchmarks (catenoid initial mesh, median ms)\n\n");
  std::printf("1 thread and %d threads (OpenMP). Flip pass on a copy jittered tangentially by up to 0.3 mean edges; "
              "polish: one pass of 1 iteration (set-up + 1 step) and the marginal cost of one more "
              "iteration; frame: Draco .glb, default options (normals, curvature).\n\n", threads[1]);
  std::printf("| vertices | faces | eval 1t | eval %dt | flip pass 1t | flip pass %dt | flips | "
              "polish set-up+1 1t | polish iter 1t | polish iter %dt | frame 1t | frame %dt | "
              "draco bytes | glb bytes |\n",
              threads[1], threads[1], threads[1], threads[1]);
  std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const Row& r : rows)
    std::printf("| %d | %d | %s | %s | %s | %s | %d | %s | %s | %s | %s | %s | %zu | %zu |\n", r.n,
                r.faces, f2(r.eval[0]).c_str(), f2(r.eval[1]).c_str(), f2(r.flip[0]).c_str(),
                f2(r.flip[1]).c_str(), r.flips, f2(r.polish_setup[0]).c_str(),
                f2(r.polish_iter[0]).c_str(), f2(r.polish_iter[1]).c_str(), f2(r.frame[0]).c_str(),
                f2(r.frame[1]).c_str(), r.draco_bytes, r.glb_bytes);
  std::vector<double> ns;
  for (const Row& r : rows) ns.push_back(r.n);
  auto col = [&](auto get) {
    std::vector<double> v;
    for (const Row& r : rows) v.push_back(get(r));
    return f2(slope(ns, v), "%.2f");
  };
  std::printf("\nScaling exponent k (time ~ N^k, least squares over the sizes above):\n\n");
  std::printf("| | eval | flip pass | polish iteration | frame encode |\n|---|---:|---:|---:|---:|\n");
  for (int ti = 0; ti < 2; ++ti)
    std::printf("| %d thread%s | %s | %s | %s | %s |\n", threads[ti], ti ? "s" : "",
                col([&](const Row& r) { return r.eval[ti]; }).c_str(),
                col([&](const Row& r) { return r.flip[ti]; }).c_str(),
                col([&](const Row& r) { return r.polish_iter[ti]; }).c_str(),
                col([&](const Row& r) { return r.frame[ti]; }).c_str());
  std::printf("\n");
  return 0;
}
