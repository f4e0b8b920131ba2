#include "plateau/engine/curve.hpp"

#include "plateau/engine/errors.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace plateau::engine {
namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;

double wrap01(double s) {
  s -= std::floor(s);
  return s >= 1.0 ? 0.0 : s;
}

}  // namespace

Curve Curve::circle(const Vec3& center, const Vec3& normal, double radius) {
  if (!(radius > 0.0) || !std::isfinite(radius)) throw InvalidInput("radius", "expected > 0");
  const double len = normal.norm();
  if (!(len > 0.0) || !std::isfinite(len)) throw InvalidInput("normal", "expected a non-zero vector");
  Curve c;
  c.kind_ = Kind::Circle;
  c.center_ = center;
  c.normal_ = normal / len;
  c.radius_ = radius;
  // A frame that depends only on the normal, so two coaxial rings share it (aligned tubes).
  const Vec3 helper = std::abs(c.normal_.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  c.u_ = (helper - helper.dot(c.normal_) * c.normal_).normalized();
  c.v_ = c.normal_.cross(c.u_);
  return c;
}

namespace {
constexpr int kLeafSegments = 8;
}  // namespace

Curve Curve::polyline(std::vector<Vec3> points, bool closed) {
  if (closed && points.size() < 3) throw InvalidInput("points", "expected at least 3 points");
  if (!closed && points.size() < 2) throw InvalidInput("points", "expected at least 2 points");
  Curve c;
  c.kind_ = Kind::Polyline;
  c.closed_ = closed;
  c.points_ = std::move(points);
  const std::size_t n = c.points_.size();
  const std::size_t segments = c.segment_count();
  c.cumulative_.resize(segments + 1);
  c.cumulative_[0] = 0.0;
  Vec3 centroid = Vec3::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    if (!c.points_[i].allFinite()) throw InvalidInput("points", "point " + std::to_string(i) + " is not finite");
    centroid += c.points_[i];
  }
  for (std::size_t i = 0; i < segments; ++i) {
    const double seg = (c.points_[(i + 1) % n] - c.points_[i]).norm();
    if (!(seg > 0.0)) throw InvalidInput("points", "consecutive points coincide at " + std::to_string(i));
    c.cumulative_[i + 1] = c.cumulative_[i] + seg;
  }
  c.center_ = centroid / static_cast<double>(n);
  // An open polyline's normal is that of the polygon its chord closes.
  Vec3 area = Vec3::Zero();
  for (std::size_t i = 0; i < n; ++i)
    area += (c.points_[i] - c.center_).cross(c.points_[(i + 1) % n] - c.center_);
  c.normal_ = area.norm() > 0.0 ? Vec3(area.normalized()) : Vec3::UnitZ();
  c.radius_ = c.cumulative_[segments] / kTwoPi;
  const double cos_limit = std::cos(kFeatureTurnDeg * kTwoPi / 360.0);
  for (std::size_t i = 0; i < n; ++i) {
    // An open end has a single direction: a corner the boundary must keep a vertex on (the
    // solver pins boundary vertices there, pin_feature_corners).
    if (!closed && (i == 0 || i + 1 == n)) {
      c.features_.push_back(static_cast<int>(i));
      continue;
    }
    const Vec3 in = (c.points_[i] - c.points_[(i + n - 1) % n]).normalized();
    const Vec3 out = (c.points_[(i + 1) % n] - c.points_[i]).normalized();
    if (in.dot(out) < cos_limit) c.features_.push_back(static_cast<int>(i));
  }
  c.boxes_.reserve(2 * segments / kLeafSegments + 2);
  c.build_boxes(0, static_cast<int>(segments));
  return c;
}

int Curve::build_boxes(int begin, int end) {
  const std::size_t n = points_.size();
  BoxNode node;
  node.begin = begin;
  node.end = end;
  node.lo = node.hi = points_[begin];
  for (int i = begin; i < end; ++i) {
    const Vec3& b = points_[(i + 1) % n];
    node.lo = node.lo.cwiseMin(b);
    node.hi = node.hi.cwiseMax(b);
  }
  const int index = static_cast<int>(boxes_.size());
  boxes_.push_back(node);
  if (end - begin > kLeafSegments) {
    const int mid = begin + (end - begin) / 2;
    const int left = build_boxes(begin, mid);
    const int right = build_boxes(mid, end);
    boxes_[index].left = left;
    boxes_[index].right = right;
  }
  return index;
}

bool Curve::kink_at(const Vec3& p, Vec3& forward, Vec3& backward) const {
  if (kind_ == Kind::Circle) return false;
  const std::size_t n = points_.size();
  const std::size_t segments = segment_count();
  const double target = parameter_of(p) * cumulative_.back();
  const double eps = 1e-9 * cumulative_.back();
  const auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), target);
  std::size_t i = std::min<std::size_t>(it - cumulative_.begin() - 1, segments - 1);
  if (cumulative_[i + 1] - target <= eps) i = (i + 1) % n;
  else if (target - cumulative_[i] > eps) return false;
  if (!closed_ && (i == 0 || i + 1 == n)) {
    // An open end: the one direction into the curve, reported as both rays so that the
    // solver's cone projection lets the vertex move only inward.
    forward = backward = (i == 0 ? points_[1] - points_[0] : points_[n - 2] - points_[n - 1]).normalized();
    return true;
  }
  forward = (points_[(i + 1) % n] - points_[i]).normalized();
  backward = (points_[(i + n - 1) % n] - points_[i]).normalized();
  return true;
}

int Curve::feature_at(const Vec3& p, double tolerance) const {
  for (int i : features_)
    if ((points_[i] - p).norm() <= tolerance) return i;
  return -1;
}

double Curve::length() const {
  return kind_ == Kind::Circle ? kTwoPi * radius_ : cumulative_.back();
}

Vec3 Curve::point_at(double s) const {
  s = closed_ ? wrap01(s) : std::clamp(s, 0.0, 1.0);
  if (kind_ == Kind::Circle) {
    const double a = kTwoPi * s;
    return center_ + radius_ * (std::cos(a) * u_ + std::sin(a) * v_);
  }
  const double target = s * cumulative_.back();
  const auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), target);
  const std::size_t i = std::min<std::size_t>(it - cumulative_.begin() - 1, segment_count() - 1);
  const double seg = cumulative_[i + 1] - cumulative_[i];
  const double w = (target - cumulative_[i]) / seg;
  return (1.0 - w) * points_[i] + w * points_[(i + 1) % points_.size()];
}

double Curve::parameter_of(const Vec3& p) const {
  if (kind_ == Kind::Circle) {
    const Vec3 d = p - center_;
    return wrap01(std::atan2(d.dot(v_), d.dot(u_)) / kTwoPi);
  }
  // Branch and bound over the box tree: a box farther than the best segment so far is skipped.
  // Ties go to the lower segment index, as in a plain scan.
  const std::size_t n = points_.size();
  double best = std::numeric_limits<double>::infinity(), best_s = 0.0;
  int best_i = -1;
  int stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const BoxNode& node = boxes_[stack[--top]];
    const Vec3 gap = (node.lo - p).cwiseMax(p - node.hi).cwiseMax(0.0);
    if (gap.squaredNorm() > best) continue;
    if (node.left < 0) {
      for (int i = node.begin; i < node.end; ++i) {
        const Vec3& a = points_[i];
        const Vec3 e = points_[(i + 1) % n] - a;
        const double w = std::clamp((p - a).dot(e) / e.squaredNorm(), 0.0, 1.0);
        const double d2 = (a + w * e - p).squaredNorm();
        if (d2 < best || (d2 == best && i < best_i)) {
          best = d2;
          best_i = i;
          best_s = (cumulative_[i] + w * (cumulative_[i + 1] - cumulative_[i])) / cumulative_.back();
        }
      }
      continue;
    }
    // Nearer child last, so it is searched first.
    const BoxNode& l = boxes_[node.left];
    const BoxNode& r = boxes_[node.right];
    const double dl = (l.lo - p).cwiseMax(p - l.hi).cwiseMax(0.0).squaredNorm();
    const double dr = (r.lo - p).cwiseMax(p - r.hi).cwiseMax(0.0).squaredNorm();
    if (dl <= dr) {
      stack[top++] = node.right;
      stack[top++] = node.left;
    } else {
      stack[top++] = node.left;
      stack[top++] = node.right;
    }
  }
  return closed_ ? wrap01(best_s) : std::clamp(best_s, 0.0, 1.0);
}

Vec3 Curve::closest_point(const Vec3& p) const {
  if (kind_ == Kind::Circle) {
    Vec3 d = p - center_;
    d -= d.dot(normal_) * normal_;
    const double len = d.norm();
    if (len < 1e-300) return center_ + radius_ * u_;  // the axis: every point is closest
    return center_ + (radius_ / len) * d;
  }
  return point_at(parameter_of(p));
}

Vec3 Curve::tangent_at(const Vec3& p) const {
  if (kind_ == Kind::Circle) {
    const double a = kTwoPi * parameter_of(p);
    return -std::sin(a) * u_ + std::cos(a) * v_;
  }
  const double target = parameter_of(p) * cumulative_.back();
  const auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), target);
  const std::size_t n = points_.size();
  const std::size_t segments = segment_count();
  const std::size_t i = std::min<std::size_t>(it - cumulative_.begin() - 1, segments - 1);
  const Vec3 along = (points_[(i + 1) % n] - points_[i]).normalized();
  // At a polyline vertex the direction is one-sided; use the mean of the two so that a vertex
  // sitting on a (mild) corner is not stuck with a tangent that only lets it move one way. An
  // open end has only the one.
  const double eps = 1e-9 * cumulative_.back();
  if (target - cumulative_[i] <= eps && (closed_ || i > 0))
    return (along + (points_[i] - points_[(i + n - 1) % n]).normalized()).normalized();
  if (cumulative_[i + 1] - target <= eps && (closed_ || i + 1 < segments))
    return (along + (points_[(i + 2) % n] - points_[(i + 1) % n]).normalized()).normalized();
  return along;
}

}  // namespace plateau::engine
