// Closed boundary curves that touch, cross or coincide leave no film between them: two
// coincident rings "converge" to slivers of 1e-7 degrees. They are refused at parse time.
//
// The test: the shortest distance between two closed curves, found from samples of the second
// curve and refined by alternating closest-point projections, must be at least
// kApartFraction of the shorter curve's length. Below that no mesh the format allows can
// resolve the gap: kMaxVertices (2e6) vertices on a film of area ~L^2 have edges of ~7.6e-4 L.
// Open polylines are not compared: they only occur in a loop closed by cables, whose pieces meet
// end to end by design (check_cable_loop), and a closed curve cannot be part of such a loop.
#include "boundary_overlap.hpp"

#include "json_read.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

namespace plateau::protocol::detail {
namespace {

using engine::Curve;
using engine::Vec3;

constexpr double kApartFraction = 1e-4;
constexpr int kSamples = 128;          // coarse samples of the second curve, by arc length
constexpr int kRefinedCandidates = 4;  // local minima of the coarse distance refined
constexpr int kRefineIterations = 200;
// Curves compared pairwise, at most. No problem the engine solves has more than 2 closed curves
// (a disk 1, a tube 2, a sphere, mesh or cable loop none), and a document or message with more
// is refused for its count (check_boundary_count, or the engine for a session's set_boundaries);
// without a cap, 1000 concentric rings in one 100 KB message cost 500k pair checks (measured:
// 22 s of CPU under ASan).
constexpr std::size_t kMaxComparedCurves = 16;

struct Box {
  Vec3 lo, hi;
};

Box box_of(const Curve& c) {
  if (c.kind() == Curve::Kind::Circle) {
    Vec3 half;
    for (int i = 0; i < 3; ++i)
      half[i] = c.radius() * std::sqrt(std::max(0.0, 1.0 - c.normal()[i] * c.normal()[i]));
    return {c.center() - half, c.center() + half};
  }
  Box b{c.points().front(), c.points().front()};
  for (const Vec3& p : c.points()) {
    b.lo = b.lo.cwiseMin(p);
    b.hi = b.hi.cwiseMax(p);
  }
  return b;
}

bool boxes_apart(const Box& a, const Box& b, double gap) {
  for (int i = 0; i < 3; ++i)
    if (a.lo[i] - gap > b.hi[i] || b.lo[i] - gap > a.hi[i]) return true;
  return false;
}

struct Closest {
  double distance = 0.0;
  Vec3 on_second;  // the point of the second curve where it is closest to the first
  bool everywhere = false;  // every sample of the second curve lies within the bound
};

// The distance from curve b to curve a, from b's samples and refinement of the best ones.
Closest closest_approach(const Curve& a, const Curve& b, double bound) {
  std::vector<Vec3> samples(kSamples);
  std::vector<double> d(kSamples);
  bool everywhere = true;
  for (int k = 0; k < kSamples; ++k) {
    samples[k] = b.point_at(static_cast<double>(k) / kSamples);
    d[k] = (a.closest_point(samples[k]) - samples[k]).norm();
    everywhere = everywhere && d[k] < bound;
  }
  // Local minima of the cyclic sequence (ties count once), smallest first.
  std::vector<int> minima;
  for (int k = 0; k < kSamples; ++k) {
    const double prev = d[(k + kSamples - 1) % kSamples], next = d[(k + 1) % kSamples];
    if (d[k] < prev && d[k] <= next) minima.push_back(k);
  }
  if (minima.empty()) minima.push_back(static_cast<int>(std::min_element(d.begin(), d.end()) - d.begin()));
  std::sort(minima.begin(), minima.end(), [&](int i, int j) { return d[i] < d[j]; });
  if (minima.size() > static_cast<std::size_t>(kRefinedCandidates)) minima.resize(kRefinedCandidates);

  Closest best{d[minima.front()], samples[minima.front()], everywhere};
  for (int k : minima) {
    // Alternating projections lower the distance monotonically toward a local minimum (a
    // crossing, where it is zero); the rate is cos^2 of the crossing angle.
    Vec3 p = samples[k];
    double dist = d[k];
    for (int it = 0; it < kRefineIterations && dist >= bound; ++it) {
      const Vec3 q = a.closest_point(p);
      const Vec3 p_next = b.closest_point(q);
      const double next = (a.closest_point(p_next) - p_next).norm();
      if (!(next < dist)) break;
      const bool settled = dist - next <= 1e-12 * bound / kApartFraction;
      p = p_next;
      dist = next;
      if (settled) break;
    }
    if (dist < best.distance) {
      best.distance = dist;
      best.on_second = p;
    }
    if (best.distance < bound) break;
  }
  return best;
}

std::string point_text(const Vec3& p) {
  std::ostringstream os;
  os.precision(6);
  os << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
  return os.str();
}

}  // namespace

void check_curves_apart(const std::vector<Curve>& curves, const std::vector<int>& items,
                        const std::string& ptr) {
  std::vector<int> closed;
  for (std::size_t i = 0; i < curves.size(); ++i)
    if (curves[i].closed()) closed.push_back(static_cast<int>(i));
  if (closed.size() < 2 || closed.size() > kMaxComparedCurves) return;
  std::vector<Box> boxes;
  std::vector<double> lengths;
  for (int i : closed) {
    boxes.push_back(box_of(curves[i]));
    lengths.push_back(curves[i].length());
  }
  for (std::size_t jj = 1; jj < closed.size(); ++jj) {
    for (std::size_t ii = 0; ii < jj; ++ii) {
      const double bound = kApartFraction * std::min(lengths[ii], lengths[jj]);
      if (boxes_apart(boxes[ii], boxes[jj], bound)) continue;
      const Curve& a = curves[closed[ii]];
      const Curve& b = curves[closed[jj]];
      const Closest c = closest_approach(a, b, bound);
      if (c.distance >= bound) continue;
      // A short curve lying along a long one is "everywhere within" too: check both ways.
      const bool coincide = c.everywhere && closest_approach(b, a, bound).everywhere;
      const std::string other = child(ptr, static_cast<std::size_t>(items[closed[ii]]));
      std::ostringstream msg;
      msg.precision(3);
      if (coincide) {
        msg << "coincides with " << other
            << " (every point lies within 1e-4 of the shorter curve's length of it); no film "
               "spans two coincident boundaries";
      } else {
        msg << "touches or crosses " << other << " near " << point_text(c.on_second)
            << " (distance " << c.distance
            << ", below 1e-4 of the shorter curve's length); no film spans boundaries that "
               "meet";
      }
      fail(child(ptr, static_cast<std::size_t>(items[closed[jj]])), msg.str());
    }
  }
}

}  // namespace plateau::protocol::detail
