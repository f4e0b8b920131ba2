// Point samplers behind the initial surfaces (private to the engine).
#pragma once
#include <cstdint>
#include <functional>
#include <random>
#include <vector>

namespace plateau::engine::detail {

/// Uniform double in [0, 1) from the top 53 bits: cheaper than std::uniform_real_distribution
/// and the same on every standard library, so a seed means the same mesh everywhere.
inline double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
}

/// The rectangle [x0, x1) x [y0, y1], optionally periodic in x, cut down by `inside`.
struct PlanarDomain {
  double x0 = 0.0, x1 = 1.0, y0 = 0.0, y1 = 1.0;
  bool periodic_x = false;  ///< distances wrap with period x1 - x0
  std::function<bool(double, double)> inside = [](double, double) { return true; };
};

/// A simple polygon (x, y interleaved, closed implicitly) and a clearance: answers whether a
/// point lies inside and at least the clearance away from every edge. A raster of cells answers
/// most queries at once; segments bucketed by horizontal bands answer the rest.
class PolygonIndex {
 public:
  PolygonIndex(std::vector<double> polygon, double clearance);
  /// Crossing parity of a ray toward +x.
  bool inside(double x, double y) const;
  /// Inside and no edge closer than the clearance.
  bool interior(double x, double y) const;

 private:
  enum Cell : std::uint8_t { kOut, kIn, kNear };
  int band_of(double y) const;
  bool near(double x, double y) const;
  double distance2(int segment, double x, double y) const;

  std::vector<double> p_;
  int n_ = 0;
  double clearance_ = 0.0;
  double y0_ = 0.0, band_ = 1.0;
  std::vector<std::vector<int>> bands_;  // segment i runs from point i to point i + 1
  double gx0_ = 0.0, gy0_ = 0.0, cell_ = 1.0;
  int gnx_ = 0, gny_ = 0;
  std::vector<Cell> raster_;
};

/// Bridson's Poisson-disk sampling (30 candidates per active point, background grid): new points
/// (x, y interleaved) of the domain at least `radius` from each other and from `fixed`.
std::vector<double> poisson_disk_2d(const PlanarDomain& domain, double radius,
                                    const std::vector<double>& fixed, std::mt19937_64& rng);

/// `count` uniform random points of the domain (fewer if it fills up), rejecting any closer than
/// `min_distance` to an accepted or fixed point so that no sliver pairs appear.
std::vector<double> random_points_2d(const PlanarDomain& domain, int count, double min_distance,
                                     const std::vector<double>& fixed, std::mt19937_64& rng);

/// Poisson-disk samples on the unit sphere (x, y, z interleaved), chord distance >= radius.
std::vector<double> poisson_disk_on_sphere(double radius, std::mt19937_64& rng);

/// `count` uniform random points on the unit sphere, no two closer than `min_distance` (chord).
std::vector<double> random_points_on_sphere(int count, double min_distance, std::mt19937_64& rng);

/// Points per unit area of Bridson's sampler times radius^2: 0.615-0.620 measured in a periodic
/// square and on the sphere at 6k-150k points.
constexpr double kBridsonDensity = 0.617;

/// Runs `sample(radius)` with the radius rescaled until it returns about `target` points of
/// dimension `dim` (count ~ 1/radius^2); returns the run closest to the target.
std::vector<double> calibrate_radius(const std::function<std::vector<double>(double)>& sample,
                                     int dim, int target, double radius);

}  // namespace plateau::engine::detail
