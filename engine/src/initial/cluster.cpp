// Initial meshes for bubble clusters: the balls about the bodies' centres, cut into their power
// cells (each body owns the points of its ball where its power |x - c|^2 - r^2 is the smallest)
// and by the support plane.
//
// The cluster's films are pieces of simple carriers: the outer sheet of body i lies on its
// sphere, the wall between i and j on their radical plane. Each sheet is its carrier cut by
// half-spaces (power comparisons are linear once the carrier fixes one power), so its border
// lies on circles (sphere against plane) and lines (plane against plane): the Plateau borders
// C_ij, the triple lines of three walls and the contact lines on the support. Those are sampled
// once, at the common spacing h, and every sheet meeting there uses the same vertices, so a
// Plateau border edge carries the faces of its three sheets. Interiors get Poisson-disk samples
// half a spacing clear of the border; a sheet is then the Delaunay triangulation of its
// samples (planar for walls; the convex hull, via stereographic projection, for spheres) with
// the triangles outside the sheet dropped. Border edges survive because the sheet's side of
// each border carrier is empty of samples within the clearance: an empty circle runs through
// any two consecutive border samples.
#include "initial/builders.hpp"

#include "initial/sampling.hpp"
#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <vector>

namespace plateau::engine::detail {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
constexpr int kCandidates = 30;     // Bridson's k
constexpr int kMinCircle = 6;       // vertices on a whole border circle
constexpr int kAreaSamples = 4096;  // quasi-uniform points per carrier for the area estimates
// Bridson radius per border spacing h: sampler density kBridsonDensity / r^2 equals the vertex
// density 2 / (sqrt(3) h^2) of equilateral triangles of side h.
const double kPoissonPerSpacing = std::sqrt(kBridsonDensity * std::sqrt(3.0) / 2.0);
// Interior samples keep this many spacings away from the border (as the disk builder does).
constexpr double kClearance = 0.5;
// Border edges shorter than this many spacings make the interior spacing graded around them.
constexpr double kSmallFeature = 0.5;
// ... but not below this many: the refinement around a feature of spacing l costs about
// (2 pi / grading^2) ln(h / l) extra vertices, and an ever smaller feature is a degenerate layout
// that no spacing repairs.
constexpr double kSmallestSpacing = 0.03;

std::string body_field(int k) { return "/bodies/" + std::to_string(k); }

struct Ball {
  Vec3 c = Vec3::Zero();
  double r = 1.0;
};

// The closed half-space a.x + b >= 0 with |a| = 1, so eval is the signed distance to its plane.
struct HalfSpace {
  Vec3 a = Vec3::UnitZ();
  double b = 0.0;
  double eval(const Vec3& x) const { return a.dot(x) + b; }
};

// Where body k's power is at least body i's: power_k - power_i = 2 x.(c_i - c_k) + const.
HalfSpace power_side(const Ball& i, const Ball& k) {
  const Vec3 a = 2.0 * (i.c - k.c);
  const double b = k.c.squaredNorm() - k.r * k.r - i.c.squaredNorm() + i.r * i.r;
  const double n = a.norm();
  return {a / n, b / n};
}

struct Circle {
  Vec3 o = Vec3::Zero(), w = Vec3::UnitZ(), u = Vec3::UnitX(), v = Vec3::UnitY();
  double rho = 1.0;
  Vec3 at(double t) const { return o + rho * (std::cos(t) * u + std::sin(t) * v); }
};

Circle make_circle(const Vec3& o, const Vec3& w, double rho) {
  Circle c;
  c.o = o;
  c.w = w.normalized();
  c.u = c.w.unitOrthogonal();
  c.v = c.w.cross(c.u);
  c.rho = rho;
  return c;
}

struct Line {
  Vec3 p = Vec3::Zero(), u = Vec3::UnitX();
  Vec3 at(double t) const { return p + t * u; }
};

// The line where the planes of two half-spaces meet; false when they are (nearly) parallel.
bool plane_line(const HalfSpace& h1, const HalfSpace& h2, Line& line) {
  const Vec3 u = h1.a.cross(h2.a);
  const double n2 = u.squaredNorm();
  if (n2 < 1e-12) return false;
  const double e1 = -h1.b, e2 = -h2.b;  // a . x = e on each plane
  line.p = (e1 * h2.a.cross(u) + e2 * u.cross(h1.a)) / n2;
  line.u = u / std::sqrt(n2);
  return true;
}

double wrap_angle(double t) {
  t = std::fmod(t, kTwoPi);
  return t < 0.0 ? t + kTwoPi : t;
}

// Parameter intervals [t0, t1] (t0 in [0, 2 pi), t1 > t0) of the circle where every half-space
// holds; {0, 2 pi} and whole = true for the whole circle.
std::vector<std::array<double, 2>> allowed_arcs(const Circle& c, const std::vector<HalfSpace>& hs,
                                                bool& whole) {
  whole = false;
  std::vector<double> roots;
  for (const HalfSpace& h : hs) {
    // On the circle h = C + A cos t + B sin t.
    const double C = h.eval(c.o), A = c.rho * h.a.dot(c.u), B = c.rho * h.a.dot(c.v);
    const double R = std::hypot(A, B);
    if (C >= R) continue;
    if (C <= -R) return {};
    const double phi = std::atan2(B, A), delta = std::acos(-C / R);
    roots.push_back(wrap_angle(phi + delta));
    roots.push_back(wrap_angle(phi - delta));
  }
  auto holds = [&](double t) {
    const Vec3 x = c.at(t);
    for (const HalfSpace& h : hs)
      if (h.eval(x) < 0.0) return false;
    return true;
  };
  if (roots.empty()) {
    if (!holds(0.0)) return {};
    whole = true;
    return {{0.0, kTwoPi}};
  }
  std::sort(roots.begin(), roots.end());
  const int n = static_cast<int>(roots.size());
  std::vector<std::array<double, 2>> arcs;
  for (int k = 0; k < n; ++k) {
    const double t0 = roots[k], t1 = k + 1 < n ? roots[k + 1] : roots[0] + kTwoPi;
    if (t1 - t0 < 1e-12 || !holds(0.5 * (t0 + t1))) continue;
    if (!arcs.empty() && std::abs(arcs.back()[1] - t0) < 1e-12) {
      arcs.back()[1] = t1;  // a tangent constraint split nothing off
    } else {
      arcs.push_back({t0, t1});
    }
  }
  if (arcs.size() > 1 && std::abs(arcs.back()[1] - (arcs.front()[0] + kTwoPi)) < 1e-12) {
    arcs.front() = {arcs.back()[0], arcs.front()[1] + kTwoPi};  // the last arc runs on into the first
    arcs.pop_back();
  }
  if (arcs.size() == 1 && arcs[0][1] - arcs[0][0] >= kTwoPi - 1e-12) {
    whole = true;
    return {{0.0, kTwoPi}};
  }
  return arcs;
}

// The parameter interval of the line inside the ball where every half-space holds.
bool allowed_segment(const Line& l, const Ball& ball, const std::vector<HalfSpace>& hs,
                     double& t0, double& t1) {
  const Vec3 q = l.p - ball.c;
  const double bq = l.u.dot(q), disc = bq * bq - (q.squaredNorm() - ball.r * ball.r);
  if (!(disc > 0.0)) return false;
  const double s = std::sqrt(disc);
  t0 = -bq - s;
  t1 = -bq + s;
  for (const HalfSpace& h : hs) {
    const double A = h.a.dot(l.u), C = h.eval(l.p);
    if (std::abs(A) < 1e-14) {
      if (C < 0.0) return false;
    } else if (A > 0.0) {
      t0 = std::max(t0, -C / A);
    } else {
      t1 = std::min(t1, -C / A);
    }
  }
  return t1 > t0;
}

// A border piece: an arc of circles[carrier] or a segment of lines[carrier], with the sheets it
// bounds and its sampled vertices in order (closed: the last joins the first).
struct Piece {
  bool on_circle = true;
  int carrier = -1;
  double t0 = 0.0, t1 = 0.0;
  bool closed = false;
  bool on_support = false;
  std::vector<int> sheets;
  Vec3 end0 = Vec3::Zero(), end1 = Vec3::Zero();
  double length = 0.0;
};

// A film sheet: the outer sheet of `body` (on its sphere) or the wall between `body` and `other`
// (on their radical plane, inside the disk of their border circle), cut by `cuts`.
struct Sheet {
  bool sphere = true;
  int body = -1, other = -1;
  Ball ball;                    // sphere carrier
  Circle disk;                  // wall: plane frame and disk
  std::vector<HalfSpace> cuts;  // the sheet is its carrier where all hold
  std::vector<int> pieces;
  double area = 0.0;            // quasi-Monte-Carlo estimate
  FaceBodies sides;

  bool contains(const Vec3& x, double tol) const {
    if (!sphere && disk.rho - (x - disk.o).norm() < tol) return false;
    for (const HalfSpace& h : cuts)
      if (h.eval(x) < tol) return false;
    return true;
  }
};

struct Geometry {
  std::vector<Ball> balls;
  std::vector<Circle> circles;
  std::vector<Line> lines;
  std::vector<Piece> pieces;
  std::vector<Sheet> sheets;
  double scale = 1.0;
};

double piece_distance(const Geometry& g, const Piece& p, const Vec3& x) {
  if (p.on_circle) {
    const Circle& c = g.circles[p.carrier];
    const Vec3 d = x - c.o;
    const double along = d.dot(c.w);
    const Vec3 q = d - along * c.w;
    const double qn = q.norm();
    if (qn < 1e-300) return std::hypot(along, c.rho);
    if (!p.closed) {
      double t = std::atan2(q.dot(c.v), q.dot(c.u));
      while (t < p.t0) t += kTwoPi;
      if (t > p.t1) return std::min((x - p.end0).norm(), (x - p.end1).norm());
    }
    return std::hypot(along, qn - c.rho);
  }
  const Line& l = g.lines[p.carrier];
  const double t = std::clamp((x - l.p).dot(l.u), p.t0, p.t1);
  return (x - l.at(t)).norm();
}

Vec3 piece_point(const Geometry& g, const Piece& p, double t) {
  return p.on_circle ? g.circles[p.carrier].at(t) : g.lines[p.carrier].at(t);
}

void add_arcs(Geometry& g, const Circle& c, const std::vector<HalfSpace>& cuts,
              std::vector<int> sheets, bool on_support) {
  bool whole = false;
  const auto arcs = allowed_arcs(c, cuts, whole);
  if (arcs.empty()) return;
  g.circles.push_back(c);
  for (const auto& [t0, t1] : arcs) {
    Piece p;
    p.on_circle = true;
    p.carrier = static_cast<int>(g.circles.size()) - 1;
    p.t0 = t0;
    p.t1 = t1;
    p.closed = whole;
    p.on_support = on_support;
    p.sheets = sheets;
    p.length = c.rho * (t1 - t0);
    p.end0 = c.at(t0);
    p.end1 = c.at(t1);
    if (p.length > 1e-9 * g.scale) g.pieces.push_back(p);
  }
}

void add_segment(Geometry& g, const Line& l, const Ball& ball, const std::vector<HalfSpace>& cuts,
                 std::vector<int> sheets, bool on_support) {
  double t0 = 0.0, t1 = 0.0;
  if (!allowed_segment(l, ball, cuts, t0, t1) || t1 - t0 <= 1e-9 * g.scale) return;
  g.lines.push_back(l);
  Piece p;
  p.on_circle = false;
  p.carrier = static_cast<int>(g.lines.size()) - 1;
  p.t0 = t0;
  p.t1 = t1;
  p.on_support = on_support;
  p.sheets = std::move(sheets);
  p.length = t1 - t0;
  p.end0 = l.at(t0);
  p.end1 = l.at(t1);
  g.pieces.push_back(p);
}

// Sheets and border pieces of the cluster. Coordinates are relative to the cluster's centroid.
Geometry build_geometry(const std::vector<Ball>& balls, const HalfSpace* support) {
  Geometry g;
  g.balls = balls;
  const int n = static_cast<int>(balls.size());
  g.scale = 0.0;
  for (const Ball& b : balls) g.scale = std::max(g.scale, b.r);
  auto overlap = [&](int i, int j) {
    return (balls[i].c - balls[j].c).norm() < balls[i].r + balls[j].r;
  };
  // Outer sheets first (sheet i = body i), then one wall per overlapping pair.
  for (int i = 0; i < n; ++i) {
    Sheet s;
    s.sphere = true;
    s.body = i;
    s.ball = balls[i];
    for (int k = 0; k < n; ++k)
      if (k != i && overlap(i, k)) s.cuts.push_back(power_side(balls[i], balls[k]));
    if (support) s.cuts.push_back(*support);
    s.sides = {i, -1};
    g.sheets.push_back(s);
  }
  std::vector<std::vector<int>> wall(n, std::vector<int>(n, -1));
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (!overlap(i, j)) continue;
      const Vec3 cij = balls[j].c - balls[i].c;
      const double d = cij.norm();
      const double si = (d * d + balls[i].r * balls[i].r - balls[j].r * balls[j].r) / (2.0 * d);
      const double rho2 = balls[i].r * balls[i].r - si * si;
      if (!(rho2 > 0.0)) continue;
      Sheet s;
      s.sphere = false;
      s.body = i;
      s.other = j;
      s.disk = make_circle(balls[i].c + si * cij / d, cij, std::sqrt(rho2));
      for (int k = 0; k < n; ++k)
        if (k != i && k != j && overlap(i, k) && overlap(j, k))
          s.cuts.push_back(power_side(balls[i], balls[k]));
      if (support) s.cuts.push_back(*support);
      s.sides = {i, j};
      wall[i][j] = wall[j][i] = static_cast<int>(g.sheets.size());
      g.sheets.push_back(s);
    }
  }
  // Plateau borders: the circle of each wall, where the two outer sheets and the wall meet.
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const int w = wall[i][j];
      if (w < 0) continue;
      add_arcs(g, g.sheets[w].disk, g.sheets[w].cuts, {i, j, w}, false);
    }
  }
  // Triple lines, where three walls meet, inside all three balls.
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      for (int k = j + 1; k < n; ++k) {
        if (wall[i][j] < 0 || wall[i][k] < 0 || wall[j][k] < 0) continue;
        Line l;
        if (!plane_line(power_side(balls[i], balls[j]), power_side(balls[i], balls[k]), l)) continue;
        std::vector<HalfSpace> cuts;
        for (int m = 0; m < n; ++m)
          if (m != i && m != j && m != k && overlap(i, m)) cuts.push_back(power_side(balls[i], balls[m]));
        if (support) cuts.push_back(*support);
        add_segment(g, l, balls[i], cuts, {wall[i][j], wall[i][k], wall[j][k]}, false);
      }
    }
  }
  // Contact lines: each outer sheet's circle on the support, each wall's segment on it.
  if (support) {
    for (int i = 0; i < n; ++i) {
      const double d = support->eval(balls[i].c);
      if (std::abs(d) >= balls[i].r) continue;
      const Circle c = make_circle(balls[i].c - d * support->a, support->a,
                                   std::sqrt(balls[i].r * balls[i].r - d * d));
      std::vector<HalfSpace> cuts(g.sheets[i].cuts.begin(), g.sheets[i].cuts.end() - 1);
      add_arcs(g, c, cuts, {i}, true);
    }
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        const int w = wall[i][j];
        if (w < 0) continue;
        Line l;
        if (!plane_line(power_side(balls[i], balls[j]), *support, l)) continue;
        std::vector<HalfSpace> cuts(g.sheets[w].cuts.begin(), g.sheets[w].cuts.end() - 1);
        add_segment(g, l, balls[i], cuts, {w}, true);
      }
    }
  }
  for (int p = 0; p < static_cast<int>(g.pieces.size()); ++p)
    for (int s : g.pieces[p].sheets) g.sheets[s].pieces.push_back(p);

  // Areas from quasi-uniform points: Fibonacci points on spheres, a sunflower in wall disks.
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (Sheet& s : g.sheets) {
    int inside = 0;
    for (int k = 0; k < kAreaSamples; ++k) {
      Vec3 x;
      if (s.sphere) {
        const double z = 1.0 - (2.0 * k + 1.0) / kAreaSamples, rxy = std::sqrt(1.0 - z * z);
        x = s.ball.c + s.ball.r * Vec3(rxy * std::cos(golden * k), rxy * std::sin(golden * k), z);
      } else {
        const double rr = s.disk.rho * std::sqrt((k + 0.5) / kAreaSamples);
        x = s.disk.o + rr * (std::cos(golden * k) * s.disk.u + std::sin(golden * k) * s.disk.v);
      }
      if (s.contains(x, 0.0)) ++inside;
    }
    const double total = s.sphere ? 4.0 * kPi * s.ball.r * s.ball.r : kPi * s.disk.rho * s.disk.rho;
    s.area = total * inside / kAreaSamples;
  }
  return g;
}

// Points on one carrier, each with its own spacing radius; two points conflict when closer than
// the mean of their radii. A hash grid of cells as wide as the largest radius answers queries.
class SpacedPoints {
 public:
  explicit SpacedPoints(double max_radius) : cell_(max_radius) {}
  bool clear_of(const Vec3& p, double radius) const {
    const std::array<long long, 3> c = cell(p);
    for (long long dx = -1; dx <= 1; ++dx)
      for (long long dy = -1; dy <= 1; ++dy)
        for (long long dz = -1; dz <= 1; ++dz) {
          const auto it = cells_.find(key({c[0] + dx, c[1] + dy, c[2] + dz}));
          if (it == cells_.end()) continue;
          for (int id : it->second) {
            const double d = 0.5 * (radius + radii_[id]);
            if ((pts_[id] - p).squaredNorm() < d * d) return false;
          }
        }
    return true;
  }
  void add(const Vec3& p, double radius) {
    cells_[key(cell(p))].push_back(static_cast<int>(pts_.size()));
    pts_.push_back(p);
    radii_.push_back(radius);
  }
  const std::vector<Vec3>& points() const { return pts_; }
  double radius(int i) const { return radii_[i]; }

 private:
  std::array<long long, 3> cell(const Vec3& p) const {
    return {static_cast<long long>(std::floor(p.x() / cell_)),
            static_cast<long long>(std::floor(p.y() / cell_)),
            static_cast<long long>(std::floor(p.z() / cell_))};
  }
  static std::uint64_t key(const std::array<long long, 3>& c) {
    const auto part = [](long long v) {
      return static_cast<std::uint64_t>(v + (1LL << 20)) & 0x1fffffULL;
    };
    return part(c[0]) | part(c[1]) << 21 | part(c[2]) << 42;
  }
  double cell_;
  std::unordered_map<std::uint64_t, std::vector<int>> cells_;
  std::vector<Vec3> pts_;
  std::vector<double> radii_;
};

Vec3 random_unit(std::mt19937_64& rng) {
  for (;;) {
    const Vec3 v(2.0 * uniform01(rng) - 1.0, 2.0 * uniform01(rng) - 1.0, 2.0 * uniform01(rng) - 1.0);
    const double n2 = v.squaredNorm();
    if (n2 > 1e-6 && n2 <= 1.0) return v / std::sqrt(n2);
  }
}

// A random unit vector of the plane orthogonal to unit n, by rejection (no sincos).
Vec3 random_tangent(const Vec3& t1, const Vec3& t2, std::mt19937_64& rng) {
  for (;;) {
    const double a = 2.0 * uniform01(rng) - 1.0, b = 2.0 * uniform01(rng) - 1.0;
    const double n2 = a * a + b * b;
    if (n2 > 1e-12 && n2 <= 1.0) return (a * t1 + b * t2) / std::sqrt(n2);
  }
}

// Interior samples of one sheet, clear of its border by kClearance spacings and of the border
// samples `fixed`: Bridson's algorithm on the carrier (Poisson), or rejection-thinned uniform
// points (Random). `fixed_spacing` is each border sample's border edge length: where it is
// short (a small border circle, a short piece between close junctions) the Poisson spacing
// shrinks to it and grows back to h at half the distance, so the triangles there stay shaped.
std::vector<Vec3> sample_sheet(const Geometry& g, const Sheet& s, const std::vector<Vec3>& fixed,
                               const std::vector<double>& fixed_spacing,
                               const std::vector<double>& piece_spacing, double h,
                               Sampling sampling, std::mt19937_64& rng) {
  constexpr double kGrading = 0.5;
  std::vector<int> small;
  for (std::size_t k = 0; k < fixed.size(); ++k)
    if (fixed_spacing[k] < kSmallFeature * h) small.push_back(static_cast<int>(k));
  auto spacing = [&](const Vec3& x) {
    double sp = h;
    for (int k : small) {
      const double floor = std::max(fixed_spacing[k], kSmallestSpacing * h);
      sp = std::min(sp, floor + kGrading * (x - fixed[k]).norm());
    }
    return sp;
  };
  // Clear of each border piece by half its own spacing too, or a sample beside a long border
  // edge next to a small feature could sit in that edge's empty circle and Delaunay would drop it.
  auto admissible = [&](const Vec3& x, double sp) {
    if (!s.contains(x, 0.0)) return false;
    for (int p : s.pieces) {
      const double clearance = kClearance * std::max(sp, std::min(h, piece_spacing[p]));
      if (piece_distance(g, g.pieces[p], x) < clearance) return false;
    }
    return true;
  };
  auto uniform_point = [&]() -> Vec3 {
    if (s.sphere) return s.ball.c + s.ball.r * random_unit(rng);
    for (;;) {
      const double a = 2.0 * uniform01(rng) - 1.0, b = 2.0 * uniform01(rng) - 1.0;
      if (a * a + b * b <= 1.0) return s.disk.o + s.disk.rho * (a * s.disk.u + b * s.disk.v);
    }
  };
  const bool random = sampling == Sampling::Random;
  const double max_radius = random ? 0.3 * h : kPoissonPerSpacing * h;
  SpacedPoints grid(max_radius);
  for (std::size_t k = 0; k < fixed.size(); ++k)
    grid.add(fixed[k], random || fixed_spacing[k] >= kSmallFeature * h
                           ? max_radius
                           : kPoissonPerSpacing * std::max(fixed_spacing[k], kSmallestSpacing * h));
  const int num_fixed = static_cast<int>(fixed.size());
  if (random) {
    // As many points as equilateral triangles of side h would need over the sheet, less the
    // half of the border vertices' share that lies outside it.
    double border = 0.0;
    for (int p : s.pieces) border += g.pieces[p].length;
    const long long count = std::llround(s.area * 2.0 / (std::sqrt(3.0) * h * h) - 0.5 * border / h);
    long long accepted = 0;
    const long long attempts = 200 * std::max(count, 0LL) + 10000;
    for (long long a = 0; a < attempts && accepted < count; ++a) {
      const Vec3 x = uniform_point();
      if (!admissible(x, h) || !grid.clear_of(x, max_radius)) continue;
      grid.add(x, max_radius);
      ++accepted;
    }
  } else {
    std::vector<int> active(num_fixed);
    for (int k = 0; k < num_fixed; ++k) active[k] = k;
    for (int attempt = 0; attempt < 1000; ++attempt) {
      const Vec3 x = uniform_point();
      const double sp = spacing(x);
      if (admissible(x, sp) && grid.clear_of(x, kPoissonPerSpacing * sp)) {
        active.push_back(static_cast<int>(grid.points().size()));
        grid.add(x, kPoissonPerSpacing * sp);
        break;
      }
    }
    while (!active.empty()) {
      const std::size_t pick = static_cast<std::size_t>(rng() % active.size());
      const Vec3 p = grid.points()[active[pick]];
      const double radius = grid.radius(active[pick]);
      // Sphere candidates at geodesic distance [g, 2g], g the arc of chord `radius`.
      const double arc = s.sphere ? 2.0 * std::asin(std::min(1.0, radius / (2.0 * s.ball.r))) : 0.0;
      bool placed = false;
      for (int k = 0; k < kCandidates && !placed; ++k) {
        Vec3 q;
        if (s.sphere) {
          const Vec3 e = (p - s.ball.c).normalized();
          const Vec3 t1 = e.unitOrthogonal(), t2 = e.cross(t1);
          const double phi = std::min(std::sqrt(arc * arc * (1.0 + 3.0 * uniform01(rng))), kPi);
          q = s.ball.c + s.ball.r * (std::cos(phi) * e + std::sin(phi) * random_tangent(t1, t2, rng));
        } else {
          const double d = radius * std::sqrt(1.0 + 3.0 * uniform01(rng));
          q = p + d * random_tangent(s.disk.u, s.disk.v, rng);
        }
        const double sp = small.empty() ? h : spacing(q);
        if (!admissible(q, sp) || !grid.clear_of(q, kPoissonPerSpacing * sp)) continue;
        active.push_back(static_cast<int>(grid.points().size()));
        grid.add(q, kPoissonPerSpacing * sp);
        placed = true;
      }
      if (!placed) {
        active[pick] = active.back();
        active.pop_back();
      }
    }
  }
  return std::vector<Vec3>(grid.points().begin() + num_fixed, grid.points().end());
}

// Keeps the faces of the pieces the border cuts the triangulation into that lie in the sheet.
// The border edges are edges of the triangulation and close up into loops, so each piece is all
// sheet or all outside; a piece is decided by the area-weighted vote of its faces' `inside`, so
// a sliver at a narrow place cannot misplace it.
std::vector<Face> sheet_pieces(const std::vector<Face>& faces, const std::vector<Vec3>& pts,
                               const std::vector<std::array<int, 2>>& border,
                               const std::function<bool(const Face&)>& inside) {
  const auto key = [](int a, int b) {
    return (static_cast<std::uint64_t>(std::min(a, b)) << 32) |
           static_cast<std::uint32_t>(std::max(a, b));
  };
  std::unordered_set<std::uint64_t> barrier;
  for (const auto& e : border) barrier.insert(key(e[0], e[1]));
  const int m = static_cast<int>(faces.size());
  std::vector<int> parent(m);
  for (int f = 0; f < m; ++f) parent[f] = f;
  const auto root = [&](int f) {
    while (parent[f] != f) f = parent[f] = parent[parent[f]];
    return f;
  };
  std::unordered_map<std::uint64_t, int> first_face;
  for (int f = 0; f < m; ++f) {
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t e = key(faces[f][k], faces[f][(k + 1) % 3]);
      if (barrier.count(e)) continue;
      const auto [it, fresh] = first_face.emplace(e, f);
      if (!fresh) parent[root(f)] = root(it->second);
    }
  }
  std::vector<double> vote(m, 0.0);
  for (int f = 0; f < m; ++f) {
    const Vec3 a = pts[faces[f][0]];
    const double area = (pts[faces[f][1]] - a).cross(pts[faces[f][2]] - a).norm();
    vote[root(f)] += inside(faces[f]) ? area : -area;
  }
  std::vector<Face> out;
  for (int f = 0; f < m; ++f)
    if (vote[root(f)] > 0.0) out.push_back(faces[f]);
  return out;
}

// Delaunay triangles of a sheet's samples (local indices into pts, the first `num_border` on its
// border, `border` its border edges), those inside the sheet, oriented along the sheet's normal
// (out of body `inside`).
std::vector<Face> triangulate_sheet(const Sheet& s, const std::vector<Vec3>& pts, int num_border,
                                    const std::vector<std::array<int, 2>>& border, double h) {
  const int n = static_cast<int>(pts.size());
  const double tol = 1e-6 * h;
  if (n < 3) return {};
  if (!s.sphere) {
    std::vector<double> xy(2 * n);
    for (int k = 0; k < n; ++k) {
      const Vec3 d = pts[k] - s.disk.o;
      xy[2 * k] = d.dot(s.disk.u);
      xy[2 * k + 1] = d.dot(s.disk.v);
    }
    // Counter-clockwise in (u, v) with u x v = w: normals along w, from `body` into `other`.
    return sheet_pieces(delaunay_2d(xy), pts, border, [&](const Face& f) {
      return s.contains((pts[f[0]] + pts[f[1]] + pts[f[2]]) / 3.0, tol);
    });
  }
  // Sphere: the spherical Delaunay triangulation is the convex hull. Stereographic projection
  // from an interior sample (on no border circle, so no border maps to a line) turns it into
  // the planar one of the other samples; the pole's fan closes it. A sheet too small for an
  // interior sample projects from the point of its sphere deepest in a cut instead, which lies
  // in no small triangle's empty cap.
  const Vec3 c = s.ball.c;
  const double r = s.ball.r;
  int pole = num_border < n ? num_border : -1;
  Vec3 pole_dir;
  if (pole >= 0) {
    pole_dir = (pts[pole] - c).normalized();
  } else {
    double best = -1.0;
    pole_dir = Vec3::UnitZ();
    for (const HalfSpace& hs : s.cuts) {
      const Vec3 candidate = -hs.a;
      double nearest = 1e300;
      for (const Vec3& p : pts) nearest = std::min(nearest, (c + r * candidate - p).norm());
      if (nearest > best) {
        best = nearest;
        pole_dir = candidate;
      }
    }
  }
  const Eigen::Quaterniond to_pole = Eigen::Quaterniond::FromTwoVectors(pole_dir, Vec3::UnitZ());
  std::vector<int> planar_index;
  std::vector<double> xy;
  for (int k = 0; k < n; ++k) {
    if (k == pole) continue;
    const Vec3 q = to_pole * ((pts[k] - c) / r);
    const double d = 1.0 - q.z();
    if (!(d > 1e-14)) continue;  // only when projecting from a non-sample that hits one
    planar_index.push_back(k);
    xy.push_back(q.x() / d);
    xy.push_back(q.y() / d);
  }
  std::vector<Face> faces = delaunay_2d(xy);
  for (Face& f : faces)
    for (int& v : f) v = planar_index[v];
  if (pole >= 0) {
    auto key = [](int a, int b) {
      return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b);
    };
    std::vector<std::uint64_t> half;
    half.reserve(3 * faces.size());
    for (const Face& f : faces)
      for (int k = 0; k < 3; ++k) half.push_back(key(f[k], f[(k + 1) % 3]));
    std::sort(half.begin(), half.end());
    const std::size_t planar = faces.size();
    for (std::size_t i = 0; i < planar; ++i) {
      const Face f = faces[i];
      for (int k = 0; k < 3; ++k) {
        const int a = f[k], b = f[(k + 1) % 3];
        if (!std::binary_search(half.begin(), half.end(), key(b, a))) faces.push_back({b, a, pole});
      }
    }
  }
  // Counter-clockwise in the projection is clockwise seen from outside (near the antipode of
  // the pole the map is (x, y) / 2 viewed from +z, where the outward normal is -z): reverse.
  for (Face& f : faces) std::swap(f[1], f[2]);
  return sheet_pieces(faces, pts, border, [&](const Face& f) {
    const Vec3 a = pts[f[0]], b = pts[f[1]], cc = pts[f[2]];
    const Vec3 q = (a + b + cc) / 3.0 - c;
    // A face whose empty cap (on its normal's side) passes the hemisphere spans a hole.
    if (!((b - a).cross(cc - a).dot(q) > 0.0)) return false;
    // The centroid's radial image lies in the face's geodesic triangle.
    return s.contains(c + r * q.normalized(), tol);
  });
}

struct Built {
  Mesh mesh;
  std::vector<FaceBodies> sides;
  std::vector<char> on_support;
};

Built mesh_cluster(const Geometry& g, double h, const Problem& problem) {
  std::mt19937_64 rng(problem.seed);
  std::vector<Vec3> pts;
  std::vector<char> on_support;
  // Junction points (piece ends) are merged by position: each is computed on every carrier
  // through it, equal up to rounding.
  const double merge = 1e-7 * g.scale;
  std::vector<int> junctions;
  auto junction = [&](const Vec3& p, bool support) {
    for (int v : junctions) {
      if ((pts[v] - p).norm() < merge) {
        on_support[v] = on_support[v] || support;
        return v;
      }
    }
    pts.push_back(p);
    on_support.push_back(support);
    junctions.push_back(static_cast<int>(pts.size()) - 1);
    return junctions.back();
  };
  std::vector<std::vector<int>> piece_vertices(g.pieces.size());
  for (std::size_t pi = 0; pi < g.pieces.size(); ++pi) {
    const Piece& p = g.pieces[pi];
    std::vector<int>& verts = piece_vertices[pi];
    if (p.closed) {
      const int segments = std::max(kMinCircle, static_cast<int>(std::lround(p.length / h)));
      const double phase = uniform01(rng) * kTwoPi / segments;
      for (int k = 0; k < segments; ++k) {
        pts.push_back(piece_point(g, p, phase + kTwoPi * k / segments));
        on_support.push_back(p.on_support);
        verts.push_back(static_cast<int>(pts.size()) - 1);
      }
      continue;
    }
    const int segments = std::max(1, static_cast<int>(std::lround(p.length / h)));
    verts.push_back(junction(p.end0, p.on_support));
    for (int k = 1; k < segments; ++k) {
      pts.push_back(piece_point(g, p, p.t0 + (p.t1 - p.t0) * k / segments));
      on_support.push_back(p.on_support);
      verts.push_back(static_cast<int>(pts.size()) - 1);
    }
    verts.push_back(junction(p.end1, p.on_support));
    if (verts.front() == verts.back() && segments == 1) verts.pop_back();
  }

  // Two one-edge pieces joining the same two junctions (an arc and the chord a triple line or
  // contact line draws across it, at a spacing coarser than the sliver of sheet between them)
  // would make one edge of both; a midpoint on all but one keeps their sheets apart.
  {
    std::map<std::pair<int, int>, int> single;
    for (std::size_t pi = 0; pi < g.pieces.size(); ++pi) {
      std::vector<int>& verts = piece_vertices[pi];
      if (g.pieces[pi].closed || verts.size() != 2) continue;
      const std::pair<int, int> key = std::minmax(verts[0], verts[1]);
      if (single.emplace(key, static_cast<int>(pi)).second) continue;
      // Prefer splitting an arc; a segment stays straight.
      std::size_t split = pi;
      if (!g.pieces[pi].on_circle && g.pieces[single[key]].on_circle) {
        split = static_cast<std::size_t>(single[key]);
        single[key] = static_cast<int>(pi);
      }
      const Piece& p = g.pieces[split];
      pts.push_back(piece_point(g, p, 0.5 * (p.t0 + p.t1)));
      on_support.push_back(p.on_support);
      std::vector<int>& sv = piece_vertices[split];
      sv.insert(sv.begin() + 1, static_cast<int>(pts.size()) - 1);
    }
  }
  // Each border vertex's shortest border edge, and each piece's spacing.
  std::vector<double> border_spacing(pts.size(), 1e300), piece_spacing(g.pieces.size(), h);
  for (std::size_t pi = 0; pi < g.pieces.size(); ++pi) {
    const std::vector<int>& verts = piece_vertices[pi];
    const std::size_t m = verts.size();
    const std::size_t edges = g.pieces[pi].closed ? m : m - 1;
    if (edges > 0) piece_spacing[pi] = g.pieces[pi].length / static_cast<double>(edges);
    for (std::size_t k = 0; k < edges; ++k) {
      const int a = verts[k], b = verts[(k + 1) % m];
      const double len = (pts[a] - pts[b]).norm();
      border_spacing[a] = std::min(border_spacing[a], len);
      border_spacing[b] = std::min(border_spacing[b], len);
    }
  }
  Built out;
  std::vector<int> face_sheet;
  for (std::size_t si = 0; si < g.sheets.size(); ++si) {
    const Sheet& s = g.sheets[si];
    // The sheet's border vertices (global ids, once each), then its interior samples.
    std::vector<int> global;
    for (int p : s.pieces)
      for (int v : piece_vertices[p]) global.push_back(v);
    std::sort(global.begin(), global.end());
    global.erase(std::unique(global.begin(), global.end()), global.end());
    if (s.pieces.empty()) {
      // Without a border a sheet is all of its carrier or nothing; only a sphere can be whole.
      if (!s.sphere || !s.contains(s.ball.c + s.ball.r * Vec3::UnitZ(), 0.0)) continue;
    }
    std::vector<Vec3> local;
    std::vector<double> local_spacing;
    for (int v : global) {
      local.push_back(pts[v]);
      local_spacing.push_back(border_spacing[v]);
    }
    const int num_border = static_cast<int>(local.size());
    const std::vector<Vec3> interior =
        sample_sheet(g, s, local, local_spacing, piece_spacing, h, problem.sampling, rng);
    for (const Vec3& x : interior) {
      local.push_back(x);
      global.push_back(static_cast<int>(pts.size()));
      pts.push_back(x);
      on_support.push_back(0);
    }
    std::vector<std::array<int, 2>> border;
    for (int p : s.pieces) {
      const std::vector<int>& verts = piece_vertices[p];
      const std::size_t m = verts.size();
      const std::size_t edges = g.pieces[p].closed ? m : m - 1;
      auto local_of = [&](int v) {
        return static_cast<int>(std::lower_bound(global.begin(), global.begin() + num_border, v) -
                                global.begin());
      };
      for (std::size_t k = 0; k < edges; ++k)
        border.push_back({local_of(verts[k]), local_of(verts[(k + 1) % m])});
    }
    const std::vector<Face> faces = triangulate_sheet(s, local, num_border, border, h);
    for (const Face& f : faces) {
      out.mesh.faces.push_back({global[f[0]], global[f[1]], global[f[2]]});
      out.sides.push_back(s.sides);
      face_sheet.push_back(static_cast<int>(si));
    }
  }
  // Every sheet must carry each edge of its border pieces, or the borders are not shared.
  const auto edge_key = [](int a, int b) {
    return (static_cast<std::uint64_t>(std::min(a, b)) << 32) |
           static_cast<std::uint32_t>(std::max(a, b));
  };
  std::vector<std::unordered_set<std::uint64_t>> sheet_edges(g.sheets.size());
  for (std::size_t f = 0; f < out.mesh.faces.size(); ++f) {
    const Face& t = out.mesh.faces[f];
    for (int k = 0; k < 3; ++k) sheet_edges[face_sheet[f]].insert(edge_key(t[k], t[(k + 1) % 3]));
  }
  for (std::size_t pi = 0; pi < g.pieces.size(); ++pi) {
    const std::vector<int>& verts = piece_vertices[pi];
    const std::size_t m = verts.size();
    const std::size_t edges = g.pieces[pi].closed ? m : m - 1;
    for (int s : g.pieces[pi].sheets) {
      if (sheet_edges[s].empty()) continue;  // an empty sheet: reported per body by the caller
      for (std::size_t k = 0; k < edges; ++k) {
        if (!sheet_edges[s].count(edge_key(verts[k], verts[(k + 1) % m]))) {
          throw NumericalFailure("cluster: sheet " + std::to_string(s) +
                                 " lost an edge of its border; the layout is too degenerate for "
                                 "this vertex count");
        }
      }
    }
  }
  out.mesh.x.resize(3 * static_cast<Eigen::Index>(pts.size()));
  for (std::size_t v = 0; v < pts.size(); ++v) out.mesh.set_point(static_cast<int>(v), pts[v]);
  out.on_support = std::move(on_support);
  return out;
}

// Radius of the ball about a centre at height z >= 0 above the support whose part above it has
// volume `volume` (no support: z = infinity).
double radius_for_volume(double volume, double z) {
  const double full = std::cbrt(3.0 * volume / (4.0 * kPi));
  if (!(z < full)) return full;
  auto cut_volume = [z](double r) {
    const double cap = r > z ? kPi * (r - z) * (r - z) * (2.0 * r + z) / 3.0 : 0.0;
    return 4.0 * kPi * r * r * r / 3.0 - cap;
  };
  // At least a hemisphere stays above, so the radius lies between these two.
  double lo = full, hi = std::cbrt(3.0 * volume / (2.0 * kPi));
  for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (cut_volume(mid) < volume ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

Model build_cluster(const Problem& problem) {
  const std::vector<BodySpec>& bodies = problem.bodies;
  const int n = static_cast<int>(bodies.size());
  if (n == 0) throw InvalidInput("/bodies", "needs at least one body");
  if (problem.support && problem.support->kind() != Surface::Kind::Plane)
    throw InvalidInput("/support/type", "a cluster rests on a plane only");
  const Surface* support = problem.support ? &*problem.support : nullptr;

  std::vector<Ball> balls(n);
  for (int k = 0; k < n; ++k) {
    const BodySpec& b = bodies[k];
    if (!b.center.allFinite()) throw InvalidInput(body_field(k) + "/center", "must be finite");
    if (!std::isfinite(b.radius) || b.radius < 0.0)
      throw InvalidInput(body_field(k) + "/radius", "must be a finite number >= 0");
    if (b.control.kind == BodyControl::Kind::Volume) {
      if (!std::isfinite(b.control.value) || !(b.control.value > 0.0))
        throw InvalidInput(body_field(k) + "/volume", "must be a finite number > 0");
    } else {
      if (!std::isfinite(b.control.value))
        throw InvalidInput(body_field(k) + "/pressure", "must be finite");
      if (!(b.radius > 0.0))
        throw InvalidInput(body_field(k) + "/radius", "must be > 0 under pressure control");
    }
    const double z = support ? support->signed_distance(b.center) : 1e300;
    if (z < 0.0) throw InvalidInput(body_field(k) + "/center", "lies below the support plane");
    balls[k].c = b.center;
    balls[k].r = b.radius > 0.0 ? b.radius : radius_for_volume(b.control.value, z);
  }
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      if (i == j) continue;
      const double d = (balls[i].c - balls[j].c).norm();
      if (d + balls[i].r <= balls[j].r * (1.0 + 1e-12))
        throw InvalidInput(body_field(i), "lies inside body " + std::to_string(j));
    }
  }
  // Bodies connected through overlaps of their balls. With both centres on the film's side of
  // the support, an overlap always reaches above it (it holds the stretch of the line of centres
  // between the two spheres).
  {
    std::vector<char> reached(n, 0);
    std::vector<int> stack = {0};
    reached[0] = 1;
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      for (int j = 0; j < n; ++j) {
        if (reached[j] || (balls[i].c - balls[j].c).norm() >= balls[i].r + balls[j].r) continue;
        reached[j] = 1;
        stack.push_back(j);
      }
    }
    for (int k = 0; k < n; ++k)
      if (!reached[k]) throw InvalidInput(body_field(k), "does not touch the cluster");
  }

  // Work about the centres' centroid: the power functions lose less to cancellation there.
  Vec3 origin = Vec3::Zero();
  for (const Ball& b : balls) origin += b.c;
  origin /= n;
  std::vector<Ball> local = balls;
  for (Ball& b : local) b.c -= origin;
  HalfSpace plane;
  if (support) plane = {support->axis(), -support->axis().dot(support->point() - origin)};
  const Geometry g = build_geometry(local, support ? &plane : nullptr);

  // Spacing h from the vertex count of equilateral triangles over the sheets, with the border
  // vertices' share: a border piece on k sheets adds (1 - k/2) vertices per spacing along it.
  double area = 0.0, border = 0.0;
  for (const Sheet& s : g.sheets) area += s.area;
  for (const Piece& p : g.pieces) border += (1.0 - 0.5 * static_cast<double>(p.sheets.size())) * p.length;
  const double target = problem.vertices;
  const double qa = 2.0 * area / std::sqrt(3.0);
  double h = 2.0 * qa / (border + std::sqrt(std::max(border * border + 4.0 * qa * target, 1e-300)));
  if (!(h > 0.0) || !std::isfinite(h)) h = g.scale;
  // The estimate misses the clearance bands; rescale from what a build yields.
  Built best;
  double best_error = 1e300;
  std::optional<NumericalFailure> failure;
  for (int run = 0; run < 4; ++run) {
    Built built;
    try {
      built = mesh_cluster(g, h, problem);
    } catch (const NumericalFailure& e) {
      // A lost border edge at a narrow place: finer samples usually resolve it.
      failure = e;
      h *= 0.9;
      continue;
    }
    const double count = built.mesh.num_vertices();
    const double error = std::abs(count - target);
    if (error < best_error) {
      best_error = error;
      best = std::move(built);
    }
    if (best_error <= 0.01 * target) break;
    h *= std::sqrt(std::max(count, 1.0) / target);
  }
  if (best_error == 1e300) throw *failure;

  Model model;
  model.mesh = std::move(best.mesh);
  model.face_bodies = std::move(best.sides);
  // Drop vertices no face uses (a sheet that came out empty).
  const std::vector<int> remap = compact_vertices(model.mesh);
  std::vector<char> on_support(model.mesh.num_vertices(), 0);
  for (std::size_t v = 0; v < remap.size(); ++v)
    if (remap[v] >= 0) on_support[remap[v]] = best.on_support[v];
  model.constraints.assign(model.mesh.num_vertices(), VertexConstraint{});
  for (int v = 0; v < model.mesh.num_vertices(); ++v) {
    Vec3 p = model.mesh.point(v) + origin;
    if (on_support[v]) {
      p = support->closest_point(p);
      model.constraints[v].kind = VertexKind::OnSurface;
      model.constraints[v].surface = 0;
    }
    model.mesh.set_point(v, p);
  }
  if (support) model.surfaces = {*support};
  for (const BodySpec& b : bodies) model.bodies.push_back(b.control);
  std::vector<int> faces_of(n, 0);
  for (const FaceBodies& fb : model.face_bodies) {
    if (fb.inside >= 0) ++faces_of[fb.inside];
    if (fb.outside >= 0) ++faces_of[fb.outside];
  }
  for (int k = 0; k < n; ++k)
    if (faces_of[k] == 0)
      throw InvalidInput(body_field(k), "its cell is empty: the other bodies cover its ball");
  return model;
}

}  // namespace plateau::engine::detail
