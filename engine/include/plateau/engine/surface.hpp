// Support surfaces a free boundary slides on: a plane (a table), a sphere or a cylinder.
#pragma once
#include "plateau/engine/mesh.hpp"

namespace plateau::engine {

/// A smooth surface with closest-point projection. The film rests on the side its normal points
/// to: the plane's normal side, the outside of a sphere or cylinder.
class Surface {
 public:
  enum class Kind { Plane, Sphere, Cylinder };

  /// Throws InvalidInput("normal" / "radius" / "axis", ...) for zero vectors, non-finite values
  /// or radius <= 0.
  static Surface plane(const Vec3& point, const Vec3& normal);
  static Surface sphere(const Vec3& center, double radius);
  static Surface cylinder(const Vec3& point, const Vec3& axis, double radius);

  Kind kind() const { return kind_; }
  const Vec3& point() const { return point_; }  ///< plane point, sphere centre, a point on the axis
  const Vec3& axis() const { return axis_; }    ///< unit plane normal or cylinder axis
  double radius() const { return radius_; }

  /// Closest point of the surface to p (sphere centre / cylinder axis: a fixed pole direction).
  Vec3 closest_point(const Vec3& p) const;
  /// Unit normal at the surface point closest to p, toward the film's side.
  Vec3 normal_at(const Vec3& p) const;
  /// Signed distance of p from the surface, positive on the film's side.
  double signed_distance(const Vec3& p) const;

 private:
  Kind kind_ = Kind::Plane;
  Vec3 point_ = Vec3::Zero();
  Vec3 axis_ = Vec3::UnitZ();
  double radius_ = 0.0;
};

}  // namespace plateau::engine
