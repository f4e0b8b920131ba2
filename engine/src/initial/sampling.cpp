// Poisson-disk and random samplers for the initial vertex distributions.
//
// Poisson-disk samples give Delaunay triangles with bounded angles and the 5/7 valence defects
// docs/METHOD.md section 6 asks for (a regular lattice never flips and biases the result).
#include "initial/sampling.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace plateau::engine {
namespace detail {
namespace {

constexpr int kCandidates = 30;  // Bridson's k
constexpr double kPi = 3.14159265358979323846;

// Background grid over a planar domain; cells hold chains so fixed points may share a cell.
// Queries use one radius, fixed at construction, so the cells worth visiting are precomputed,
// nearest first: most rejections are found in the first few.
class PlanarGrid {
 public:
  PlanarGrid(const PlanarDomain& domain, double cell, double query_radius)
      : d_(domain), r_(query_radius) {
    const double w = d_.x1 - d_.x0, h = d_.y1 - d_.y0;
    if (d_.periodic_x) {
      nx_ = std::max(1, static_cast<int>(std::floor(w / cell)));
      cx_ = w / nx_;  // whole cells across the period so wrapping is exact
    } else {
      nx_ = std::max(1, static_cast<int>(std::ceil(w / cell)));
      cx_ = cell;
    }
    ny_ = std::max(1, static_cast<int>(std::ceil(h / cell)));
    cy_ = cell;
    head_.assign(static_cast<std::size_t>(nx_) * ny_, -1);
    const int reach_x = static_cast<int>(std::ceil(r_ / cx_));
    const int reach_y = static_cast<int>(std::ceil(r_ / cy_));
    std::vector<std::pair<double, std::array<int, 2>>> cells;
    for (int dy = -reach_y; dy <= reach_y; ++dy) {
      for (int dx = -reach_x; dx <= reach_x; ++dx) {
        // Closest approach between a point of the centre cell and a point of cell (dx, dy).
        const double gx = std::max(0, std::abs(dx) - 1) * cx_;
        const double gy = std::max(0, std::abs(dy) - 1) * cy_;
        if (gx * gx + gy * gy < r_ * r_) cells.push_back({gx * gx + gy * gy, {dx, dy}});
      }
    }
    std::stable_sort(cells.begin(), cells.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& c : cells) offsets_.push_back(c.second);
  }

  void add(double x, double y) {
    const int id = static_cast<int>(pts_.size() / 2);
    pts_.push_back(x);
    pts_.push_back(y);
    const std::size_t c = static_cast<std::size_t>(row(y)) * nx_ + col(x);
    next_.push_back(head_[c]);
    head_[c] = id;
  }

  // True when no stored point lies closer than the query radius.
  bool clear_of(double x, double y) const {
    const int ix = col(x), iy = row(y);
    const double r2 = r_ * r_, period = d_.x1 - d_.x0;
    for (const auto& o : offsets_) {
      const int jy = iy + o[1];
      if (jy < 0 || jy >= ny_) continue;
      int jx = ix + o[0];
      if (jx < 0 || jx >= nx_) {
        if (!d_.periodic_x) continue;
        jx = ((jx % nx_) + nx_) % nx_;
      }
      for (int k = head_[static_cast<std::size_t>(jy) * nx_ + jx]; k >= 0; k = next_[k]) {
        double ddx = std::abs(pts_[2 * k] - x);
        if (d_.periodic_x) ddx = std::min(ddx, period - ddx);
        const double ddy = pts_[2 * k + 1] - y;
        if (ddx * ddx + ddy * ddy < r2) return false;
      }
    }
    return true;
  }

  const std::vector<double>& points() const { return pts_; }

 private:
  int col(double x) const {
    return std::clamp(static_cast<int>(std::floor((x - d_.x0) / cx_)), 0, nx_ - 1);
  }
  int row(double y) const {
    return std::clamp(static_cast<int>(std::floor((y - d_.y0) / cy_)), 0, ny_ - 1);
  }

  const PlanarDomain& d_;
  double r_;
  int nx_ = 1, ny_ = 1;
  double cx_ = 1.0, cy_ = 1.0;
  std::vector<std::array<int, 2>> offsets_;
  std::vector<int> head_, next_;
  std::vector<double> pts_;
};

// Wraps x into [x0, x1) for periodic domains; false when the point is not in the domain.
bool admit(const PlanarDomain& d, double& x, double y) {
  if (d.periodic_x) {
    const double period = d.x1 - d.x0;
    while (x < d.x0) x += period;
    while (x >= d.x1) x -= period;
  } else if (x < d.x0 || x >= d.x1) {
    return false;
  }
  if (y < d.y0 || y > d.y1) return false;
  return d.inside(x, y);
}

// Points on the unit sphere in six dense 2D grids, one per cap where an axis dominates (the
// faces of the cube map). Caps overlap by twice the query radius, so every point within the
// radius of a query lies in the query's own cap; projected distances there are no larger than
// chords, so a 3 x 3 block of cells at least the radius wide holds them all. Dense 2D grids stay
// small where a dense 3D grid over the bounding cube would be mostly empty.
class SphereGrid {
 public:
  SphereGrid(double cell, double query_radius) : r_(query_radius) {
    g_ = std::clamp(static_cast<int>(std::floor(2.0 / std::max(cell, query_radius))), 1, 8192);
    cell_ = 2.0 / g_;
    head_.assign(6 * static_cast<std::size_t>(g_) * g_, -1);
  }

  void add(const Eigen::Vector3d& p) {
    const int id = static_cast<int>(pts_.size());
    pts_.push_back(p);
    for (int cap = 0; cap < 6; ++cap) {
      const int a = cap / 2;
      const double height = cap % 2 == 0 ? p[a] : -p[a];
      const double u = p[(a + 1) % 3], v = p[(a + 2) % 3];
      if (height < std::max(std::abs(u), std::abs(v)) - 2.0 * r_) continue;
      const std::size_t c = slot(cap, index(u), index(v));
      node_point_.push_back(id);
      node_next_.push_back(head_[c]);
      head_[c] = static_cast<int>(node_point_.size()) - 1;
    }
  }

  // True when no stored point lies closer than the query radius.
  bool clear_of(const Eigen::Vector3d& p) const {
    int a = 0;
    for (int k = 1; k < 3; ++k) {
      if (std::abs(p[k]) > std::abs(p[a])) a = k;
    }
    const int cap = 2 * a + (p[a] < 0.0 ? 1 : 0);
    const int iu = index(p[(a + 1) % 3]), iv = index(p[(a + 2) % 3]);
    const double r2 = r_ * r_;
    for (int du = -1; du <= 1; ++du) {
      const int ju = iu + du;
      if (ju < 0 || ju >= g_) continue;
      for (int dv = -1; dv <= 1; ++dv) {
        const int jv = iv + dv;
        if (jv < 0 || jv >= g_) continue;
        for (int k = head_[slot(cap, ju, jv)]; k >= 0; k = node_next_[k]) {
          if ((pts_[node_point_[k]] - p).squaredNorm() < r2) return false;
        }
      }
    }
    return true;
  }

  std::vector<double> flat() const {
    std::vector<double> out;
    out.reserve(3 * pts_.size());
    for (const auto& p : pts_) out.insert(out.end(), {p.x(), p.y(), p.z()});
    return out;
  }

 private:
  int index(double c) const {
    return std::clamp(static_cast<int>(std::floor((c + 1.0) / cell_)), 0, g_ - 1);
  }
  std::size_t slot(int cap, int i, int j) const {
    return (static_cast<std::size_t>(cap) * g_ + i) * g_ + j;
  }

  double r_;
  int g_ = 1;
  double cell_ = 2.0;
  std::vector<int> head_, node_point_, node_next_;
  std::vector<Eigen::Vector3d> pts_;
};

Eigen::Vector3d random_unit(std::mt19937_64& rng) {
  // Uniform in the ball by rejection, then projected: uniform on the sphere.
  for (;;) {
    const Eigen::Vector3d v(2.0 * uniform01(rng) - 1.0, 2.0 * uniform01(rng) - 1.0,
                            2.0 * uniform01(rng) - 1.0);
    const double n2 = v.squaredNorm();
    if (n2 <= 1.0 && n2 > 1e-12) return v / std::sqrt(n2);
  }
}

}  // namespace

PolygonIndex::PolygonIndex(std::vector<double> polygon, double clearance)
    : p_(std::move(polygon)), n_(static_cast<int>(p_.size() / 2)), clearance_(clearance) {
  if (n_ < 3) return;
  double x0 = p_[0], x1 = p_[0], y1 = p_[1];
  y0_ = p_[1];
  for (int i = 0; i < n_; ++i) {
    x0 = std::min(x0, p_[2 * i]);
    x1 = std::max(x1, p_[2 * i]);
    y0_ = std::min(y0_, p_[2 * i + 1]);
    y1 = std::max(y1, p_[2 * i + 1]);
  }
  // Bands at least the clearance high (a near query then reads at most three), and at most
  // about n_ of them: a finer split only duplicates segments.
  band_ = std::max(clearance_, (y1 - y0_) / n_);
  if (!(band_ > 0.0)) band_ = 1.0;
  bands_.resize(static_cast<std::size_t>((y1 - y0_) / band_) + 1);
  for (int i = 0; i < n_; ++i) {
    const int j = (i + 1) % n_;
    const int lo = band_of(std::min(p_[2 * i + 1], p_[2 * j + 1]));
    const int hi = band_of(std::max(p_[2 * i + 1], p_[2 * j + 1]));
    for (int b = lo; b <= hi; ++b) bands_[b].push_back(i);
  }

  // Raster with cells about the clearance wide (capped at 4096^2): a cell within clearance plus
  // its diagonal of a segment is kNear; the others take the parity at their centre row by row.
  const double extent = std::max(x1 - x0, y1 - y0_);
  cell_ = std::max(clearance_, extent / 4096.0);
  if (!(cell_ > 0.0)) return;
  gx0_ = x0 - cell_;
  gy0_ = y0_ - cell_;
  gnx_ = static_cast<int>((x1 - gx0_) / cell_) + 2;
  gny_ = static_cast<int>((y1 - gy0_) / cell_) + 2;
  raster_.assign(static_cast<std::size_t>(gnx_) * gny_, kOut);
  const double reach = clearance_ + cell_ * std::sqrt(2.0);
  for (int i = 0; i < n_; ++i) {
    const int j = (i + 1) % n_;
    const int cx0 =
        std::max(0, static_cast<int>((std::min(p_[2 * i], p_[2 * j]) - reach - gx0_) / cell_));
    const int cx1 = std::min(
        gnx_ - 1, static_cast<int>((std::max(p_[2 * i], p_[2 * j]) + reach - gx0_) / cell_));
    const int cy0 = std::max(
        0, static_cast<int>((std::min(p_[2 * i + 1], p_[2 * j + 1]) - reach - gy0_) / cell_));
    const int cy1 =
        std::min(gny_ - 1,
                 static_cast<int>((std::max(p_[2 * i + 1], p_[2 * j + 1]) + reach - gy0_) / cell_));
    for (int cy = cy0; cy <= cy1; ++cy) {
      for (int cx = cx0; cx <= cx1; ++cx) {
        const double mx = gx0_ + (cx + 0.5) * cell_, my = gy0_ + (cy + 0.5) * cell_;
        const double r = clearance_ + 0.5 * cell_ * std::sqrt(2.0);
        if (distance2(i, mx, my) < r * r) raster_[static_cast<std::size_t>(cy) * gnx_ + cx] = kNear;
      }
    }
  }
  std::vector<double> crossings;
  for (int cy = 0; cy < gny_; ++cy) {
    const double y = gy0_ + (cy + 0.5) * cell_;
    crossings.clear();
    if (y >= y0_ && y <= y1) {
      for (int i : bands_[band_of(y)]) {
        const int j = (i + 1) % n_;
        const double ax = p_[2 * i], ay = p_[2 * i + 1], bx = p_[2 * j], by = p_[2 * j + 1];
        if ((ay > y) != (by > y)) crossings.push_back(ax + (y - ay) * (bx - ax) / (by - ay));
      }
    }
    std::sort(crossings.begin(), crossings.end());
    std::size_t passed = 0;
    for (int cx = 0; cx < gnx_; ++cx) {
      const double x = gx0_ + (cx + 0.5) * cell_;
      while (passed < crossings.size() && crossings[passed] <= x) ++passed;
      Cell& c = raster_[static_cast<std::size_t>(cy) * gnx_ + cx];
      if (c != kNear) c = (crossings.size() - passed) % 2 == 1 ? kIn : kOut;
    }
  }
}

int PolygonIndex::band_of(double y) const {
  const int b = static_cast<int>(std::floor((y - y0_) / band_));
  return std::clamp(b, 0, static_cast<int>(bands_.size()) - 1);
}

bool PolygonIndex::inside(double x, double y) const {
  if (bands_.empty()) return false;
  bool in = false;
  for (int i : bands_[band_of(y)]) {
    const int j = (i + 1) % n_;
    const double ax = p_[2 * i], ay = p_[2 * i + 1], bx = p_[2 * j], by = p_[2 * j + 1];
    if ((ay > y) != (by > y) && ax + (y - ay) * (bx - ax) / (by - ay) > x) in = !in;
  }
  return in;
}

double PolygonIndex::distance2(int i, double x, double y) const {
  const int j = (i + 1) % n_;
  const double ax = p_[2 * i], ay = p_[2 * i + 1];
  const double ex = p_[2 * j] - ax, ey = p_[2 * j + 1] - ay;
  const double len2 = ex * ex + ey * ey;
  const double t = len2 > 0.0 ? std::clamp(((x - ax) * ex + (y - ay) * ey) / len2, 0.0, 1.0) : 0.0;
  const double dx = ax + t * ex - x, dy = ay + t * ey - y;
  return dx * dx + dy * dy;
}

bool PolygonIndex::near(double x, double y) const {
  const double d = clearance_;
  const int lo = band_of(y - d), hi = band_of(y + d);
  for (int b = lo; b <= hi; ++b) {
    for (int i : bands_[b]) {
      if (distance2(i, x, y) < d * d) return true;
    }
  }
  return false;
}

bool PolygonIndex::interior(double x, double y) const {
  if (bands_.empty()) return false;
  if (!raster_.empty()) {
    const int cx = static_cast<int>(std::floor((x - gx0_) / cell_));
    const int cy = static_cast<int>(std::floor((y - gy0_) / cell_));
    if (cx < 0 || cy < 0 || cx >= gnx_ || cy >= gny_) return false;
    const Cell c = raster_[static_cast<std::size_t>(cy) * gnx_ + cx];
    if (c != kNear) return c == kIn;
  }
  return inside(x, y) && !near(x, y);
}

std::vector<double> poisson_disk_2d(const PlanarDomain& domain, double radius,
                                    const std::vector<double>& fixed, std::mt19937_64& rng) {
  if (!(radius > 0.0)) throw InvalidInput("radius", "must be positive");
  PlanarGrid grid(domain, radius / std::sqrt(2.0), radius);
  std::vector<int> active;
  const int num_fixed = static_cast<int>(fixed.size() / 2);
  for (int i = 0; i < num_fixed; ++i) {
    grid.add(fixed[2 * i], fixed[2 * i + 1]);
    active.push_back(i);
  }
  // One random seed inside as well, in case the fixed points cannot reach the whole domain.
  for (int attempt = 0; attempt < 1000; ++attempt) {
    double x = domain.x0 + uniform01(rng) * (domain.x1 - domain.x0);
    const double y = domain.y0 + uniform01(rng) * (domain.y1 - domain.y0);
    if (admit(domain, x, y) && grid.clear_of(x, y)) {
      active.push_back(static_cast<int>(grid.points().size() / 2));
      grid.add(x, y);
      break;
    }
  }
  const double r2 = radius * radius;
  while (!active.empty()) {
    const std::size_t pick = static_cast<std::size_t>(rng() % active.size());
    const int a = active[pick];
    const double ax = grid.points()[2 * a], ay = grid.points()[2 * a + 1];
    bool placed = false;
    for (int k = 0; k < kCandidates && !placed; ++k) {
      // Uniform in the annulus r..2r, by rejection from its bounding square (cheaper than sincos).
      double dx, dy, d2;
      do {
        dx = radius * (4.0 * uniform01(rng) - 2.0);
        dy = radius * (4.0 * uniform01(rng) - 2.0);
        d2 = dx * dx + dy * dy;
      } while (d2 < r2 || d2 > 4.0 * r2);
      double x = ax + dx;
      const double y = ay + dy;
      if (!admit(domain, x, y) || !grid.clear_of(x, y)) continue;
      active.push_back(static_cast<int>(grid.points().size() / 2));
      grid.add(x, y);
      placed = true;
    }
    if (!placed) {
      active[pick] = active.back();
      active.pop_back();
    }
  }
  return std::vector<double>(grid.points().begin() + 2 * num_fixed, grid.points().end());
}

std::vector<double> random_points_2d(const PlanarDomain& domain, int count, double min_distance,
                                     const std::vector<double>& fixed, std::mt19937_64& rng) {
  // Cells near the mean spacing keep the grid small when the rejection distance is tiny.
  const double area = (domain.x1 - domain.x0) * (domain.y1 - domain.y0);
  const double cell = std::max(min_distance, std::sqrt(area / std::max(count, 1)));
  PlanarGrid grid(domain, cell, min_distance);
  for (std::size_t i = 0; i + 1 < fixed.size(); i += 2) grid.add(fixed[i], fixed[i + 1]);
  int accepted = 0;
  const long long max_attempts = 200LL * count + 10000;
  for (long long attempt = 0; attempt < max_attempts && accepted < count; ++attempt) {
    double x = domain.x0 + uniform01(rng) * (domain.x1 - domain.x0);
    const double y = domain.y0 + uniform01(rng) * (domain.y1 - domain.y0);
    if (!admit(domain, x, y) || !grid.clear_of(x, y)) continue;
    grid.add(x, y);
    ++accepted;
  }
  return std::vector<double>(grid.points().begin() + fixed.size(), grid.points().end());
}

std::vector<double> poisson_disk_on_sphere(double radius, std::mt19937_64& rng) {
  if (!(radius > 0.0)) throw InvalidInput("radius", "must be positive");
  const double r = std::min(radius, 1.9);
  SphereGrid grid(r, r);
  std::vector<Eigen::Vector3d> pts;
  std::vector<int> active;
  pts.push_back(random_unit(rng));
  grid.add(pts.back());
  active.push_back(0);
  // Candidates at geodesic distance [g, 2g] with g the arc of chord r; capped below pi.
  const double g = 2.0 * std::asin(r / 2.0);
  while (!active.empty()) {
    const std::size_t pick = static_cast<std::size_t>(rng() % active.size());
    const Eigen::Vector3d p = pts[active[pick]];
    const Eigen::Vector3d t1 = p.unitOrthogonal();
    const Eigen::Vector3d t2 = p.cross(t1);
    bool placed = false;
    for (int k = 0; k < kCandidates && !placed; ++k) {
      const double phi = std::min(std::sqrt(g * g * (1.0 + 3.0 * uniform01(rng))), kPi);
      double ca, sa, n2;  // a random direction in the tangent plane, by rejection (no sincos)
      do {
        ca = 2.0 * uniform01(rng) - 1.0;
        sa = 2.0 * uniform01(rng) - 1.0;
        n2 = ca * ca + sa * sa;
      } while (n2 > 1.0 || n2 < 1e-12);
      const double inv = 1.0 / std::sqrt(n2);
      const Eigen::Vector3d q =
          (std::cos(phi) * p + (std::sin(phi) * inv) * (ca * t1 + sa * t2)).normalized();
      if (!grid.clear_of(q)) continue;
      active.push_back(static_cast<int>(pts.size()));
      pts.push_back(q);
      grid.add(q);
      placed = true;
    }
    if (!placed) {
      active[pick] = active.back();
      active.pop_back();
    }
  }
  return grid.flat();
}

std::vector<double> random_points_on_sphere(int count, double min_distance, std::mt19937_64& rng) {
  // Cells near the mean spacing keep the grids small when the rejection distance is tiny.
  const double spacing = std::sqrt(4.0 * kPi / std::max(count, 1));
  SphereGrid grid(std::max(min_distance, spacing), min_distance);
  int accepted = 0;
  const long long max_attempts = 200LL * count + 10000;
  for (long long attempt = 0; attempt < max_attempts && accepted < count; ++attempt) {
    const Eigen::Vector3d q = random_unit(rng);
    if (!grid.clear_of(q)) continue;
    grid.add(q);
    ++accepted;
  }
  return grid.flat();
}

std::vector<double> calibrate_radius(const std::function<std::vector<double>(double)>& sample,
                                     int dim, int target, double radius) {
  std::vector<double> best;
  if (target <= 0) return best;
  long long best_error = std::numeric_limits<long long>::max();
  // Each run costs as much as the final one, so large targets get fewer corrections; the
  // count of a Bridson run varies by well under 1 % at a fixed radius once it is large.
  const int runs = target > 200000 ? 3 : 8;
  const long long tolerance = std::max<long long>(1, target / 200);
  for (int run = 0; run < runs; ++run) {
    std::vector<double> pts = sample(radius);
    const long long count = static_cast<long long>(pts.size() / dim);
    const long long error = std::abs(count - target);
    if (error < best_error) {
      best_error = error;
      best = std::move(pts);
    }
    if (best_error <= tolerance) break;
    const double factor = count > 0 ? std::sqrt(static_cast<double>(count) / target) : 0.5;
    radius *= std::clamp(factor, 0.5, 2.0);
  }
  return best;
}

}  // namespace detail

std::vector<double> poisson_disk_in_disk(int count, double margin, std::uint64_t seed) {
  if (count < 0) throw InvalidInput("count", "must not be negative");
  if (!(margin >= 0.0 && margin < 1.0)) throw InvalidInput("margin", "must be in [0, 1)");
  if (count == 0) return {};
  const double rmax = 1.0 - margin;
  detail::PlanarDomain domain;
  domain.x0 = domain.y0 = -rmax;
  domain.x1 = domain.y1 = rmax;
  domain.inside = [rmax](double x, double y) { return x * x + y * y < rmax * rmax; };
  std::mt19937_64 rng(seed);
  const double area = detail::kPi * rmax * rmax;
  return detail::calibrate_radius(
      [&](double r) { return detail::poisson_disk_2d(domain, r, {}, rng); }, 2, count,
      std::sqrt(detail::kBridsonDensity * area / count));
}

}  // namespace plateau::engine
