// Closed boundary curves: circles and polylines, with closest-point projection for sliding.
#pragma once
#include "plateau/engine/mesh.hpp"

#include <vector>

namespace plateau::engine {

/// A curve in space. A circle runs counter-clockwise about its normal; a closed polyline runs
/// through its points in order and closes back to the first; an open polyline (a fixed stretch of
/// a loop closed by cables) ends at its last point, and its parameters do not wrap.
class Curve {
 public:
  enum class Kind { Circle, Polyline };

  static Curve circle(const Vec3& center, const Vec3& normal, double radius);
  /// Closed: at least 3 points; open: at least 2, and its two end points are feature corners.
  static Curve polyline(std::vector<Vec3> points, bool closed = true);

  Kind kind() const { return kind_; }
  bool closed() const { return closed_; }
  const Vec3& center() const { return center_; }  ///< circle centre, or polyline vertex centroid
  const Vec3& normal() const { return normal_; }  ///< unit; polylines: normalised vector area
  double radius() const { return radius_; }
  const std::vector<Vec3>& points() const { return points_; }

  double length() const;
  /// Point at arc-length fraction s (any real; wraps to [0, 1); open: clamped to [0, 1]).
  Vec3 point_at(double s) const;
  /// Arc-length fraction in [0, 1) of the curve point closest to p ([0, 1] when open).
  double parameter_of(const Vec3& p) const;
  /// Closest point on the curve to p.
  Vec3 closest_point(const Vec3& p) const;
  /// Unit tangent (direction of travel) at the curve point closest to p.
  Vec3 tangent_at(const Vec3& p) const;
  /// The cone apex that closes a surface spanning this loop for the volume functional.
  const Vec3& anchor() const { return center_; }
  /// Polyline points where the curve turns by more than kFeatureTurnDeg: sharp corners that a
  /// sliding boundary must keep a vertex on (a square frame keeps its corners). Empty for circles.
  const std::vector<int>& feature_corners() const { return features_; }
  /// True when p sits on a polyline point (within 1e-9 of the length): there the curve has two
  /// one-sided unit directions, forward (along the curve) and backward.
  bool kink_at(const Vec3& p, Vec3& forward, Vec3& backward) const;
  /// Index of the feature corner within `tolerance` of p, or -1.
  int feature_at(const Vec3& p, double tolerance) const;

  static constexpr double kFeatureTurnDeg = 30.0;

 private:
  Kind kind_ = Kind::Circle;
  bool closed_ = true;
  Vec3 center_ = Vec3::Zero();
  Vec3 normal_ = Vec3::UnitZ();
  Vec3 u_ = Vec3::UnitX(), v_ = Vec3::UnitY();  // circle frame, u x v = normal
  double radius_ = 1.0;
  std::vector<Vec3> points_;
  std::vector<double> cumulative_;  // polyline arc length at each point, cumulative_[0] = 0
  std::vector<int> features_;
  // Polyline: a bounding-box tree over runs of consecutive segments (consecutive segments are
  // close in space), so that parameter_of is O(log n) near the curve instead of a scan.
  struct BoxNode {
    Vec3 lo, hi;
    int begin = 0, end = 0;  // segments [begin, end)
    int left = -1, right = -1;
  };
  std::vector<BoxNode> boxes_;
  int build_boxes(int begin, int end);
  // Polyline segments: one per point when closed, one fewer when open.
  std::size_t segment_count() const { return closed_ ? points_.size() : points_.size() - 1; }
};

}  // namespace plateau::engine
