// Measurements of a mesh for reports: angles, valences, mean curvature, area.
#pragma once
#include "plateau/engine/mesh.hpp"

#include <array>
#include <map>
#include <vector>

namespace plateau::engine {

struct AngleStats {
  double min_angle_deg = 0.0;
  double max_angle_deg = 0.0;
  double frac_min_angle_below_30 = 0.0;  ///< share of triangles whose smallest angle < 30 deg
  std::vector<double> min_angles_deg;    ///< smallest angle of each triangle
};

/// Triangle angles in degrees (all zero for a mesh without faces).
AngleStats angle_stats(const Mesh& mesh);

/// Number of vertices of each valence (faces around the vertex count as valence for interior
/// vertices; boundary vertices are counted by their edge count).
std::map<int, int> valence_histogram(const Mesh& mesh, const Topology& topo);

/// Per-vertex mean curvature H by the cotangent formula (Meyer et al. 2003): the mean curvature
/// normal K = (1/2A_mixed) sum (cot a + cot b)(x_i - x_j), H = K.n / 2 with n the area-weighted
/// vertex normal, so a sphere with outward normals has H = 1/R. Boundary vertices get NaN, and so
/// do vertices on an edge with more than two faces, on a zero-area face, or on no face.
std::vector<double> mean_curvature(const Mesh& mesh, const Topology& topo);

/// The same formula at one vertex v from its faces, given as (face, corner of v) pairs in
/// [begin, end): NaN when a face is degenerate or there is none. The caller decides which
/// vertices the formula holds at (not on a boundary or a Plateau border).
double vertex_mean_curvature(const Mesh& mesh, int v, const std::array<int, 2>* begin,
                             const std::array<int, 2>* end);

struct CurvatureStats {
  double mean = 0.0;  ///< over the finite values (interior vertices)
  double std = 0.0;   ///< population standard deviation over the same values
  int count = 0;      ///< number of finite values; mean and std are 0 when it is 0
};
/// Mean and spread of the finite entries of h (NaN entries, e.g. boundary vertices, skipped).
CurvatureStats curvature_stats(const std::vector<double>& h);

/// True when every connected component's faces can be oriented consistently across its
/// two-face edges (a Moebius band cannot). Edges with three or more faces (Plateau borders) do
/// not constrain orientation.
bool is_orientable(const Mesh& mesh);

/// Sum of the triangle areas.
double surface_area(const Mesh& mesh);

}  // namespace plateau::engine
