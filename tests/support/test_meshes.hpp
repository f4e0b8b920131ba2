// Small meshes built in code for unit tests (no files, no randomness beyond a seed).
#pragma once
#include "plateau/engine/model.hpp"

#include <cstdint>

namespace plateau::test {

using engine::Mesh;
using engine::Model;

/// Flat hexagonal patch in z = 0 of equilateral triangles with edge `edge`, `rings` rings of
/// hexagons around the centre vertex (3 r (r + 1) + 1 vertices), CCW about +z.
Mesh hex_patch(int rings, double edge);

/// A structured n x n grid on [0,1]^2 with alternating diagonals; each vertex moved by up to
/// `jitter` cells in x and y and by up to `lift` in z. Large jitter gives many obtuse triangles.
Mesh jittered_grid(int n, double jitter, double lift, std::uint64_t seed);

/// Icosahedron subdivided `levels` times, projected to the sphere of `radius`; outward normals.
Mesh icosphere(int levels, double radius);

/// Axis-aligned cube [-s/2, s/2]^3 with each face an n x n grid of split squares; outward
/// normals; vertices moved tangentially by up to `jitter` cells so it is not a regular lattice.
Mesh cube_mesh(int n, double side, double jitter, std::uint64_t seed);

/// Wraps a mesh as a model with every vertex free and no curves.
Model free_model(Mesh mesh);

/// Fraction of faces with an angle above 90 degrees.
double obtuse_fraction(const Mesh& mesh);

}  // namespace plateau::test
