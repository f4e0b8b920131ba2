// Solves problem files (the examples/ directory by default) as `plateau solve` does and prints one
// markdown row per file: vertices, smallest angle, share of triangles whose smallest angle is
// below 40 deg, whether the polish converged, the stop reason and wall seconds. A process or
// sweep counts its worst step: the smallest angle and the share are the worst over the end of
// the first solve and of every step (a step's start is the previous step's end).
//   plateau_film_quality [--check] [--worst K] [FILE.json | DIR]...
// --check: exit 1 unless every file meets the mesh-quality floor of docs/METHOD.md ("Angle
// floor"): smallest angle >= 35 deg, at most 2 % of triangles with a smallest angle below
// 40 deg, the run and its polish converged.
// --worst K also lists, per solve, the K triangles with the smallest angles and the kinds of
// their corners (free, pinned, curve, surface, cable; "border" for a vertex on an edge of three
// or more faces) and the boundary, interior and first-row edge lengths, which says where the
// mesh quality breaks (contact lines, cable arcs, rims).
// The bench builds the same program as plateau_bench_examples (the per-example time table).
#include "plateau/engine/initial.hpp"
#include "plateau/engine/process.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/engine/solver.hpp"
#include "plateau/protocol/problem_json.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

using namespace plateau;
using namespace plateau::engine;
namespace fs = std::filesystem;

namespace {

constexpr double kPi = 3.14159265358979323846;

constexpr double kFloorDeg = 35.0;
constexpr double kSoftFloorDeg = 40.0;
constexpr double kMaxShareBelowSoft = 0.02;

struct Measure {
  double min_angle = 180.0;
  double share_below_40 = 0.0;
  int step = 0;  // the step where the smallest angle was seen (0: the first solve, -1: final)
};

Measure measure(const Mesh& mesh) {
  Measure m;
  const AngleStats a = angle_stats(mesh);
  if (a.min_angles_deg.empty()) return m;
  m.min_angle = a.min_angle_deg;
  int below = 0;
  for (double x : a.min_angles_deg) below += x < 40.0;
  m.share_below_40 = static_cast<double>(below) / static_cast<double>(a.min_angles_deg.size());
  return m;
}

const char* kind_name(const Model& model, int v, const std::vector<int>& border) {
  if (border[v]) return "border";
  switch (model.constraints[v].kind) {
    case VertexKind::Free: return "free";
    case VertexKind::Pinned: return "pinned";
    case VertexKind::OnCurve: return "curve";
    case VertexKind::OnSurface: return "surface";
    case VertexKind::Cable: return "cable";
  }
  return "?";
}

double corner_angle(const Vec3& apex, const Vec3& p, const Vec3& q) {
  const Vec3 u = p - apex, w = q - apex;
  return std::atan2(u.cross(w).norm(), u.dot(w)) * 180.0 / kPi;
}

// The K worst triangles: their smallest angle, and per corner the kind and the angle there.
void print_worst(const Model& model, int k) {
  const Mesh& mesh = model.mesh;
  std::vector<int> border(mesh.num_vertices(), 0);
  std::unordered_map<std::uint64_t, int> edge_faces;
  const auto key = [](int a, int b) {
    if (a > b) std::swap(a, b);
    return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b);
  };
  for (const Face& t : mesh.faces)
    for (int s = 0; s < 3; ++s) ++edge_faces[key(t[s], t[(s + 1) % 3])];
  std::map<int, int> boundary_edges;  // per vertex: edges with one face
  for (const auto& [e, n] : edge_faces) {
    const int a = static_cast<int>(e >> 32), b = static_cast<int>(e & 0xffffffffu);
    if (n > 2) border[a] = border[b] = 1;
    if (n == 1) ++boundary_edges[a], ++boundary_edges[b];
  }
  // Edge lengths: boundary edges (one face) against interior ones, and the interior edges from a
  // boundary vertex into the film (the first row's height).
  double sb = 0, si = 0, sr = 0;
  int nb = 0, ni = 0, nr = 0;
  for (const auto& [e, n] : edge_faces) {
    const int a = static_cast<int>(e >> 32), b = static_cast<int>(e & 0xffffffffu);
    const double len = (mesh.point(a) - mesh.point(b)).norm();
    if (n == 1) sb += len, ++nb;
    else if (boundary_edges.count(a) != boundary_edges.count(b)) sr += len, ++nr;
    else if (!boundary_edges.count(a)) si += len, ++ni;
  }
  std::printf("    edges: boundary %d mean %.4f, interior %d mean %.4f, first-row %d mean %.4f"
              " (boundary/interior %.3f)\n",
              nb, nb ? sb / nb : 0.0, ni, ni ? si / ni : 0.0, nr, nr ? sr / nr : 0.0,
              nb && ni ? (sb / nb) / (si / ni) : 0.0);
  std::vector<std::pair<double, int>> order;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Face& t = mesh.faces[f];
    double lo = 180.0;
    for (int s = 0; s < 3; ++s)
      lo = std::min(lo, corner_angle(mesh.point(t[s]), mesh.point(t[(s + 1) % 3]),
                                     mesh.point(t[(s + 2) % 3])));
    order.emplace_back(lo, f);
  }
  std::sort(order.begin(), order.end());
  for (int i = 0; i < k && i < static_cast<int>(order.size()); ++i) {
    const Face& t = mesh.faces[order[i].second];
    std::printf("    %6.2f deg:", order[i].first);
    for (int s = 0; s < 3; ++s) {
      const int v = t[s];
      int valence = 0;
      for (const Face& g : mesh.faces) valence += (g[0] == v || g[1] == v || g[2] == v);
      std::printf("  %s%s (%.1f deg, %d faces)", kind_name(model, v, border),
                  boundary_edges.count(v) && model.constraints[v].kind == VertexKind::Free
                      ? "-edge"
                      : "",
                  corner_angle(mesh.point(v), mesh.point(t[(s + 1) % 3]), mesh.point(t[(s + 2) % 3])),
                  valence);
    }
    std::printf("\n");
  }
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// Solves one file, prints its row; true when it meets the floor.
bool run(const fs::path& path, int worst) {
  const Problem problem = protocol::parse_problem_text(read_file(path));
  const auto start = std::chrono::steady_clock::now();
  Model initial = build_initial_model(problem);
  SolverOptions options;
  options.initial_from_problem = true;
  SolveResult result;
  Measure worst_step;
  double worst_share = 0.0;
  bool polish_converged = false;
  bool has_polish = false;
  if (problem.process || problem.sweep) {
    // The state at the end of each solve: the last model the observer saw in that step.
    Model last;
    int current = 0;
    const ProcessObserver observer = [&](int step, const Model& m, const IterationStatus&) {
      if (step != current) {
        Measure ms = measure(last.mesh);
        ms.step = current;
        if (ms.min_angle < worst_step.min_angle) worst_step = ms;
        worst_share = std::max(worst_share, ms.share_below_40);
        if (worst > 0) {
          std::printf("  step %d end: smallest angle %.2f\n", current, ms.min_angle);
          print_worst(last, worst);
        }
        current = step;
      }
      last = m;
    };
    const ProcessResult pr = problem.sweep ? solve_sweep(std::move(initial), problem, options, observer)
                                           : solve_process(std::move(initial), problem, options, observer);
    result = pr.result;
  } else {
    Solver solver(std::move(initial), problem, options);
    result = solver.run();
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  Measure final_measure = measure(result.model.mesh);
  final_measure.step = -1;
  if (final_measure.min_angle < worst_step.min_angle) worst_step = final_measure;
  worst_share = std::max(worst_share, final_measure.share_below_40);
  if (result.polish) {
    has_polish = true;
    polish_converged = result.polish->converged;
  }
  if (worst > 0) {
    std::printf("  final (%s): smallest angle %.2f\n", to_string(result.reason), final_measure.min_angle);
    print_worst(result.model, worst);
  }
  const bool cluster = result.model.is_cluster();
  std::printf("| %s | %d | %.1f%s | %.2f %% | %s | %s | %.1f |\n", path.stem().string().c_str(),
              result.model.mesh.num_vertices(), worst_step.min_angle,
              worst_step.step >= 0 ? (" (step " + std::to_string(worst_step.step) + ")").c_str() : "",
              100.0 * worst_share,
              has_polish ? (polish_converged ? "converged" : "not converged")
                         : (cluster ? "(cluster)" : "(none)"),
              to_string(result.reason), seconds);
  std::fflush(stdout);
  // A cluster's polish is its border phase (SolveResult::polish is the single film's).
  return result.reason == StopReason::Converged && (cluster || polish_converged) &&
         worst_step.min_angle >= kFloorDeg && worst_share <= kMaxShareBelowSoft;
}

}  // namespace

int main(int argc, char** argv) {
  int worst = 0;
  bool check = false;
  std::vector<fs::path> files;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--check") == 0) {
      check = true;
      continue;
    }
    if (std::strcmp(argv[i], "--worst") == 0 && i + 1 < argc) {
      worst = std::atoi(argv[++i]);
      continue;
    }
    const fs::path p(argv[i]);
    if (fs::is_directory(p)) {
      for (const auto& e : fs::directory_iterator(p))
        if (e.path().extension() == ".json") files.push_back(e.path());
    } else {
      files.push_back(p);
    }
  }
  if (files.empty())
    for (const auto& e : fs::directory_iterator(fs::path(PLATEAU_SOURCE_DIR) / "examples"))
      if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::printf("| example | vertices | smallest angle | below 40 deg | polish | stop | seconds |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  int errors = 0, below = 0;
  for (const fs::path& f : files) {
    try {
      if (!run(f, worst)) {
        ++below;
        if (check) std::printf("FAIL %s: below the floor (smallest angle >= %.0f deg, <= %.0f %% below %.0f deg, run and polish converged)\n",
                               f.string().c_str(), kFloorDeg, 100.0 * kMaxShareBelowSoft, kSoftFloorDeg);
      }
    } catch (const std::exception& e) {
      std::printf("| %s | error: %s |\n", f.stem().string().c_str(), e.what());
      ++errors;
    }
  }
  if (files.empty()) {
    std::printf("no problem files\n");
    return 1;
  }
  return errors > 0 || (check && below > 0) ? 1 : 0;
}
