#include "plateau/engine/surface.hpp"

#include "plateau/engine/errors.hpp"

#include <cmath>

namespace plateau::engine {
namespace {

Vec3 unit(const Vec3& v, const char* field) {
  const double len = v.norm();
  if (!v.allFinite() || !(len > 0.0)) throw InvalidInput(field, "expected a finite non-zero vector");
  return v / len;
}

void check_point(const Vec3& p, const char* field) {
  if (!p.allFinite()) throw InvalidInput(field, "expected finite coordinates");
}

void check_radius(double r) {
  if (!std::isfinite(r) || !(r > 0.0)) throw InvalidInput("radius", "expected a finite number > 0");
}

// A unit vector orthogonal to `a`, for points on the axis or at the centre.
Vec3 any_orthogonal(const Vec3& a) { return a.unitOrthogonal(); }

}  // namespace

Surface Surface::plane(const Vec3& point, const Vec3& normal) {
  check_point(point, "point");
  Surface s;
  s.kind_ = Kind::Plane;
  s.point_ = point;
  s.axis_ = unit(normal, "normal");
  return s;
}

Surface Surface::sphere(const Vec3& center, double radius) {
  check_point(center, "center");
  check_radius(radius);
  Surface s;
  s.kind_ = Kind::Sphere;
  s.point_ = center;
  s.radius_ = radius;
  return s;
}

Surface Surface::cylinder(const Vec3& point, const Vec3& axis, double radius) {
  check_point(point, "point");
  check_radius(radius);
  Surface s;
  s.kind_ = Kind::Cylinder;
  s.point_ = point;
  s.axis_ = unit(axis, "axis");
  s.radius_ = radius;
  return s;
}

Vec3 Surface::normal_at(const Vec3& p) const {
  switch (kind_) {
    case Kind::Plane:
      return axis_;
    case Kind::Sphere: {
      const Vec3 d = p - point_;
      const double len = d.norm();
      return len > 0.0 ? Vec3(d / len) : Vec3::UnitZ();
    }
    case Kind::Cylinder: {
      Vec3 d = p - point_;
      d -= d.dot(axis_) * axis_;
      const double len = d.norm();
      return len > 0.0 ? Vec3(d / len) : any_orthogonal(axis_);
    }
  }
  return axis_;
}

double Surface::signed_distance(const Vec3& p) const {
  switch (kind_) {
    case Kind::Plane:
      return (p - point_).dot(axis_);
    case Kind::Sphere:
      return (p - point_).norm() - radius_;
    case Kind::Cylinder: {
      Vec3 d = p - point_;
      d -= d.dot(axis_) * axis_;
      return d.norm() - radius_;
    }
  }
  return 0.0;
}

Vec3 Surface::closest_point(const Vec3& p) const {
  return p - signed_distance(p) * normal_at(p);
}

}  // namespace plateau::engine
