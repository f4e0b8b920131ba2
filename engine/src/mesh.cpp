#include "plateau/engine/mesh.hpp"

#include <algorithm>
#include <numeric>
#include <unordered_map>

namespace plateau::engine {
namespace {

int find_root(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

}  // namespace

Topology build_topology(const Mesh& mesh) {
  const int n = mesh.num_vertices();
  const int m = mesh.num_faces();
  Topology topo;

  // Edges, in (a, b) order with a < b, each with its faces in increasing order: a counting sort
  // of the corner edges by their smaller end, then a sort of each (short) bucket by (b, face).
  // The same order a full sort of (key, face) pairs gives, in linear time.
  std::vector<int> bucket_offsets(static_cast<std::size_t>(n) + 1, 0);
  for (const Face& t : mesh.faces)
    for (int k = 0; k < 3; ++k) ++bucket_offsets[std::min(t[k], t[(k + 1) % 3]) + 1];
  for (int v = 0; v < n; ++v) bucket_offsets[v + 1] += bucket_offsets[v];
  std::vector<std::pair<int, int>> corner_edges(3 * static_cast<std::size_t>(m));  // (b, face)
  {
    std::vector<int> fill(bucket_offsets.begin(), bucket_offsets.end() - 1);
    for (int f = 0; f < m; ++f) {
      const Face& t = mesh.faces[f];
      for (int k = 0; k < 3; ++k) {
        const int u = t[k], w = t[(k + 1) % 3];
        corner_edges[fill[std::min(u, w)]++] = {std::max(u, w), f};
      }
    }
  }
  topo.edges.reserve(3 * static_cast<std::size_t>(m) / 2 + 1);
  topo.edge_face_offsets.reserve(3 * static_cast<std::size_t>(m) / 2 + 2);
  topo.edge_face_list.reserve(3 * static_cast<std::size_t>(m));
  topo.edge_face_offsets.push_back(0);
  for (int a = 0; a < n; ++a) {
    const auto first = corner_edges.begin() + bucket_offsets[a];
    const auto last = corner_edges.begin() + bucket_offsets[a + 1];
    std::sort(first, last);
    for (auto i = first; i != last;) {
      auto j = i;
      while (j != last && j->first == i->first) {
        topo.edge_face_list.push_back(j->second);
        ++j;
      }
      topo.edges.push_back({a, i->first});
      topo.edge_face_offsets.push_back(static_cast<int>(topo.edge_face_list.size()));
      if (j - i > 2) ++topo.non_manifold_edges;
      i = j;
    }
  }

  // Vertex -> (face, corner), CSR.
  topo.vertex_face_offsets.assign(n + 1, 0);
  for (const Face& t : mesh.faces)
    for (int v : t) ++topo.vertex_face_offsets[v + 1];
  for (int v = 0; v < n; ++v) topo.vertex_face_offsets[v + 1] += topo.vertex_face_offsets[v];
  topo.vertex_face_list.resize(3 * static_cast<std::size_t>(m));
  std::vector<int> fill(topo.vertex_face_offsets.begin(), topo.vertex_face_offsets.end() - 1);
  for (int f = 0; f < m; ++f)
    for (int k = 0; k < 3; ++k) topo.vertex_face_list[fill[mesh.faces[f][k]]++] = {f, k};

  // Boundary half-edges, in the direction they run in their face.
  for (int e = 0; e < topo.num_edges(); ++e) {
    if (topo.edge_valence(e) != 1) continue;
    const Face& t = mesh.faces[topo.edge_face_list[topo.edge_face_offsets[e]]];
    const auto [a, b] = topo.edges[e];
    for (int k = 0; k < 3; ++k) {
      const int u = t[k], w = t[(k + 1) % 3];
      if ((u == a && w == b) || (u == b && w == a)) topo.boundary.push_back({u, w, -1});
    }
  }
  // Loops: follow from -> to. A vertex with several outgoing boundary half-edges is
  // non-manifold; the walk then takes them in order, which still visits every half-edge once.
  std::unordered_map<int, std::vector<int>> outgoing;
  for (int h = 0; h < static_cast<int>(topo.boundary.size()); ++h)
    outgoing[topo.boundary[h].from].push_back(h);
  std::vector<char> used(topo.boundary.size(), 0);
  for (int h0 = 0; h0 < static_cast<int>(topo.boundary.size()); ++h0) {
    if (used[h0]) continue;
    const int loop_id = static_cast<int>(topo.boundary_loops.size());
    std::vector<int> loop;
    int h = h0;
    while (h >= 0 && !used[h]) {
      used[h] = 1;
      topo.boundary[h].loop = loop_id;
      loop.push_back(topo.boundary[h].from);
      int next = -1;
      auto it = outgoing.find(topo.boundary[h].to);
      if (it != outgoing.end())
        for (int cand : it->second)
          if (!used[cand]) {
            next = cand;
            break;
          }
      h = next;
    }
    topo.boundary_loops.push_back(std::move(loop));
  }

  // Non-manifold vertices: the faces around a vertex must form one edge-connected fan.
  std::vector<int> parent;
  for (int v = 0; v < n; ++v) {
    const int begin = topo.vertex_face_offsets[v], end = topo.vertex_face_offsets[v + 1];
    const int deg = end - begin;
    if (deg <= 1) continue;
    parent.resize(deg);
    std::iota(parent.begin(), parent.end(), 0);
    for (int i = 0; i < deg; ++i) {
      const auto [fi, ki] = topo.vertex_face_list[begin + i];
      const Face& ti = mesh.faces[fi];
      for (int j = i + 1; j < deg; ++j) {
        const Face& tj = mesh.faces[topo.vertex_face_list[begin + j][0]];
        // Faces i and j around v share an edge iff they share a second vertex.
        for (int s = 1; s < 3; ++s) {
          const int other = ti[(ki + s) % 3];
          if (other == tj[0] || other == tj[1] || other == tj[2]) {
            parent[find_root(parent, i)] = find_root(parent, j);
          }
        }
      }
    }
    int roots = 0;
    for (int i = 0; i < deg; ++i) roots += find_root(parent, i) == i;
    if (roots > 1) ++topo.non_manifold_vertices;
  }

  // Components through edges (union of face vertices).
  std::vector<int> comp(n);
  std::iota(comp.begin(), comp.end(), 0);
  std::vector<char> has_face(n, 0);
  for (const Face& t : mesh.faces) {
    for (int v : t) has_face[v] = 1;
    comp[find_root(comp, t[0])] = find_root(comp, t[1]);
    comp[find_root(comp, t[1])] = find_root(comp, t[2]);
  }
  for (int v = 0; v < n; ++v) topo.components += has_face[v] && find_root(comp, v) == v;
  return topo;
}

std::vector<int> compact_vertices(Mesh& mesh) {
  const int n = mesh.num_vertices();
  std::vector<int> remap(n, -1);
  for (const Face& t : mesh.faces)
    for (int v : t) remap[v] = 0;
  int next = 0;
  for (int v = 0; v < n; ++v)
    if (remap[v] == 0) remap[v] = next++;
  Eigen::VectorXd x(3 * next);
  for (int v = 0; v < n; ++v)
    if (remap[v] >= 0) x.segment<3>(3 * remap[v]) = mesh.x.segment<3>(3 * v);
  mesh.x = std::move(x);
  for (Face& t : mesh.faces)
    for (int& v : t) v = remap[v];
  return remap;
}

}  // namespace plateau::engine
