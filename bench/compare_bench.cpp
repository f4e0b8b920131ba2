// Plateau against Surface Evolver, side by side in one run.
//
// Per case (catenoid, three caps, cube -> sphere, saddle, rings beyond the critical separation) and
// size class (about 500, 2k, 8k vertices, Evolver's refinement levels), runs:
//   evolver-gd      plain gradient descent after refining (stall or 4000 iterations);
//   evolver-best    Evolver's good practice: g 10; u; V; u; Newton, then per level r; g 5; u; V;
//                   u; Newton (bench/evolver/README.md, "best");
//   plateau-nopolish the CVT-CMC solve with the polish off;
//   plateau+polish  the same solve followed by the polish (what solve() does by default once
//                   Problem::polish exists and the run converged).
// Every side is measured with the same code on its final mesh: area against the analytic value,
// max vertex distance to the analytic surface, smallest angle, share of triangles whose smallest
// angle is below 30 degrees, CPU and wall time, and the wall time after which the area stays
// within 1e-4 (relative) of its final value. Times are medians over repeats.
// Writes compare.md, compare.csv and PNG plots into the output folder and prints the table.
//
//   plateau_bench_compare --evolver-dir bench/evolver --out bench/results [--quick]
//       [--repeats 3,3,1] [--gd-repeats 3,1,1] [--sizes 0,1,2] [--cases id,id]
//       [--plateau-density default|off] [--plateau-limit 60,150,300]  (seconds per Plateau run)
#include "plateau/engine/initial.hpp"
#include "plateau/engine/polish.hpp"
#include "plateau/engine/quality.hpp"
#include "plateau/engine/solver.hpp"

#include "png_plot.hpp"
#include "support/solver_cases.hpp"
#include "support/test_meshes.hpp"

#include <omp.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

using namespace plateau;
using namespace plateau::engine;

namespace {

constexpr double kPi = 3.14159265358979323846;
using Clock = std::chrono::steady_clock;

double now_s() {
  return std::chrono::duration<double>(Clock::now().time_since_epoch()).count();
}
double cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}
std::string loadavg() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}
double load1() {
  std::ifstream f("/proc/loadavg");
  double a = 0;
  f >> a;
  return a;
}

// --- The polish field of Problem and the polish progress callback may or may not exist (the
// polish is being integrated into solve()): detect them instead of requiring them.
template <class P, class = void>
struct HasPolishField : std::false_type {};
template <class P>
struct HasPolishField<P, std::void_t<decltype(std::declval<P&>().polish = true)>> : std::true_type {};
template <class P>
void set_polish_field(P& p, bool on) {
  if constexpr (HasPolishField<P>::value) p.polish = on;
  else (void)p, (void)on;
}
template <class O, class = void>
struct HasProgress : std::false_type {};
template <class O>
struct HasProgress<O, std::void_t<decltype(std::declval<O&>().progress)>> : std::true_type {};
template <class O, class F>
void set_progress(O& o, F&& f) {
  if constexpr (HasProgress<O>::value) o.progress = std::forward<F>(f);
  else (void)o, (void)f;
}

// Density control between rounds (SolverOptions::density_control) may or may not exist either.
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
bool g_density_off = false;  // --plateau-density off

// ------------------------------------------------------------------------------------------------
enum class Shape { Catenoid, Cap, Cube, Saddle, Rings };

struct Case {
  std::string id;
  std::string label;
  Shape shape;
  double volume = 0.0;        // caps
  std::string fe;             // Evolver datafile in fe/
  std::array<int, 3> levels;  // Evolver refinement level per size class
  double ref_area = 0.0;
  bool has_surface = true;    // an analytic surface to measure the distance to
};

const char* kSizeNames[3] = {"500", "2k", "8k"};

std::vector<Case> all_cases() {
  const double cube_area = std::cbrt(36.0 * kPi);
  return {
      {"catenoid", "catenoid z=+-0.6", Shape::Catenoid, 0, "catenoid.fe", {2, 3, 4},
       test::catenoid_area(0.6), true},
      {"cap05", "cap V=0.5", Shape::Cap, 0.5, "cap.fe", {2, 3, 4}, test::cap_area(0.5), true},
      {"cap2", "cap V=2.0944", Shape::Cap, 2.0943951023931953, "cap.fe", {2, 3, 4},
       test::cap_area(2.0943951023931953), true},
      {"cap4", "cap V=4", Shape::Cap, 4.0, "cap.fe", {2, 3, 4}, test::cap_area(4.0), true},
      {"cube", "cube -> sphere V=1", Shape::Cube, 1.0, "cube.fe", {3, 4, 5}, cube_area, true},
      {"saddle", "saddle (cos s, sin s, .5 cos 2s)", Shape::Saddle, 0, "saddle.fe", {2, 3, 4},
       3.826973666276, false},
      {"rings15", "rings at separation 1.5", Shape::Rings, 0, "rings15.fe", {2, 3, 4}, 2 * kPi,
       true},
  };
}

// Evolver's vertex count at level L (README beside the datafiles).
int evolver_vertices(const Case& c, int level) {
  if (c.shape == Shape::Cube) return 12 * (1 << (2 * level)) + 2;  // 14, 50, 194, 770, ...
  if (c.shape == Shape::Catenoid || c.shape == Shape::Rings) {
    // 48 vertices, 64 faces at L0; each level quadruples faces: V = 32 * 4^L / 2 + 16 * 2^L... use
    // the measured sequence 48, 160, 576, 2176, 8448.
    static const int v[] = {48, 160, 576, 2176, 8448, 33280};
    return v[level];
  }
  static const int v[] = {37, 127, 469, 1801, 7057, 27937};
  return v[level];
}

// ------------------------------------------------------------------------------------------------
// Measurements on a final mesh, shared by both sides.

double max_distance(const Case& c, const Mesh& mesh) {
  if (!c.has_surface) return std::nan("");
  switch (c.shape) {
    case Shape::Catenoid: return test::max_distance_to_catenoid(mesh);
    case Shape::Cap: return test::max_distance_to_cap_sphere(mesh, c.volume);
    case Shape::Cube: {
      // Sphere of volume 1 about the enclosed volume's centroid.
      Vec3 num = Vec3::Zero();
      double vol = 0;
      for (const Face& f : mesh.faces) {
        const Vec3 a = mesh.point(f[0]), b = mesh.point(f[1]), d = mesh.point(f[2]);
        const double v6 = a.dot(b.cross(d));
        vol += v6;
        num += v6 * (a + b + d) / 4.0;
      }
      const Vec3 centre = num / vol;
      const double R = std::cbrt(3.0 * c.volume / (4.0 * kPi));
      double worst = 0;
      for (int v = 0; v < mesh.num_vertices(); ++v)
        worst = std::max(worst, std::abs((mesh.point(v) - centre).norm() - R));
      return worst;
    }
    case Shape::Rings: {
      // Two unit disks at z = +-0.75 (the Goldschmidt solution).
      double worst = 0;
      for (int v = 0; v < mesh.num_vertices(); ++v) {
        const Vec3 p = mesh.point(v);
        const double dr = std::max(0.0, std::hypot(p.x(), p.y()) - 1.0);
        const double d = std::min(std::hypot(p.z() - 0.75, dr), std::hypot(p.z() + 0.75, dr));
        worst = std::max(worst, d);
      }
      return worst;
    }
    default: return std::nan("");
  }
}

struct Run {
  std::string side;
  int vertices = 0, faces = 0;
  double area = 0, rel_err = 0, maxd = 0, min_angle = 0, max_angle = 0, frac30 = 0;
  double cpu = 0, wall = 0, t1e4 = 0;
  double load = 0;
  int iterations = 0;
  std::string status;
  std::vector<double> min_angles;
};

// Wall time after which the area stays within 1e-4 (relative) of the final area.
double time_to_final(const std::vector<std::pair<double, double>>& trace, double final_area) {
  double t = trace.empty() ? 0.0 : trace.back().first;
  for (std::size_t k = trace.size(); k-- > 0;) {
    if (!(std::abs(trace[k].second - final_area) <= 1e-4 * std::abs(final_area))) break;
    t = trace[k].first;
  }
  return t;
}

void measure(const Case& c, const Mesh& mesh, Run& r) {
  r.vertices = mesh.num_vertices();
  r.faces = mesh.num_faces();
  r.area = surface_area(mesh);
  r.rel_err = (r.area - c.ref_area) / c.ref_area;
  r.maxd = max_distance(c, mesh);
  const AngleStats a = angle_stats(mesh);
  r.min_angle = a.min_angle_deg;
  r.max_angle = a.max_angle_deg;
  r.frac30 = a.frac_min_angle_below_30;
  r.min_angles = a.min_angles_deg;
}

// ------------------------------------------------------------------------------------------------
// Surface Evolver side: a generated command file on standard input, trace lines with Evolver's
// CPU clock and the area, timestamped as they arrive, and the final surface as OFF.

bool read_off(const std::string& path, Mesh& mesh) {
  std::ifstream f(path);
  std::string magic;
  int nv = 0, nf = 0, ne = 0;
  if (!(f >> magic >> nv >> nf >> ne) || magic != "OFF") return false;
  mesh.x.resize(3 * nv);
  for (int i = 0; i < 3 * nv; ++i) f >> mesh.x[i];
  mesh.faces.clear();
  for (int i = 0; i < nf; ++i) {
    int k = 0;
    Face t{};
    f >> k >> t[0] >> t[1] >> t[2];
    if (k != 3) return false;
    mesh.faces.push_back(t);
  }
  return bool(f);
}

std::string evolver_script(const Case& c, int level, bool best, const std::string& evdir,
                           const std::string& off) {
  std::ostringstream s;
  const std::string tr = "printf \"TR %.6f %.15g\\n\", clock, total_area\n";
  const std::string snap = c.shape == Shape::Saddle ? "snap_bdry\n" : "";
  s << "read \"" << evdir << "/cmd/common.cmd\"\n";
  s << "quietgo on\n";
  if (c.shape == Shape::Cap) {
    char b[64];
    std::snprintf(b, sizeof b, "%.17g", c.volume);
    s << "set body[1] target " << b << "\n";
  }
  s << "printf \"START %.6f\\n\", clock\n";
  s << "cpu_start := clock\n";
  // Newton through the library's hess_until: the same loop written inline at the top level makes
  // `hessian` diverge from the coarse start (Evolver 2.70a), inside the procedure it does not.
  const std::string hess = "hess_until\n" + tr;
  if (!best) {
    for (int l = 0; l < level; ++l) s << "r\n" << snap;
    s << tr;
    s << "kk := 0\n"
         "do { ee0 := total_energy; g 10; kk += 10; " + tr.substr(0, tr.size() - 1) +
         " } while ( abs(ee0 - total_energy) > gtol*abs(total_energy) and kk < 4000 )\n";
    s << "printf \"GDITS %.0f\\n\", kk\n";
  } else {
    s << "g 10\n" << tr << "u; V; u\n" << tr << hess;
    for (int l = 0; l < level; ++l)
      s << "r\n" << snap << "g 5\n" << tr << "u; V; u\n" << tr << hess;
  }
  s << "cpu_end := clock\n";
  s << "printf \"END %.6f %.15g\\n\", clock, total_area\n";
  s << "report\n";
  s << "offname := \"" << off << "\"\n";
  s << "export_off\n";
  s << "printf \"DONE\\n\"\n";
  return s.str();
}

Run run_evolver(const Case& c, int level, bool best, const std::string& evdir,
                const std::string& work, double timeout_s) {
  Run r;
  r.side = best ? "evolver-best" : "evolver-gd";
  r.load = load1();
  const std::string tag = c.id + "_L" + std::to_string(level) + (best ? "_best" : "_gd");
  const std::string cmd_path = work + "/" + tag + ".cmd", off = work + "/" + tag + ".off";
  std::remove(off.c_str());
  {
    std::ofstream f(cmd_path);
    f << evolver_script(c, level, best, evdir, off);
  }
  char tmo[32];
  std::snprintf(tmo, sizeof tmo, "%.0f", timeout_s);
  const std::string command = "cd '" + evdir + "' && timeout " + tmo + " evolver -Q fe/" + c.fe +
                              " < '" + cmd_path + "' 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) {
    r.status = "could not start evolver";
    return r;
  }
  std::vector<std::pair<double, double>> trace;  // (wall since START, area)
  double wall_start = -1, cpu_start = 0, wall_end = -1, cpu_end = 0;
  int gd_its = -1;
  bool nan_seen = false;
  char line[4096];
  const double t_launch = now_s();
  while (std::fgets(line, sizeof line, pipe)) {
    const double t = now_s();
    double a = 0, b = 0;
    const char* p = std::strstr(line, "START ");
    if (p && std::sscanf(p, "START %lf", &a) == 1) {
      wall_start = t, cpu_start = a;
      continue;
    }
    p = std::strstr(line, "TR ");
    if (p && std::sscanf(p, "TR %lf %lf", &a, &b) == 2) {
      if (!std::isfinite(b)) nan_seen = true;
      trace.emplace_back(t - wall_start, b);
      continue;
    }
    p = std::strstr(line, "END ");
    if (p && std::sscanf(p, "END %lf %lf", &a, &b) == 2) {
      wall_end = t, cpu_end = a;
      continue;
    }
    p = std::strstr(line, "GDITS ");
    if (p) std::sscanf(p, "GDITS %d", &gd_its);
  }
  const int rc = pclose(pipe);
  if (wall_start < 0 || wall_end < 0) {
    r.status = "evolver failed (rc " + std::to_string(rc) + ", " +
               std::to_string(now_s() - t_launch) + " s)";
    return r;
  }
  r.iterations = gd_its;
  r.cpu = cpu_end - cpu_start;
  r.wall = wall_end - wall_start;
  Mesh mesh;
  if (!read_off(off, mesh)) {
    r.status = "no OFF written";
    return r;
  }
  measure(c, mesh, r);
  r.t1e4 = time_to_final(trace, r.area);
  std::ostringstream st;
  if (nan_seen || !std::isfinite(r.area)) st << "NaN";
  else if (std::abs(r.rel_err) > 0.05) st << "wrong surface";
  else if (!best && gd_its >= 4000) st << "GD cap 4000";
  else st << "ok";
  r.status = st.str();
  return r;
}

// ------------------------------------------------------------------------------------------------
// Plateau side: the engine API in this process.

Problem plateau_problem(const Case& c, int vertices) {
  Problem p;
  switch (c.shape) {
    case Shape::Catenoid: p = test::catenoid_problem(0.6, vertices); break;
    case Shape::Cap: p = test::cap_problem(c.volume, vertices); break;
    case Shape::Rings:
      p.boundaries = {Curve::circle(Vec3(0, 0, 0.75), Vec3::UnitZ(), 1.0),
                      Curve::circle(Vec3(0, 0, -0.75), Vec3::UnitZ(), 1.0)};
      p.control = {Control::Kind::T, 0.0};
      p.vertices = vertices;
      break;
    case Shape::Saddle: {
      std::vector<Vec3> pts;
      const int n = 1024;  // the polyline projection is a linear scan (curve.cpp)
      for (int i = 0; i < n; ++i) {
        const double s = 2 * kPi * i / n;
        pts.emplace_back(std::cos(s), std::sin(s), 0.5 * std::cos(2 * s));
      }
      p.boundaries = {Curve::polyline(pts)};
      p.control = {Control::Kind::T, 0.0};
      p.vertices = vertices;
      break;
    }
    case Shape::Cube: {
      // Each cube face an n x n grid of split squares: 6 n^2 + 2 vertices.
      const int n = std::max(2, int(std::lround(std::sqrt((vertices - 2) / 6.0))));
      p.control = {Control::Kind::Volume, c.volume};
      p.initial.kind = InitialSpec::Kind::Mesh;
      p.initial.mesh = test::cube_mesh(n, 1.0, 0.2, 3);
      p.vertices = vertices;
      break;
    }
  }
  return p;
}

// One solve with the polish off, then the polish on the converged result (as solve() does when
// Problem::polish is on): returns {nopolish, polished}.
std::pair<Run, Run> run_plateau(const Case& c, int vertices, double time_limit) {
  Run np, pol;
  np.side = "plateau-nopolish";
  pol.side = "plateau+polish";
  np.load = pol.load = load1();
  Problem p = plateau_problem(c, vertices);
  set_polish_field(p, false);
  p.time_limit_seconds = time_limit;
  std::vector<std::pair<double, double>> trace;
  const double w0 = now_s(), c0 = cpu_s();
  SolveResult r;
  try {
    SolverOptions so;
    so.initial_from_problem = true;
    if (g_density_off) set_density(so, false);
    Solver solver(build_initial_model(p), p, so);
    r = solver.run([&](const Model&, const IterationStatus& s) {
      trace.emplace_back(now_s() - w0, s.area);
    });
  } catch (const std::exception& e) {
    np.status = pol.status = std::string("exception: ") + e.what();
    return {np, pol};
  }
  const double w1 = now_s(), c1 = cpu_s();
  np.wall = w1 - w0;
  np.cpu = c1 - c0;
  np.iterations = r.status.iteration;
  measure(c, r.model.mesh, np);
  trace.emplace_back(np.wall, np.area);
  np.t1e4 = time_to_final(trace, np.area);
  np.status = r.converged() ? "ok" : to_string(r.reason);
  if (np.status == "ok" && std::abs(np.rel_err) > 0.05) np.status = "wrong surface";

  // The polish, only from a converged state (as solve() does).
  Model model = r.model;
  pol.iterations = np.iterations;
  if (!r.converged()) {
    Run copy = np;
    copy.side = pol.side;
    copy.status = np.status + ", polish skipped";
    return {np, copy};
  }
  PolishOptions po;  // the defaults, as SolverOptions carries them
  Mesh probe = model.mesh;
  set_progress(po, [&](const Eigen::VectorXd& x, int, double) {
    probe.x = x;
    trace.emplace_back(now_s() - w0, surface_area(probe));
    return true;
  });
  std::string message;
  try {
    const PolishResult pr = polish(model, p.control, po);
    message = pr.converged ? "ok" : "polish: not converged";
  } catch (const std::exception& e) {
    message = std::string("polish skipped: ") + e.what();
    model = r.model;
  }
  pol.wall = now_s() - w0;
  pol.cpu = cpu_s() - c0;
  measure(c, model.mesh, pol);
  trace.emplace_back(pol.wall, pol.area);
  pol.t1e4 = time_to_final(trace, pol.area);
  pol.status = np.status == "ok" ? message : np.status + ", " + message;
  return {np, pol};
}

}  // namespace

namespace {

// ------------------------------------------------------------------------------------------------
// Aggregation, tables and plots.

const char* kSides[4] = {"evolver-gd", "evolver-best", "plateau-nopolish", "plateau+polish"};
const bench::Rgb kColors[4] = {{150, 150, 150}, {30, 90, 200}, {240, 150, 30}, {200, 30, 40}};

struct Key {
  std::string case_id;
  int size;
  std::string side;
  bool operator<(const Key& o) const {
    return std::tie(case_id, size, side) < std::tie(o.case_id, o.size, o.side);
  }
};

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The representative run: quality from the first repeat, times as medians over the repeats.
Run summarise(const std::vector<Run>& runs) {
  Run s = runs.front();
  std::vector<double> cpu, wall, t;
  for (const Run& r : runs) cpu.push_back(r.cpu), wall.push_back(r.wall), t.push_back(r.t1e4);
  s.cpu = median(cpu), s.wall = median(wall), s.t1e4 = median(t);
  return s;
}

std::string fmt(const char* f, double v) {
  if (!std::isfinite(v)) return "–";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep))
    if (!item.empty()) out.push_back(item);
  return out;
}

void plot_times(const std::vector<Case>& cases, const std::map<Key, Run>& sum,
                const std::string& path) {
  const int cols = 4, pw = 340, ph = 230, mx = 90, my = 60;
  const int rows = int((cases.size() + 1 + cols - 1) / cols);
  bench::Canvas canvas(cols * (pw + mx + 20), rows * (ph + my + 50) + 20);
  for (std::size_t ci = 0; ci <= cases.size(); ++ci) {
    const int gx = int(ci % cols) * (pw + mx + 20) + mx, gy = int(ci / cols) * (ph + my + 50) + 40;
    if (ci == cases.size()) {  // legend panel
      for (int s = 0; s < 4; ++s) {
        canvas.line(gx, gy + 20 + 30 * s, gx + 40, gy + 20 + 30 * s, kColors[s], 2);
        canvas.marker(gx + 20, gy + 20 + 30 * s, kColors[s], s);
        canvas.text(gx + 55, gy + 15 + 30 * s, kSides[s], {40, 40, 40});
      }
      canvas.text(gx, gy + 150, "WALL TIME TO CONVERGE", {40, 40, 40});
      canvas.text(gx, gy + 170, "MEDIAN OF REPEATS, LOG-LOG", {40, 40, 40});
      continue;
    }
    const Case& c = cases[ci];
    double tmin = 1e9, tmax = 1e-9;
    for (const auto& [k, r] : sum)
      if (k.case_id == c.id && r.wall > 0 && std::isfinite(r.wall))
        tmin = std::min(tmin, r.wall), tmax = std::max(tmax, r.wall);
    if (tmax <= tmin) tmin = 0.01, tmax = 10;
    const double y0 = std::pow(10.0, std::floor(std::log10(tmin))),
                 y1 = std::pow(10.0, std::ceil(std::log10(tmax)));
    bench::Panel panel(canvas, gx, gy, pw, ph, 200, 20000, y0, y1, true, true);
    panel.frame(c.id, "VERTICES", "SECONDS");
    for (int s = 0; s < 4; ++s) {
      std::vector<double> xs, ys;
      for (int z = 0; z < 3; ++z) {
        auto it = sum.find({c.id, z, kSides[s]});
        if (it == sum.end() || it->second.vertices == 0) continue;
        xs.push_back(it->second.vertices), ys.push_back(it->second.wall);
      }
      panel.series(xs, ys, kColors[s], s);
    }
  }
  canvas.write_png(path);
}

void plot_angles(const std::vector<Case>& cases, const std::map<Key, Run>& sum, int size,
                 const std::string& path) {
  const int cols = 4, pw = 340, ph = 200, mx = 90, my = 60;
  const int rows = int((cases.size() + 1 + cols - 1) / cols);
  bench::Canvas canvas(cols * (pw + mx + 20), rows * (ph + my + 50) + 20);
  const int bins = 30;
  std::vector<double> edges(bins + 1);
  for (int b = 0; b <= bins; ++b) edges[b] = 2.0 * b;
  for (std::size_t ci = 0; ci <= cases.size(); ++ci) {
    const int gx = int(ci % cols) * (pw + mx + 20) + mx, gy = int(ci / cols) * (ph + my + 50) + 40;
    if (ci == cases.size()) {
      for (int s = 0; s < 4; ++s) {
        canvas.line(gx, gy + 20 + 30 * s, gx + 40, gy + 20 + 30 * s, kColors[s], 2);
        canvas.text(gx + 55, gy + 15 + 30 * s, kSides[s], {40, 40, 40});
      }
      canvas.text(gx, gy + 150, std::string("SMALLEST ANGLE PER TRIANGLE, SIZE ") + kSizeNames[size],
                  {40, 40, 40});
      canvas.text(gx, gy + 170, "SHARE OF TRIANGLES PER 2 DEG BIN", {40, 40, 40});
      continue;
    }
    const Case& c = cases[ci];
    std::vector<std::vector<double>> hist(4, std::vector<double>(bins, 0.0));
    double top = 0.05;
    for (int s = 0; s < 4; ++s) {
      auto it = sum.find({c.id, size, kSides[s]});
      if (it == sum.end() || it->second.min_angles.empty()) continue;
      for (double a : it->second.min_angles)
        hist[s][std::clamp(int(a / 2.0), 0, bins - 1)] += 1.0 / it->second.min_angles.size();
      for (double h : hist[s]) top = std::max(top, h);
    }
    bench::Panel panel(canvas, gx, gy, pw, ph, 0, 60, 0, top * 1.1, false, false);
    panel.frame(c.id, "DEGREES", "SHARE");
    panel.vline(30, {120, 120, 120});
    for (int s = 0; s < 4; ++s)
      if (sum.count({c.id, size, kSides[s]})) panel.steps(edges, hist[s], kColors[s]);
  }
  canvas.write_png(path);
}

std::string run_text(const char* cmd) {
  std::string out;
  if (FILE* p = popen(cmd, "r")) {
    char b[512];
    while (std::fgets(b, sizeof b, p)) out += b;
    pclose(p);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::string evdir = "bench/evolver", out = "bench/results";
  std::vector<int> repeats = {3, 3, 1}, gd_repeats = {3, 1, 1}, sizes = {0, 1, 2};
  std::vector<std::string> only;
  std::array<double, 3> plateau_limit = {60, 150, 300};
  bool quick = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) { std::fprintf(stderr, "%s needs a value\n", a.c_str()); std::exit(2); }
      return argv[++i];
    };
    auto ints = [&](const std::string& s) {
      std::vector<int> v;
      for (const std::string& x : split(s, ',')) v.push_back(std::atoi(x.c_str()));
      return v;
    };
    if (a == "--evolver-dir") evdir = next();
    else if (a == "--out") out = next();
    else if (a == "--quick") quick = true;
    else if (a == "--repeats") repeats = ints(next());
    else if (a == "--gd-repeats") gd_repeats = ints(next());
    else if (a == "--sizes") sizes = ints(next());
    else if (a == "--cases") only = split(next(), ',');
    else if (a == "--plateau-density") g_density_off = next() == "off";
    else if (a == "--plateau-limit") {
      const std::vector<int> v = ints(next());
      for (std::size_t k = 0; k < v.size() && k < 3; ++k) plateau_limit[k] = v[k];
    }
    else {
      std::fprintf(stderr, "usage: %s [--evolver-dir D] [--out D] [--quick] [--repeats a,b,c] "
                           "[--gd-repeats a,b,c] [--sizes 0,1,2] [--cases id,...] "
                           "[--plateau-density default|off] [--plateau-limit s500,s2k,s8k]\n", argv[0]);
      return 2;
    }
  }
  if (quick) sizes = {0}, repeats = {1, 1, 1}, gd_repeats = {1, 1, 1};
  while (repeats.size() < 3) repeats.push_back(1);
  while (gd_repeats.size() < 3) gd_repeats.push_back(1);
  char buf[4096];
  if (realpath(evdir.c_str(), buf)) evdir = buf;
  mkdir(out.c_str(), 0755);
  const std::string work = out + "/work";
  mkdir(work.c_str(), 0755);
  std::string work_abs = work;
  if (realpath(work.c_str(), buf)) work_abs = buf;

  std::vector<Case> cases;
  for (const Case& c : all_cases())
    if (only.empty() || std::find(only.begin(), only.end(), c.id) != only.end()) cases.push_back(c);

  const std::time_t t_start = std::time(nullptr);
  char date[64];
  std::strftime(date, sizeof date, "%Y-%m-%d %H:%M UTC", std::gmtime(&t_start));
  const std::string load_start = loadavg();
  const double wall_start = now_s();
  std::map<Key, std::vector<Run>> runs;
  const bool has_field = HasPolishField<Problem>::value;

  for (int z : sizes)
    for (const Case& c : cases) {
      const int level = c.levels[z];
      const int nv = evolver_vertices(c, level);
      for (int best = 0; best < 2; ++best) {
        const int reps = best ? repeats[z] : gd_repeats[z];
        for (int k = 0; k < reps; ++k) {
          Run r = run_evolver(c, level, best, evdir, work_abs, 900);
          std::fprintf(stderr, "[%6.0fs] %-9s %-3s %-17s V %6d area %.10f maxd %s min %5.1f <30 %5.3f cpu %7.2f wall %7.2f t1e-4 %7.2f %s\n",
                       now_s() - wall_start, c.id.c_str(), kSizeNames[z], r.side.c_str(), r.vertices,
                       r.area, fmt("%.2e", r.maxd).c_str(), r.min_angle, r.frac30, r.cpu, r.wall, r.t1e4,
                       r.status.c_str());
          runs[{c.id, z, r.side}].push_back(r);
        }
      }
      for (int k = 0; k < repeats[z]; ++k) {
        auto [np, pol] = run_plateau(c, nv, plateau_limit[z]);
        for (Run* r : {&np, &pol}) {
          std::fprintf(stderr, "[%6.0fs] %-9s %-3s %-17s V %6d area %.10f maxd %s min %5.1f <30 %5.3f cpu %7.2f wall %7.2f t1e-4 %7.2f its %d %s\n",
                       now_s() - wall_start, c.id.c_str(), kSizeNames[z], r->side.c_str(), r->vertices,
                       r->area, fmt("%.2e", r->maxd).c_str(), r->min_angle, r->frac30, r->cpu, r->wall, r->t1e4,
                       r->iterations, r->status.c_str());
          runs[{c.id, z, r->side}].push_back(*r);
        }
        if (np.status != "ok") break;  // a limit or a failure: one run says it
      }
    }
  const std::string load_end = loadavg();
  const double total = now_s() - wall_start;

  std::map<Key, Run> sum;
  for (const auto& [k, v] : runs) sum[k] = summarise(v);

  // Raw CSV of every run.
  {
    std::ofstream csv(out + "/compare.csv");
    csv << "case,size,side,vertices,faces,area,rel_err,maxd,min_angle,max_angle,frac_below_30,cpu_s,"
           "wall_s,t_1e-4_s,iterations,load1,status\n";
    for (const auto& [k, v] : runs)
      for (const Run& r : v) {
        char b[512];
        std::snprintf(b, sizeof b, "%s,%s,%s,%d,%d,%.12g,%.4e,%.4e,%.3f,%.3f,%.5f,%.4f,%.4f,%.4f,%d,%.2f,\"%s\"\n",
                      k.case_id.c_str(), kSizeNames[k.size], r.side.c_str(), r.vertices, r.faces,
                      r.area, r.rel_err, r.maxd, r.min_angle, r.max_angle, r.frac30, r.cpu, r.wall,
                      r.t1e4, r.iterations, r.load, r.status.c_str());
        csv << b;
      }
  }

  std::ostringstream md;
  md << "# Plateau against Surface Evolver\n\n";
  md << "Run " << date << " on " << sysconf(_SC_NPROCESSORS_ONLN) << " cores (nproc), OpenMP "
     << omp_get_max_threads() << " threads for Plateau (Evolver is single-threaded); load average "
     << load_start << " at the start, " << load_end << " at the end; " << fmt("%.0f", total)
     << " s in all. The machine is shared: absolute times are noisy, ratios from this run are what "
        "count. Plateau commit: " << (std::getenv("PLATEAU_BENCH_GIT") ? std::getenv("PLATEAU_BENCH_GIT") : "?")
     << ". " << run_text("evolver -V 2>&1 | grep -m1 -i 'evolver'") << ".\n\n";
  md << "Sides: **evolver-gd** refine to the level, then plain `g` until |dE| over 10 steps < 1e-9 E "
        "or 4000 steps; **evolver-best** `g 10; u; V; u;` Newton (`hessian` until a step changes E by "
        "< 1e-12 E, at most 15), then per level `r; g 5; u; V; u;` Newton; **plateau-nopolish** "
        "`solve()` with `Problem::polish` off; **plateau+polish** the same state followed by "
        "`polish()` with its default options (what `solve()` does by default"
     << (has_field ? ", Problem::polish = true" : "; this build has no Problem::polish field yet")
     << "), times cumulative. Plateau density control between rounds: "
     << (!HasDensity<SolverOptions>::value ? "not in this build"
         : g_density_off ? "**off** (SolverOptions::density_control = false, --plateau-density off)"
                         : "the default (on)")
     << ". Plateau: default problem settings (tolerance 1e-7, sliding "
        "boundaries, Poisson-disk start), vertex count = Evolver's at that level; time includes "
        "building the initial mesh. Evolver: its CPU `clock` and the wall time between trace lines "
        "of the evolution (the datafile load is excluded). Every metric is computed by the same "
        "code on each side's final mesh. **t→1e-4**: wall time after which the area stays within "
        "1e-4 of the final area. Times are medians of the repeats (runs column); quality is that of "
        "the first run. Reference areas: analytic, except the saddle (Evolver Lagrange-6, "
        "3.826973666276) and the rings (two disks, 2π). maxd: max vertex distance to the analytic "
        "surface (catenoid r = cosh z; cap sphere; sphere of volume 1 about the volume centroid; "
        "rings: the two unit disks).\n\n";
  md << "| case | size | side | V | area | rel.err | maxd | min∠ | %<30° | cpu s | wall s | t→1e-4 s | runs | status |\n";
  md << "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n";
  for (int z : sizes)
    for (const Case& c : cases)
      for (const char* side : kSides) {
        auto it = sum.find({c.id, z, side});
        if (it == sum.end()) continue;
        const Run& r = it->second;
        md << "| " << c.label << " | " << kSizeNames[z] << " | " << side << " | " << r.vertices
           << " | " << fmt("%.8f", r.area) << " | " << fmt("%+.2e", r.rel_err) << " | "
           << fmt("%.2e", r.maxd) << " | " << fmt("%.1f", r.min_angle) << " | "
           << fmt("%.1f", 100 * r.frac30) << " | " << fmt("%.2f", r.cpu) << " | "
           << fmt("%.2f", r.wall) << " | " << fmt("%.2f", r.t1e4) << " | "
           << runs[{c.id, z, side}].size() << " | " << r.status << " |\n";
      }

  // The speed, angle and distance aims, from the same run.
  md << "\n## Aims, ratios from this run\n\n";
  md << "Time: Plateau+polish wall (and CPU) over evolver-best's, at 2k and 8k (aim: <= 1). Angle: "
        "Plateau's smallest angle (aim: >= 35°). Distance: Plateau+polish maxd over evolver-best's "
        "on the caps and the sphere (aim: <= 2; V columns show how equal the vertex counts are).\n\n";
  md << "| case | size | V evolver / plateau | wall ratio | cpu ratio | time aim | min∠ plateau+polish (nopolish) | angle aim | maxd ratio | distance aim |\n";
  md << "|---|---|---|---:|---:|---|---|---|---:|---|\n";
  int time_pass = 0, time_total = 0, angle_pass = 0, angle_total = 0, dist_pass = 0, dist_total = 0;
  for (int z : sizes)
    for (const Case& c : cases) {
      auto e = sum.find({c.id, z, "evolver-best"});
      auto p = sum.find({c.id, z, "plateau+polish"});
      auto q = sum.find({c.id, z, "plateau-nopolish"});
      if (e == sum.end() || p == sum.end() || q == sum.end()) continue;
      const double wr = p->second.wall / e->second.wall, cr = p->second.cpu / e->second.cpu;
      std::string time_aim = "–";
      if (z >= 1) {
        const bool okk = wr <= 1.0 && p->second.status == "ok";
        time_aim = okk ? "holds" : "fails";
        ++time_total, time_pass += okk;
      }
      const double amin = std::min(p->second.min_angle, q->second.min_angle);
      const bool aok = p->second.min_angle >= 35.0;
      ++angle_total, angle_pass += aok;
      std::string dist_aim = "–";
      double dr = std::nan("");
      if (c.shape == Shape::Cap || c.shape == Shape::Cube) {
        dr = p->second.maxd / e->second.maxd;
        const bool dok = dr <= 2.0;
        dist_aim = dok ? "holds" : "fails";
        ++dist_total, dist_pass += dok;
      }
      (void)amin;
      md << "| " << c.label << " | " << kSizeNames[z] << " | " << e->second.vertices << " / "
         << p->second.vertices << " | " << fmt("%.2f", wr) << " | " << fmt("%.2f", cr) << " | "
         << time_aim << " | " << fmt("%.1f", p->second.min_angle) << " ("
         << fmt("%.1f", q->second.min_angle) << ") | " << (aok ? "holds" : "fails") << " | "
         << fmt("%.2f", dr) << " | " << dist_aim << " |\n";
    }
  md << "\nTime aim holds on " << time_pass << " of " << time_total << " cases at 2k/8k; angle aim on "
     << angle_pass << " of " << angle_total << "; distance aim on " << dist_pass << " of "
     << dist_total << ".\n";

  plot_times(cases, sum, out + "/time_vs_vertices.png");
  md << "\n![wall time against vertex count](time_vs_vertices.png)\n";
  for (int z : sizes) {
    const std::string name = std::string("angles_") + kSizeNames[z] + ".png";
    plot_angles(cases, sum, z, out + "/" + name);
    md << "\n![smallest-angle histograms, size " << kSizeNames[z] << "](" << name << ")\n";
  }
  std::ofstream(out + "/compare.md") << md.str();
  std::fputs(md.str().c_str(), stdout);
  return 0;
}
