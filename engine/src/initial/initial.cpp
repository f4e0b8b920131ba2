// Initial surfaces: disk, tube and sphere meshes from blue-noise samples, or the user's mesh.
//
// Every generated surface starts from Poisson-disk (or rejection-thinned random) samples in a
// parameter domain, triangulated by delaunay_2d and mapped into space. Random distributions
// matter: docs/METHOD.md section 6 measured that a regular ring lattice never flips and converges to
// a biased state, while blue-noise starts keep 5/7 defects and halve the error.
#include "plateau/engine/initial.hpp"

#include "initial/builders.hpp"

#include "initial/sampling.hpp"
#include "remesh/density.hpp"
#include "remesh/flips.hpp"
#include "plateau/engine/errors.hpp"
#include "plateau/engine/io.hpp"

#include <Eigen/Geometry>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace plateau::engine {

namespace detail {

double target_edge_length(double area, int n) {
  return std::sqrt(2.0 * area / (std::sqrt(3.0) * n));
}

std::vector<int> boundary_counts(const std::vector<double>& lengths, double h, int n) {
  std::vector<int> counts;
  int total = 0;
  for (double len : lengths) {
    counts.push_back(std::max(kMinBoundary, static_cast<int>(std::lround(len / h))));
    total += counts.back();
  }
  if (total > n / 2) {
    const double scale = static_cast<double>(n / 2) / total;
    for (int& c : counts) c = std::max(kMinBoundary, static_cast<int>(std::lround(c * scale)));
  }
  return counts;
}

Vec3 vector_area(const Mesh& mesh) {
  Vec3 s = Vec3::Zero();
  for (const Face& f : mesh.faces) {
    const Vec3 a = mesh.point(f[0]);
    s += (mesh.point(f[1]) - a).cross(mesh.point(f[2]) - a);
  }
  return 0.5 * s;
}

void flip_all(Mesh& mesh) {
  for (Face& f : mesh.faces) std::swap(f[1], f[2]);
}

}  // namespace detail

namespace {

using detail::boundary_counts;
using detail::LoopSamples;
using detail::target_edge_length;

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
constexpr int kMinVertices = 20;
constexpr int kMaxVertices = 2000000;
// Longest tube (loop distance / mean loop length) the annulus map can hold: its outer radius is
// exp(2 pi L / C) and the in-circle predicate squares it twice.
constexpr double kMaxTubeAspect = 16.0;

// Area of the cone from the curve's centre over the curve: the expected area of a spanning disk
// (exact for a circle; the radial map below starts from this surface).
double cone_area(const Curve& curve) {
  constexpr int kSamples = 1024;
  const Vec3 c = curve.center();
  double area = 0.0;
  Vec3 prev = curve.point_at(0.0) - c;
  for (int k = 1; k <= kSamples; ++k) {
    const Vec3 cur = curve.point_at(static_cast<double>(k) / kSamples) - c;
    area += 0.5 * prev.cross(cur).norm();
    prev = cur;
  }
  // A loop that folds back on itself has almost no cone area; a disk of its length is a floor.
  const double len = curve.length();
  return std::max(area, 1e-3 * len * len);
}

VertexConstraint boundary_constraint(BoundaryMode mode, int curve) {
  VertexConstraint c;
  c.kind = mode == BoundaryMode::Pin ? VertexKind::Pinned : VertexKind::OnCurve;
  c.curve = curve;
  return c;
}

// For each face, the face across the edge opposite each corner (-1 on the boundary).
std::vector<std::array<int, 3>> face_neighbours(const std::vector<Face>& faces) {
  std::vector<std::pair<std::uint64_t, int>> half;  // directed edge key, face * 3 + corner
  half.reserve(3 * faces.size());
  auto key = [](int a, int b) {
    return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b);
  };
  for (std::size_t f = 0; f < faces.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      half.emplace_back(key(faces[f][(k + 1) % 3], faces[f][(k + 2) % 3]),
                        static_cast<int>(3 * f + k));
    }
  }
  std::sort(half.begin(), half.end());
  std::vector<std::array<int, 3>> across(faces.size(), {-1, -1, -1});
  for (const auto& [k, id] : half) {
    const int a = static_cast<int>(k >> 32), b = static_cast<int>(k & 0xffffffffu);
    const auto it = std::lower_bound(half.begin(), half.end(), std::make_pair(key(b, a), -1));
    if (it != half.end() && it->first == key(b, a)) across[id / 3][id % 3] = it->second / 3;
  }
  return across;
}

// Interior samples of a planar domain with about `count` points, spaced like the fixed ones.
std::vector<double> sample_interior(const detail::PlanarDomain& domain, double area, int count,
                                    const std::vector<double>& fixed, Sampling sampling,
                                    std::mt19937_64& rng) {
  if (count <= 0 || !(area > 0.0)) return {};
  if (sampling == Sampling::Random) {
    // 0.3 of the mean spacing: keeps near-coincident pairs (slivers) out, and still no lattice.
    const double spacing = target_edge_length(area, count);
    return detail::random_points_2d(domain, count, 0.3 * spacing, fixed, rng);
  }
  return detail::calibrate_radius(
      [&](double r) { return detail::poisson_disk_2d(domain, r, fixed, rng); }, 2, count,
      std::sqrt(detail::kBridsonDensity * area / count));
}

// Moves the free vertices to the discrete harmonic extension of the fixed ones, with cotangent
// weights of the planar parameter triangulation `uv`. Cotangent weights have linear precision,
// so a loop that is an affine image of the parameter boundary keeps the Poisson-disk layout
// exactly; Delaunay makes the weights non-negative, which rules out folds over convex loops.
void harmonic_relax(Mesh& mesh, const std::vector<double>& uv, const std::vector<char>& fixed) {
  const int n = mesh.num_vertices();
  std::vector<int> unknown(n, -1);
  int m = 0;
  for (int v = 0; v < n; ++v) {
    if (!fixed[v]) unknown[v] = m++;
  }
  if (m == 0) return;
  // Half cotangent weights per (edge, face), merged by sorting: lighter than triplet assembly,
  // which matters at two million vertices.
  std::vector<std::pair<std::uint64_t, double>> half;
  half.reserve(3 * mesh.faces.size());
  for (const Face& f : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      const int i = f[k], j = f[(k + 1) % 3], o = f[(k + 2) % 3];
      if (unknown[i] < 0 && unknown[j] < 0) continue;  // no equation uses a fixed-fixed edge
      const double ax = uv[2 * i] - uv[2 * o], ay = uv[2 * i + 1] - uv[2 * o + 1];
      const double bx = uv[2 * j] - uv[2 * o], by = uv[2 * j + 1] - uv[2 * o + 1];
      const double cross = std::abs(ax * by - ay * bx);
      const double w = 0.5 * (ax * bx + ay * by) / std::max(cross, 1e-300);
      const auto lo = static_cast<std::uint64_t>(std::min(i, j));
      const auto hi = static_cast<std::uint64_t>(std::max(i, j));
      half.emplace_back((lo << 32) | hi, w);
    }
  }
  std::sort(half.begin(), half.end(),
            [](const auto& p, const auto& q) { return p.first < q.first; });
  std::size_t edges = 0;
  for (std::size_t k = 0; k < half.size(); ++edges) {
    std::size_t l = k;
    double w = 0.0;
    for (; l < half.size() && half[l].first == half[k].first; ++l) w += half[l].second;
    half[edges] = {half[k].first, w};
    k = l;
  }
  half.resize(edges);

  Eigen::VectorXi per_column = Eigen::VectorXi::Ones(m);  // the diagonal
  for (const auto& [key, w] : half) {
    const int ui = unknown[key >> 32], uj = unknown[key & 0xffffffffu];
    if (ui >= 0 && uj >= 0) {
      ++per_column[ui];
      ++per_column[uj];
    }
  }
  Eigen::SparseMatrix<double> a(m, m);
  a.reserve(per_column);
  Eigen::VectorXd diagonal = Eigen::VectorXd::Zero(m);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(m, 3);
  for (const auto& [key, raw] : half) {
    const int i = static_cast<int>(key >> 32), j = static_cast<int>(key & 0xffffffffu);
    // Rounding can leave a cocircular pair slightly negative; a tiny floor keeps the graph
    // connected so the system stays positive definite.
    const double w = std::max(raw, 1e-6);
    const int ui = unknown[i], uj = unknown[j];
    if (ui >= 0) diagonal[ui] += w;
    if (uj >= 0) diagonal[uj] += w;
    if (ui >= 0 && uj >= 0) {
      a.insert(ui, uj) = -w;
      a.insert(uj, ui) = -w;
    } else if (ui >= 0) {
      rhs.row(ui) += w * mesh.point(j).transpose();
    } else {
      rhs.row(uj) += w * mesh.point(i).transpose();
    }
  }
  half = {};
  for (int u = 0; u < m; ++u) a.insert(u, u) = diagonal[u];
  a.makeCompressed();
  Eigen::MatrixXd guess(m, 3);
  for (int v = 0; v < n; ++v) {
    if (unknown[v] >= 0) guess.row(unknown[v]) = mesh.point(v).transpose();
  }
  Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> cg;
  cg.setTolerance(1e-10);
  // CG on a mesh Laplacian needs O(sqrt(m)) iterations; the first guess is already smooth.
  cg.setMaxIterations(std::max(500, 20 * static_cast<int>(std::sqrt(static_cast<double>(m)))));
  cg.compute(a);
  const Eigen::MatrixXd solution = cg.solveWithGuess(rhs, guess);
  if (!solution.allFinite()) throw NumericalFailure("initial disk: harmonic relaxation diverged");
  for (int v = 0; v < n; ++v) {
    if (unknown[v] >= 0) mesh.set_point(v, solution.row(unknown[v]).transpose());
  }
}

Mesh to_mesh(const std::vector<Vec3>& points, std::vector<Face> faces) {
  Mesh mesh;
  mesh.x.resize(3 * static_cast<Eigen::Index>(points.size()));
  for (std::size_t i = 0; i < points.size(); ++i) mesh.set_point(static_cast<int>(i), points[i]);
  mesh.faces = std::move(faces);
  return mesh;
}

// ---------------------------------------------------------------------------------------------

// The disk as a graph over the loop's mean plane: samples inside the projected loop, Delaunay,
// the triangles outside dropped; build_disk then solves the heights. Nothing can fold, even over
// a non-convex loop (an L-shaped frame), which no map from a round parameter disk guarantees.
// Fills the mesh (in the plane) and its plane coordinates, or returns false when the projection
// does not carry a disk bounded by exactly the sampled loop (it crosses itself, or Delaunay
// misses a boundary edge at a narrow neck).
bool planar_disk(const Curve& curve, const LoopSamples& loop, int vertices, Sampling sampling,
                 std::mt19937_64& rng, Mesh& out, std::vector<double>& out_uv) {
  const int nb = static_cast<int>(loop.points.size());
  const Vec3 c = curve.center(), normal = curve.normal();
  const Vec3 e1 = normal.unitOrthogonal(), e2 = normal.cross(e1);
  std::vector<double> uv;
  for (const Vec3& p : loop.points) uv.insert(uv.end(), {(p - c).dot(e1), (p - c).dot(e2)});
  double area = 0.0, perimeter = 0.0;
  for (int k = 0; k < nb; ++k) {
    const int j = (k + 1) % nb;
    area += 0.5 * (uv[2 * k] * uv[2 * j + 1] - uv[2 * j] * uv[2 * k + 1]);
    perimeter += std::hypot(uv[2 * j] - uv[2 * k], uv[2 * j + 1] - uv[2 * k + 1]);
  }
  if (!(area > 0.0)) return false;
  // Half a boundary spacing of clearance keeps interior samples off the boundary edges, so each
  // edge's diametral circle stays empty and Delaunay keeps it.
  const double margin = 0.5 * perimeter / nb;
  const detail::PolygonIndex polygon(uv, margin);
  detail::PlanarDomain domain;
  domain.x0 = domain.x1 = uv[0];
  domain.y0 = domain.y1 = uv[1];
  for (int k = 0; k < nb; ++k) {
    domain.x0 = std::min(domain.x0, uv[2 * k]);
    domain.x1 = std::max(domain.x1, uv[2 * k]);
    domain.y0 = std::min(domain.y0, uv[2 * k + 1]);
    domain.y1 = std::max(domain.y1, uv[2 * k + 1]);
  }
  domain.x1 += 1e-9 * (domain.x1 - domain.x0);  // the domain is half-open in x
  domain.inside = [&polygon](double x, double y) { return polygon.interior(x, y); };
  const std::vector<double> interior =
      sample_interior(domain, std::max(area - perimeter * margin, 0.5 * area),
                      vertices - nb, uv, sampling, rng);
  uv.insert(uv.end(), interior.begin(), interior.end());
  // Outside triangles are found by flooding from the hull across non-loop edges, not by a
  // centroid test: three samples on one straight polyline segment are collinear up to rounding,
  // and the sliver they may form outside has its centroid on the boundary.
  const std::vector<Face> all = delaunay_2d(uv);
  const std::vector<std::array<int, 3>> across = face_neighbours(all);
  auto on_loop = [nb](int a, int b) {
    return a < nb && b < nb && (b == (a + 1) % nb || a == (b + 1) % nb);
  };
  std::vector<char> outside(all.size(), 0);
  std::vector<int> stack;
  for (std::size_t f = 0; f < all.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (across[f][k] < 0 && !on_loop(all[f][(k + 1) % 3], all[f][(k + 2) % 3]) && !outside[f]) {
        outside[f] = 1;
        stack.push_back(static_cast<int>(f));
      }
    }
  }
  while (!stack.empty()) {
    const int f = stack.back();
    stack.pop_back();
    for (int k = 0; k < 3; ++k) {
      const int g = across[f][k];
      if (g >= 0 && !outside[g] && !on_loop(all[f][(k + 1) % 3], all[f][(k + 2) % 3])) {
        outside[g] = 1;
        stack.push_back(g);
      }
    }
  }
  // The kept triangles form a disk bounded by the sampled loop exactly when their boundary
  // edges are the loop's edges k -> k + 1, each once, and they use every vertex: the boundary
  // of a union of triangles of a planar triangulation that is one cycle through distinct
  // vertices is a simple polygon, and the union is its inside.
  const int nv = static_cast<int>(uv.size() / 2);
  int boundary_edges = 0;
  std::vector<char> used(nv, 0);
  std::vector<Face> faces;
  faces.reserve(all.size());
  for (std::size_t f = 0; f < all.size(); ++f) {
    if (outside[f]) continue;
    faces.push_back(all[f]);
    for (int k = 0; k < 3; ++k) {
      used[all[f][k]] = 1;
      const int g = across[f][k];
      if (g >= 0 && !outside[g]) continue;
      const int a = all[f][(k + 1) % 3], b = all[f][(k + 2) % 3];
      if (a >= nb || b != (a + 1) % nb) return false;
      ++boundary_edges;
    }
  }
  if (boundary_edges != nb || std::count(used.begin(), used.end(), 1) != nv) return false;

  std::vector<Vec3> points(nv);
  for (int v = 0; v < nv; ++v) {
    points[v] = v < nb ? loop.points[v] : Vec3(c + uv[2 * v] * e1 + uv[2 * v + 1] * e2);
  }
  out = to_mesh(points, std::move(faces));
  out_uv = std::move(uv);
  return true;
}

// The disk mapped from the unit parameter disk (boundary angle 2 pi s), radially from the
// curve's centre as a first guess for the harmonic extension. Only for loops whose projection
// onto their mean plane crosses itself: it is fold-free over convex planar loops alone.
void parameter_disk(const Curve& curve, const LoopSamples& loop, int vertices, Sampling sampling,
                    std::mt19937_64& rng, Mesh& out, std::vector<double>& uv) {
  const int nb = static_cast<int>(loop.points.size());
  uv.clear();
  for (double s : loop.param) uv.insert(uv.end(), {std::cos(kTwoPi * s), std::sin(kTwoPi * s)});
  // Half a boundary spacing of clearance keeps interior samples inside the boundary polygon.
  const double rmax = 1.0 - 0.5 * kTwoPi / nb;
  detail::PlanarDomain domain;
  domain.x0 = domain.y0 = -1.0;
  domain.x1 = domain.y1 = 1.0;
  domain.inside = [rmax](double x, double y) { return x * x + y * y < rmax * rmax; };
  const std::vector<double> interior =
      sample_interior(domain, kPi * rmax * rmax, vertices - nb, uv, sampling, rng);
  uv.insert(uv.end(), interior.begin(), interior.end());
  const int nv = static_cast<int>(uv.size() / 2);
  std::vector<Vec3> points(nv);
  const Vec3 c = curve.center();
  for (int v = 0; v < nv; ++v) {
    const double x = uv[2 * v], y = uv[2 * v + 1];
    points[v] = v < nb
                    ? loop.points[v]
                    : Vec3(c + std::hypot(x, y) * (curve.point_at(std::atan2(y, x) / kTwoPi) - c));
  }
  out = to_mesh(points, delaunay_2d(uv));
}

}  // namespace

namespace detail {

Mesh disk_over_loop(const Curve& curve, const LoopSamples& loop, int vertices, Sampling sampling,
                    std::mt19937_64& rng, std::vector<double>* uv_out) {
  const int nb = static_cast<int>(loop.points.size());
  Mesh mesh;
  std::vector<double> uv;
  if (!planar_disk(curve, loop, vertices, sampling, rng, mesh, uv))
    parameter_disk(curve, loop, vertices, sampling, rng, mesh, uv);
  std::vector<char> fixed(mesh.num_vertices(), 0);
  std::fill(fixed.begin(), fixed.begin() + nb, 1);
  // Over the mean plane the in-plane coordinates are linear, so this solves only the heights;
  // from the parameter disk it replaces the radial first guess.
  harmonic_relax(mesh, uv, fixed);
  if (uv_out) *uv_out = std::move(uv);
  return mesh;
}

void harmonic_extension(Mesh& mesh, const std::vector<double>& uv, int fixed_count) {
  std::vector<char> fixed(mesh.num_vertices(), 0);
  std::fill(fixed.begin(), fixed.begin() + fixed_count, 1);
  harmonic_relax(mesh, uv, fixed);
}

}  // namespace detail

namespace {

Model build_disk(const Problem& problem, std::mt19937_64& rng) {
  const Curve& curve = problem.boundaries[0];
  const double h = target_edge_length(cone_area(curve), problem.vertices);
  const int nb = boundary_counts({curve.length()}, h, problem.vertices)[0];
  LoopSamples loop;
  const double phase = detail::uniform01(rng);
  for (int k = 0; k < nb; ++k) {
    loop.param.push_back((k + phase) / nb);
    loop.points.push_back(curve.point_at(loop.param.back()));
  }
  Mesh mesh = detail::disk_over_loop(curve, loop, problem.vertices, problem.sampling, rng);
  Model model;
  model.mesh = std::move(mesh);
  // The faces' vector area equals the loop's, so its sign against the curve normal decides.
  if (detail::vector_area(model.mesh).dot(curve.normal()) < 0.0) detail::flip_all(model.mesh);
  model.constraints.assign(model.mesh.num_vertices(), VertexConstraint{});
  for (int v = 0; v < nb; ++v) model.constraints[v] = boundary_constraint(problem.boundary_mode, 0);
  model.curves = problem.boundaries;
  return model;
}

// The direction (+1 or -1) and phase of loop b's parameter that best match loop a's:
// b(dir * s + phase) - centre(b) most parallel to a(s) - centre(a) on average, so the tube does
// not twist. Two coaxial rings with equal normals come out with the same frame direction; with
// opposite normals, b is traversed reversed.
std::pair<int, double> align_loops(const Curve& a, const Curve& b) {
  constexpr int kSamples = 256;
  std::vector<Vec3> pa(kSamples), pb(kSamples);
  for (int k = 0; k < kSamples; ++k) {
    pa[k] = a.point_at(static_cast<double>(k) / kSamples) - a.center();
    pb[k] = b.point_at(static_cast<double>(k) / kSamples) - b.center();
  }
  // Correlation for a shift of j samples: sum_k <pa[k], pb[dir * k + j]>.
  auto score_at = [&](int dir, double phase) {
    double sum = 0.0;
    for (int k = 0; k < kSamples; ++k) {
      sum += pa[k].dot(b.point_at(dir * static_cast<double>(k) / kSamples + phase) - b.center());
    }
    return sum;
  };
  int best_dir = 1, best_shift = 0;
  double best = -std::numeric_limits<double>::infinity();
  for (int dir : {1, -1}) {
    for (int j = 0; j < kSamples; ++j) {
      double sum = 0.0;
      for (int k = 0; k < kSamples; ++k) {
        const int idx = ((dir * k + j) % kSamples + kSamples) % kSamples;
        sum += pa[k].dot(pb[idx]);
      }
      if (sum > best) {
        best = sum;
        best_dir = dir;
        best_shift = j;
      }
    }
  }
  // Golden-section refinement of the phase within one sample of the coarse optimum.
  double lo = (best_shift - 1.0) / kSamples, hi = (best_shift + 1.0) / kSamples;
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
  double f1 = score_at(best_dir, x1), f2 = score_at(best_dir, x2);
  for (int it = 0; it < 40; ++it) {
    if (f1 > f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - g * (hi - lo);
      f1 = score_at(best_dir, x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + g * (hi - lo);
      f2 = score_at(best_dir, x2);
    }
  }
  double phase = 0.5 * (lo + hi);
  // Loops that share a frame (coaxial circles) keep an exact zero phase rather than a refined
  // value one rounding away from it.
  if (score_at(best_dir, 0.0) >= score_at(best_dir, phase)) phase = 0.0;
  return {best_dir, phase - std::floor(phase)};
}

}  // namespace

namespace detail {

Model tube_between(const TubeLoop& l0, const TubeLoop& l1, const Problem& problem,
                   std::mt19937_64& rng) {
  const Curve& c0 = l0.curve;
  const Curve& c1 = l1.curve;
  // A contact line's samples sit on its support: the circle's points projected.
  const auto at0 = [&](double s) {
    const Vec3 p = c0.point_at(s);
    return l0.surface ? l0.surface->closest_point(p) : p;
  };
  const auto at1 = [&](double s) {
    const Vec3 p = c1.point_at(s);
    return l1.surface ? l1.surface->closest_point(p) : p;
  };
  const int n = problem.vertices;
  const auto [dir, phase1] = align_loops(c0, c1);
  const double circ = 0.5 * (c0.length() + c1.length());
  // Height of the parameter rectangle: the mean distance between matched points. Equal to the
  // centre distance for coaxial equal rings, and right for concentric ones (a flat annulus).
  double height = 0.0;
  constexpr int kSamples = 256;
  for (int k = 0; k < kSamples; ++k) {
    const double s = static_cast<double>(k) / kSamples;
    height += (c1.point_at(dir * s + phase1) - c0.point_at(s)).norm();
  }
  height /= kSamples;
  if (!(height > 1e-6 * circ))
    throw InvalidInput("/boundaries", "the two loops coincide: a tube needs two loops apart");
  height = std::max(height, 0.02 * circ);
  if (height > kMaxTubeAspect * circ) {
    throw InvalidInput("/boundaries", "the two loops are too far apart for a tube (distance " +
                                          std::to_string(height) + " > " +
                                          std::to_string(kMaxTubeAspect) + " x loop length)");
  }
  const double h = target_edge_length(circ * height, n);
  const std::vector<int> nb = boundary_counts({c0.length(), c1.length()}, h, n);

  // Parameter rectangle [0, C) x [0, height], periodic in the first coordinate.
  const double ph0 = detail::uniform01(rng), ph1 = detail::uniform01(rng);
  std::vector<double> rect;
  for (int k = 0; k < nb[0]; ++k) rect.insert(rect.end(), {circ * (k + ph0) / nb[0], 0.0});
  for (int k = 0; k < nb[1]; ++k) rect.insert(rect.end(), {circ * (k + ph1) / nb[1], height});
  const double m0 = 0.5 * circ / nb[0], m1 = 0.5 * circ / nb[1];
  detail::PlanarDomain domain;
  domain.x0 = 0.0;
  domain.x1 = circ;
  domain.y0 = 0.0;
  domain.y1 = height;
  domain.periodic_x = true;
  domain.inside = [m0, top = height - m1](double, double y) { return y > m0 && y < top; };
  const int nbt = nb[0] + nb[1];
  if (height - m1 > m0) {
    const std::vector<double> interior =
        sample_interior(domain, circ * (height - m1 - m0), n - nbt, rect, problem.sampling, rng);
    rect.insert(rect.end(), interior.begin(), interior.end());
  }
  // The conformal map (x, y) -> exp(2 pi y / C) e^{2 pi i x / C} closes the periodic rectangle
  // into an annulus without a seam, keeps angles, and turns the rows into circles.
  const int nv = static_cast<int>(rect.size() / 2);
  std::vector<double> annulus(2 * nv);
  for (int v = 0; v < nv; ++v) {
    const double rho = std::exp(kTwoPi * rect[2 * v + 1] / circ);
    const double a = kTwoPi * rect[2 * v] / circ;
    annulus[2 * v] = rho * std::cos(a);
    annulus[2 * v + 1] = rho * std::sin(a);
  }
  std::vector<Face> all = delaunay_2d(annulus);
  const double outer = std::exp(kTwoPi * height / circ);
  std::vector<Face> faces;
  faces.reserve(all.size());
  for (const Face& f : all) {
    const double gx = (annulus[2 * f[0]] + annulus[2 * f[1]] + annulus[2 * f[2]]) / 3.0;
    const double gy = (annulus[2 * f[0] + 1] + annulus[2 * f[1] + 1] + annulus[2 * f[2] + 1]) / 3.0;
    const double r = std::hypot(gx, gy);
    if (r >= 1.0 && r <= outer) faces.push_back(f);  // drops the triangulated inner hole
  }

  std::vector<Vec3> points(nv);
  for (int v = 0; v < nv; ++v) {
    const double s = rect[2 * v] / circ;
    const double w = v < nb[0] ? 0.0 : (v < nbt ? 1.0 : rect[2 * v + 1] / height);
    if (w == 0.0) {
      points[v] = at0(s);
    } else if (w == 1.0) {
      points[v] = at1(dir * s + phase1);
    } else {
      points[v] = (1.0 - w) * at0(s) + w * at1(dir * s + phase1);
    }
  }
  Model model;
  model.mesh = to_mesh(points, std::move(faces));
  // Outward: face normals away from the axis through the loop centres (the first loop's normal
  // when the centres coincide). A flat annulus has no outside; it then follows the first loop.
  const Vec3 a0 = c0.center();
  Vec3 axis = c1.center() - a0;
  axis = axis.norm() > 1e-9 * circ ? Vec3(axis.normalized()) : c0.normal();
  double outward = 0.0, scale = 0.0, along = 0.0;
  for (const Face& f : model.mesh.faces) {
    const Vec3 a = model.mesh.point(f[0]), b = model.mesh.point(f[1]), c = model.mesh.point(f[2]);
    const Vec3 n2 = (b - a).cross(c - a);
    Vec3 radial = (a + b + c) / 3.0 - a0;
    radial -= radial.dot(axis) * axis;
    outward += n2.dot(radial);
    scale += n2.norm() * radial.norm();
    along += n2.dot(c0.normal());
  }
  if (std::abs(outward) <= 1e-6 * scale) outward = along;
  if (outward < 0.0) detail::flip_all(model.mesh);
  model.constraints.assign(nv, VertexConstraint{});
  for (int v = 0; v < nbt; ++v) model.constraints[v] = v < nb[0] ? l0.constraint : l1.constraint;
  return model;
}

}  // namespace detail

namespace {

Model build_tube(const Problem& problem, std::mt19937_64& rng) {
  detail::TubeLoop l0{problem.boundaries[0], nullptr, boundary_constraint(problem.boundary_mode, 0)};
  detail::TubeLoop l1{problem.boundaries[1], nullptr, boundary_constraint(problem.boundary_mode, 1)};
  Model model = detail::tube_between(l0, l1, problem, rng);
  model.curves = problem.boundaries;
  return model;
}

Model build_sphere(const Problem& problem, std::mt19937_64& rng) {
  const InitialSpec& spec = problem.initial;
  if (!std::isfinite(spec.radius) || spec.radius < 0.0) {
    throw InvalidInput("/initial/radius", "must be a finite number >= 0");
  }
  if (!spec.center.allFinite()) throw InvalidInput("/initial/center", "must be finite");
  double radius = spec.radius;
  if (radius == 0.0) {
    const bool by_volume = problem.control.kind == Control::Kind::Volume &&
                           std::isfinite(problem.control.value) && problem.control.value > 0.0;
    radius = by_volume ? std::cbrt(3.0 * problem.control.value / (4.0 * kPi)) : 1.0;
  }
  const int n = problem.vertices;
  std::vector<double> xyz;
  if (problem.sampling == Sampling::Random) {
    const double spacing = target_edge_length(4.0 * kPi, n);
    xyz = detail::random_points_on_sphere(n, 0.3 * spacing, rng);
  } else {
    xyz = detail::calibrate_radius([&](double r) { return detail::poisson_disk_on_sphere(r, rng); },
                                   3, n, std::sqrt(detail::kBridsonDensity * 4.0 * kPi / n));
  }
  const int nv = static_cast<int>(xyz.size() / 3);
  std::vector<Vec3> unit_points(nv);
  for (int v = 0; v < nv; ++v) unit_points[v] = Vec3(xyz[3 * v], xyz[3 * v + 1], xyz[3 * v + 2]);

  // Stereographic projection from sample 0 maps the spherical Delaunay triangulation (the
  // convex hull) of the others to the planar one; the pole's fan closes the planar hull.
  const Eigen::Quaterniond to_pole =
      Eigen::Quaterniond::FromTwoVectors(unit_points[0], Vec3::UnitZ());
  std::vector<double> plane(2 * (nv - 1));
  for (int v = 1; v < nv; ++v) {
    const Vec3 q = to_pole * unit_points[v];
    const double d = 1.0 - q.z();  // >= (sample distance)^2 / 2 away from the pole
    plane[2 * (v - 1)] = q.x() / d;
    plane[2 * (v - 1) + 1] = q.y() / d;
  }
  std::vector<Face> faces = delaunay_2d(plane);
  // Hull edges of the planar triangulation are the half-edges without a twin.
  auto key = [](int a, int b) {
    return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b);
  };
  std::vector<std::uint64_t> half_edges;
  half_edges.reserve(3 * faces.size());
  for (Face& f : faces) {
    for (int& v : f) ++v;  // index 0 is the pole
    for (int k = 0; k < 3; ++k) half_edges.push_back(key(f[k], f[(k + 1) % 3]));
  }
  std::sort(half_edges.begin(), half_edges.end());
  const std::size_t planar = faces.size();
  for (std::size_t i = 0; i < planar; ++i) {
    const Face f = faces[i];
    for (int k = 0; k < 3; ++k) {
      const int a = f[k], b = f[(k + 1) % 3];
      if (!std::binary_search(half_edges.begin(), half_edges.end(), key(b, a))) {
        faces.push_back({b, a, 0});
      }
    }
  }
  std::vector<Vec3> points(nv);
  for (int v = 0; v < nv; ++v) points[v] = spec.center + radius * unit_points[v];
  Model model;
  model.mesh = to_mesh(points, std::move(faces));
  double volume = 0.0;
  for (const Face& f : model.mesh.faces) {
    const Vec3 a = model.mesh.point(f[0]) - spec.center, b = model.mesh.point(f[1]) - spec.center;
    volume += a.dot(b.cross(model.mesh.point(f[2]) - spec.center));
  }
  if (volume < 0.0) detail::flip_all(model.mesh);  // projection from the pole mirrors orientation
  model.constraints.assign(nv, VertexConstraint{});
  return model;
}

// The ruled band of chords c(s) -> c(s + 1/2): column k joins A_k = c(k / 2m) to B_k = c(k / 2m +
// 1/2); column m is column 0 with its ends swapped (A_m = B_0, B_m = A_0), the half twist. Its
// boundary runs A_0 ... A_{m-1} B_0 ... B_{m-1}: the whole curve once. Interior points sit on
// the chords, jittered along them so the lattice is not regular (docs/METHOD.md section 6).
Model build_band(const Problem& problem, std::mt19937_64& rng) {
  const Curve& curve = problem.boundaries[0];
  // Columns and rows from the vertex count: m columns of spacing L / 2m along, rows of about
  // the same spacing across the mean chord.
  double width = 0.0;
  const int probe = 64;
  for (int k = 0; k < probe; ++k) {
    const double s = 0.5 * k / probe;
    width += (curve.point_at(s + 0.5) - curve.point_at(s)).norm() / probe;
  }
  const double half = 0.5 * curve.length();
  if (!(width > 1e-9 * half))
    throw InvalidInput("/boundaries/0", "a band needs a loop whose two halves run apart");
  const int m = std::max(6, static_cast<int>(std::lround(std::sqrt(problem.vertices * half / width))));
  const int rows = std::max(2, static_cast<int>(std::lround(problem.vertices / static_cast<double>(m))) - 1);
  // Vertex (k, j), j = 0 (A side) .. rows (B side); column m maps back onto column 0 reversed.
  std::uniform_real_distribution<double> jitter(-0.25, 0.25);
  std::vector<Vec3> points;
  std::vector<int> index(static_cast<std::size_t>(m) * (rows + 1));
  for (int k = 0; k < m; ++k) {
    const double s = 0.5 * k / m;
    const Vec3 a = curve.point_at(s), b = curve.point_at(s + 0.5);
    for (int j = 0; j <= rows; ++j) {
      const double lambda = j == 0 || j == rows ? j / static_cast<double>(rows)
                                                : (j + jitter(rng)) / rows;
      index[static_cast<std::size_t>(k) * (rows + 1) + j] = static_cast<int>(points.size());
      points.push_back((1.0 - lambda) * a + lambda * b);
    }
  }
  const auto at = [&](int k, int j) {
    if (k == m) return index[static_cast<std::size_t>(rows - j)];  // the half twist
    return index[static_cast<std::size_t>(k) * (rows + 1) + j];
  };
  std::vector<Face> faces;
  for (int k = 0; k < m; ++k)
    for (int j = 0; j < rows; ++j) {
      const int p = at(k, j), q = at(k + 1, j), r = at(k + 1, j + 1), t = at(k, j + 1);
      if ((k + j) % 2 == 0) {
        faces.push_back({p, q, r});
        faces.push_back({p, r, t});
      } else {
        faces.push_back({p, q, t});
        faces.push_back({q, r, t});
      }
    }
  Model model;
  model.mesh = to_mesh(points, std::move(faces));
  model.constraints.assign(model.mesh.num_vertices(), VertexConstraint{});
  for (int k = 0; k < m; ++k) {
    model.constraints[at(k, 0)] = boundary_constraint(problem.boundary_mode, 0);
    model.constraints[at(k, rows)] = boundary_constraint(problem.boundary_mode, 0);
  }
  model.curves = problem.boundaries;
  return model;
}

// Brings a user's mesh to about `target` vertices: density passes (remesh/density.hpp) with a
// Delaunay flip pass after each, until the count is within 2 % of the target. Below the target a
// pass only splits (the longest edges first), above it only collapses (the shortest first), and
// never more operations than the gap, so the count approaches the target from one side. When a
// pass changes nothing short of it, the thresholds move towards h: splits down to edges of
// 1.05 h; collapses up to edges of 0.95 h, allowed to leave edges up to 2 h.
void resample_to_count(Model& model, int target) {
  remesh::FlipOptions flips;
  flips.surgery = false;  // the user's topology stays as given
  double split_ratio = 4.0 / 3.0, collapse_ratio = 0.8, collapse_bound = 4.0 / 3.0;
  for (int pass = 0; pass < 80; ++pass) {
    const int before = model.mesh.num_vertices();
    const int gap = target - before;
    if (std::abs(gap) <= 0.02 * target) return;
    remesh::DensityOptions options;
    options.target_vertex_count = target;
    options.max_change_fraction = std::min(0.5, std::abs(gap) / double(before));
    options.splits = gap > 0;
    options.collapses = gap < 0;
    options.split_ratio = gap > 0 ? split_ratio : collapse_bound;
    options.collapse_ratio = collapse_ratio;
    const remesh::DensityReport report = remesh::adjust_density(model, options);
    remesh::delaunay_flip_pass(model, flips);
    if (report.splits + report.collapses > 0) continue;
    if (gap > 0) {
      if (split_ratio <= 1.05) return;
      split_ratio = std::max(1.05, split_ratio * 0.95);
    } else {
      if (collapse_ratio >= 0.95 && collapse_bound >= 2.0) return;
      collapse_ratio = std::min(0.95, collapse_ratio / 0.95);
      collapse_bound = std::min(2.0, collapse_bound * 1.1);
    }
  }
}

Model from_user_mesh(const Problem& problem) {
  if (!problem.boundaries.empty()) {
    throw InvalidInput("/boundaries",
                       "must be empty when /initial is a mesh: its boundary loops become the "
                       "curves");
  }
  Model model;
  model.mesh = problem.initial.mesh;
  validate_surface_mesh(model.mesh, "/initial/data");
  const Topology topo = build_topology(model.mesh);
  model.constraints.assign(model.mesh.num_vertices(), VertexConstraint{});
  for (std::size_t l = 0; l < topo.boundary_loops.size(); ++l) {
    const std::vector<int>& loop = topo.boundary_loops[l];
    std::vector<Vec3> points;
    points.reserve(loop.size());
    for (int v : loop) {
      points.push_back(model.mesh.point(v));
      model.constraints[v] = boundary_constraint(problem.boundary_mode, static_cast<int>(l));
    }
    model.curves.push_back(Curve::polyline(std::move(points)));
  }
  if (problem.initial.mesh_vertices > 0) resample_to_count(model, problem.initial.mesh_vertices);
  return model;
}

}  // namespace

Model build_initial_model(const Problem& problem) {
  using Kind = InitialSpec::Kind;
  if (!problem.bodies.empty() || !problem.surface_boundaries.empty() || !problem.cables.empty()) {
    if (problem.initial.kind != Kind::Auto)
      throw InvalidInput("/initial/type", "must be auto for bodies, on_surface boundaries and cables");
    if (problem.vertices < kMinVertices || problem.vertices > kMaxVertices) {
      throw InvalidInput("/vertices", "must be between " + std::to_string(kMinVertices) + " and " +
                                          std::to_string(kMaxVertices) + ", got " +
                                          std::to_string(problem.vertices));
    }
    if (!problem.bodies.empty()) {
      if (!problem.boundaries.empty() || !problem.surface_boundaries.empty() || !problem.cables.empty())
        throw InvalidInput("/boundaries", "must be empty for a bubble cluster (give /support for a table)");
      return detail::build_cluster(problem);
    }
    if (!problem.surface_boundaries.empty()) {
      if (!problem.cables.empty())
        throw InvalidInput("/boundaries", "on_surface boundaries and cables in one film: an "
                                          "automatic initial surface spans contact lines and "
                                          "closed curves, or one loop of cables");
      const std::size_t loops = problem.boundaries.size() + problem.surface_boundaries.size();
      if (loops > 2)
        throw InvalidInput("/boundaries", "an automatic initial surface spans 1 or 2 loops (a cap "
                                          "or a tube), got " + std::to_string(loops));
      for (std::size_t c = 0; c < problem.boundaries.size(); ++c)
        if (!problem.boundaries[c].closed())
          throw InvalidInput("/boundaries/" + std::to_string(c) + "/closed",
                             "an open polyline is only valid as part of a loop closed by cables");
      if (loops == 1) return detail::build_surface_film(problem);
      return detail::build_contact_tube(problem);
    }
    return detail::build_cable_film(problem);
  }
  const int loops = static_cast<int>(problem.boundaries.size());
  Kind kind = problem.initial.kind;
  if (kind == Kind::Mesh) return from_user_mesh(problem);
  if (kind == Kind::Auto) {
    if (loops > 2) {
      throw InvalidInput("/boundaries", "an automatic initial surface spans 0, 1 or 2 loops, got " +
                                            std::to_string(loops) + "; give an initial mesh");
    }
    kind = loops == 0 ? Kind::Sphere : (loops == 1 ? Kind::Disk : Kind::Tube);
  }
  const int expected = kind == Kind::Sphere ? 0 : (kind == Kind::Disk || kind == Kind::Band ? 1 : 2);
  if (loops != expected) {
    const char* name = kind == Kind::Sphere ? "sphere"
                       : kind == Kind::Disk ? "disk"
                       : kind == Kind::Band ? "band"
                                            : "tube";
    throw InvalidInput("/initial/type", std::string("a ") + name + " needs " +
                                            std::to_string(expected) + " boundary loop(s), got " +
                                            std::to_string(loops));
  }
  if (problem.vertices < kMinVertices || problem.vertices > kMaxVertices) {
    throw InvalidInput("/vertices", "must be between " + std::to_string(kMinVertices) + " and " +
                                        std::to_string(kMaxVertices) + ", got " +
                                        std::to_string(problem.vertices));
  }
  std::mt19937_64 rng(problem.seed);
  switch (kind) {
    case Kind::Disk:
      return build_disk(problem, rng);
    case Kind::Tube:
      return build_tube(problem, rng);
    case Kind::Band:
      return build_band(problem, rng);
    default:
      return build_sphere(problem, rng);
  }
}

}  // namespace plateau::engine
