#include "support/test_meshes.hpp"

#include <cmath>
#include <map>
#include <random>

namespace plateau::test {

using engine::Face;
using engine::Vec3;

namespace {

void set_points(Mesh& mesh, const std::vector<Vec3>& pts) {
  mesh.x.resize(3 * pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) mesh.x.segment<3>(3 * i) = pts[i];
}

}  // namespace

Mesh hex_patch(int rings, double edge) {
  // Axial hex coordinates (q, r) with |q|, |r|, |q + r| <= rings.
  std::map<std::pair<int, int>, int> index;
  std::vector<Vec3> pts;
  for (int q = -rings; q <= rings; ++q)
    for (int r = -rings; r <= rings; ++r) {
      if (std::abs(q + r) > rings) continue;
      index[{q, r}] = static_cast<int>(pts.size());
      pts.emplace_back(edge * (q + 0.5 * r), edge * (std::sqrt(3.0) / 2.0) * r, 0.0);
    }
  Mesh mesh;
  set_points(mesh, pts);
  for (const auto& [qr, i] : index) {
    const auto [q, r] = qr;
    const auto a = index.find({q + 1, r}), b = index.find({q, r + 1}), c = index.find({q - 1, r + 1});
    if (a != index.end() && b != index.end()) mesh.faces.push_back({i, a->second, b->second});
    if (b != index.end() && c != index.end()) mesh.faces.push_back({i, b->second, c->second});
  }
  return mesh;
}

Mesh jittered_grid(int n, double jitter, double lift, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double h = 1.0 / n;
  std::vector<Vec3> pts;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      pts.emplace_back(h * (i + jitter * u(rng)), h * (j + jitter * u(rng)), lift * u(rng));
  Mesh mesh;
  set_points(mesh, pts);
  const auto id = [n](int i, int j) { return j * (n + 1) + i; };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      if ((i + j) % 2 == 0) {
        mesh.faces.push_back({a, b, c});
        mesh.faces.push_back({a, c, d});
      } else {
        mesh.faces.push_back({a, b, d});
        mesh.faces.push_back({b, c, d});
      }
    }
  return mesh;
}

Mesh icosphere(int levels, double radius) {
  const double p = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vec3> pts = {{-1, p, 0}, {1, p, 0},  {-1, -p, 0}, {1, -p, 0}, {0, -1, p},  {0, 1, p},
                           {0, -1, -p}, {0, 1, -p}, {p, 0, -1}, {p, 0, 1},  {-p, 0, -1}, {-p, 0, 1}};
  std::vector<Face> faces = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                             {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                             {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                             {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    const auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      pts.push_back(0.5 * (pts[a] + pts[b]));
      return mid[key] = static_cast<int>(pts.size()) - 1;
    };
    std::vector<Face> next;
    for (const Face& t : faces) {
      const int ab = midpoint(t[0], t[1]), bc = midpoint(t[1], t[2]), ca = midpoint(t[2], t[0]);
      next.push_back({t[0], ab, ca});
      next.push_back({t[1], bc, ab});
      next.push_back({t[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    faces = std::move(next);
  }
  for (Vec3& q : pts) q = radius * q.normalized();
  Mesh mesh;
  set_points(mesh, pts);
  mesh.faces = faces;
  return mesh;
}

Mesh cube_mesh(int n, double side, double jitter, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::map<std::tuple<long, long, long>, int> index;  // grid coordinates in units of side/n
  std::vector<Vec3> pts;
  std::vector<std::array<int, 3>> grid;
  Mesh mesh;
  const auto vertex = [&](int gx, int gy, int gz) {
    const auto key = std::make_tuple(long(gx), long(gy), long(gz));
    const auto it = index.find(key);
    if (it != index.end()) return it->second;
    pts.emplace_back(side * (double(gx) / n - 0.5), side * (double(gy) / n - 0.5),
                     side * (double(gz) / n - 0.5));
    grid.push_back({gx, gy, gz});
    return index[key] = static_cast<int>(pts.size()) - 1;
  };
  // Each face of the cube: axis a fixed at 0 or n, (b, c) the other axes with b x c = outward.
  for (int axis = 0; axis < 3; ++axis)
    for (int side_index = 0; side_index < 2; ++side_index) {
      const int b = (axis + 1) % 3, c = (axis + 2) % 3;
      const bool flip = side_index == 0;
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          int q[4];
          const int corners[4][2] = {{i, j}, {i + 1, j}, {i + 1, j + 1}, {i, j + 1}};
          for (int k = 0; k < 4; ++k) {
            int g[3];
            g[axis] = side_index * n;
            g[b] = corners[k][0];
            g[c] = corners[k][1];
            q[k] = vertex(g[0], g[1], g[2]);
          }
          const bool diag = (i + j) % 2 == 0;
          Face t1 = diag ? Face{q[0], q[1], q[2]} : Face{q[0], q[1], q[3]};
          Face t2 = diag ? Face{q[0], q[2], q[3]} : Face{q[1], q[2], q[3]};
          if (flip) {
            std::swap(t1[1], t1[2]);
            std::swap(t2[1], t2[2]);
          }
          mesh.faces.push_back(t1);
          mesh.faces.push_back(t2);
        }
    }
  // Tangential jitter: move along the axes in which the vertex is not on a cube face.
  for (std::size_t v = 0; v < pts.size(); ++v)
    for (int d = 0; d < 3; ++d)
      if (grid[v][d] != 0 && grid[v][d] != n) pts[v][d] += jitter * side / n * u(rng);
  set_points(mesh, pts);
  return mesh;
}

Model free_model(Mesh mesh) {
  Model model;
  model.constraints.assign(mesh.num_vertices(), {});
  model.mesh = std::move(mesh);
  return model;
}

double obtuse_fraction(const Mesh& mesh) {
  int count = 0;
  for (const Face& t : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      const Vec3 a = mesh.point(t[k]), b = mesh.point(t[(k + 1) % 3]), c = mesh.point(t[(k + 2) % 3]);
      if ((b - a).dot(c - a) < 0.0) {
        ++count;
        break;
      }
    }
  }
  return mesh.faces.empty() ? 0.0 : double(count) / mesh.num_faces();
}

}  // namespace plateau::test
