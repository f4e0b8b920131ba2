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

Curve Curve::polyline(std::vector<Vec3> points) {
  if (points.size() < 3) throw InvalidInput("points", "expected at least 3 points");
  Curve c;
  c.kind_ = Kind::Polyline;
  c.points_ = std::move(points);
  const std::size_t n = c.points_.size();
  c.cumulative_.resize(n + 1);
  c.cumulative_[0] = 0.0;
  Vec3 centroid = Vec3::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const double seg = (c.points_[(i + 1) % n] - c.points_[i]).norm();
    if (!(seg > 0.0)) throw InvalidInput("points", "consecutive points coincide at " + std::to_string(i));
    c.cumulative_[i + 1] = c.cumulative_[i] + seg;
    centroid += c.points_[i];
  }
  c.center_ = centroid / static_cast<double>(n);
  Vec3 area = Vec3::Zero();
  for (std::size_t i = 0; i < n; ++i)
    area += (c.points_[i] - c.center_).cross(c.points_[(i + 1) % n] - c.center_);
  c.normal_ = area.norm() > 0.0 ? Vec3(area.normalized()) : Vec3::UnitZ();
  c.radius_ = c.cumulative_[n] / kTwoPi;
  const double cos_limit = std::cos(kFeatureTurnDeg * kTwoPi / 360.0);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3 in = (c.points_[i] - c.points_[(i + n - 1) % n]).normalized();
    const Vec3 out = (c.points_[(i + 1) % n] - c.points_[i]).normalized();
    if (in.dot(out) < cos_limit) c.features_.push_back(static_cast<int>(i));
  }
  return c;
}

bool Curve::kink_at(const Vec3& p, Vec3& forward, Vec3& backward) const {
  if (kind_ == Kind::Circle) return false;
  const std::size_t n = points_.size();
  const double target = parameter_of(p) * cumulative_.back();
  const double eps = 1e-9 * cumulative_.back();
  const auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), target);
  std::size_t i = std::min<std::size_t>(it - cumulative_.begin() - 1, n - 1);
  if (cumulative_[i + 1] - target <= eps) i = (i + 1) % n;
  else if (target - cumulative_[i] > eps) return false;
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
  s = wrap01(s);
  if (kind_ == Kind::Circle) {
    const double a = kTwoPi * s;
    return center_ + radius_ * (std::cos(a) * u_ + std::sin(a) * v_);
  }
  const double target = s * cumulative_.back();
  const auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), target);
  const std::size_t i = std::min<std::size_t>(it - cumulative_.begin() - 1, points_.size() - 1);
  const double seg = cumulative_[i + 1] - cumulative_[i];
  const double w = (target - cumulative_[i]) / seg;
  return (1.0 - w) * points_[i] + w * points_[(i + 1) % points_.size()];
}

double Curve::parameter_of(const Vec3& p) const {
  if (kind_ == Kind::Circle) {
    const Vec3 d = p - center_;
    return wrap01(std::atan2(d.dot(v_), d.dot(u_)) / kTwoPi);
  }
  const std::size_t n = points_.size();
  double best = std::numeric_limits<double>::infinity(), best_s = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& a = points_[i];
    const Vec3 e = points_[(i + 1) % n] - a;
    const double w = std::clamp((p - a).dot(e) / e.squaredNorm(), 0.0, 1.0);
    const double d2 = (a + w * e - p).squaredNorm();
    if (d2 < best) {
      best = d2;
      best_s = (cumulative_[i] + w * (cumulative_[i + 1] - cumulative_[i])) / cumulative_.back();
    }
  }
  return wrap01(best_s);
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
  const std::size_t i = std::min<std::size_t>(it - cumulative_.begin() - 1, n - 1);
  const Vec3 along = (points_[(i + 1) % n] - points_[i]).normalized();
  // At a polyline vertex the direction is one-sided; use the mean of the two so that a vertex
  // sitting on a (mild) corner is not stuck with a tangent that only lets it move one way.
  const double eps = 1e-9 * cumulative_.back();
  if (target - cumulative_[i] <= eps)
    return (along + (points_[i] - points_[(i + n - 1) % n]).normalized()).normalized();
  if (cumulative_[i + 1] - target <= eps)
    return (along + (points_[(i + 2) % n] - points_[(i + 1) % n]).normalized()).normalized();
  return along;
}

}  // namespace plateau::engine
