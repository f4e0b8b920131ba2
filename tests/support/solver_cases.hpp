// Shared set-ups and analytic answers for solver tests (docs/METHOD.md section 8).
#pragma once
#include "plateau/engine/problem.hpp"
#include "plateau/engine/mesh.hpp"

namespace plateau::test {

/// Coaxial rings of radius cosh(h) at z = +-h (neck radius 1), t = 0.
engine::Problem catenoid_problem(double h, int vertices);
/// Area of the catenoid r = cosh z on [-h, h]: pi (2h + sinh 2h).
double catenoid_area(double h);
/// Largest distance of a mesh vertex to the catenoid r = cosh z.
double max_distance_to_catenoid(const engine::Mesh& mesh);

/// The unit circle in z = 0, normal +z, under volume control.
engine::Problem cap_problem(double volume, int vertices);
/// Cap height h with V = pi h (3 + h^2) / 6 (Newton; monotone in h).
double cap_height(double volume);
double cap_area(double volume);
/// Largest distance of a vertex to the sphere of the cap of volume V on the unit circle.
double max_distance_to_cap_sphere(const engine::Mesh& mesh, double volume);

}  // namespace plateau::test

namespace plateau::test {
/// Area of the stable catenoid spanning two coaxial unit rings at separation d (d < 1.3255):
/// r = c cosh(z / c) with c cosh(d / 2c) = 1 on the larger-c branch; pi c (d + c sinh(d / c)).
/// Returns NaN beyond the critical separation.
double catenoid_area_for_separation(double d);
}  // namespace plateau::test
