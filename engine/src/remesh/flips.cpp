#include "remesh/flips.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>
#include <vector>

namespace plateau::engine::remesh {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::uint64_t key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b);
}

double angle_at(const Vec3& apex, const Vec3& p, const Vec3& q) {
  const Vec3 u = p - apex, v = q - apex;
  return std::atan2(u.cross(v).norm(), u.dot(v));
}

struct EdgeFaces {
  int f[2] = {-1, -1};
  int count = 0;
  int flips = 0;
};

// Rotates face t so that it starts with the half-edge a -> b; false if t has no such half-edge.
bool starts_with(Face& t, int a, int b) {
  for (int r = 0; r < 3; ++r) {
    if (t[0] == a && t[1] == b) return true;
    t = {t[1], t[2], t[0]};
  }
  return false;
}

// Rotates face t so that it starts with vertex v.
Face rotated_to(Face t, int v) {
  while (t[0] != v) t = {t[1], t[2], t[0]};
  return t;
}

bool contains(const Face& t, int v) { return t[0] == v || t[1] == v || t[2] == v; }

void replace_face(EdgeFaces& e, int from, int to) {
  for (int s = 0; s < 2; ++s)
    if (e.f[s] == from) {
      e.f[s] = to;
      return;
    }
}

// The working state of one pass: live faces (deleted ones are {-1,-1,-1}), the edge map, and
// the positions and constraints with room to append the copies a neck cut makes.
class FlipPass {
 public:
  FlipPass(Model& model, const FlipOptions& options) : model_(model), options_(options) {
    rebuild();
  }

  FlipReport run() {
    for (const auto& [k, e] : edges_)
      if (e.count == 2) stack_.push_back(k);
    const long long max_flips = 20LL * static_cast<long long>(edges_.size()) + 100;
    while (!stack_.empty() && report_.flips < max_flips) {
      const std::uint64_t ek = stack_.back();
      stack_.pop_back();
      process(ek);
    }
    finish();
    return report_;
  }

 private:
  Mesh& mesh() { return model_.mesh; }

  void rebuild() {
    edges_.clear();
    edges_.reserve(3 * mesh().faces.size());
    for (int f = 0; f < mesh().num_faces(); ++f) {
      const Face& t = mesh().faces[f];
      if (t[0] < 0) continue;
      for (int k = 0; k < 3; ++k) {
        EdgeFaces& e = edges_[key(t[k], t[(k + 1) % 3])];
        if (e.count < 2) e.f[e.count] = f;
        ++e.count;
      }
    }
  }

  std::vector<int> faces_of(int v) const {
    std::vector<int> out;
    for (int f = 0; f < model_.mesh.num_faces(); ++f)
      if (contains(model_.mesh.faces[f], v)) out.push_back(f);
    return out;
  }

  bool movable(int v) const { return model_.constraints[v].kind == VertexKind::Free; }

  void process(std::uint64_t ek) {
    auto it = edges_.find(ek);
    if (it == edges_.end() || it->second.count != 2) return;
    EdgeFaces& e = it->second;
    const int i = static_cast<int>(ek >> 32), j = static_cast<int>(ek & 0xffffffffu);
    const int f0 = e.f[0], f1 = e.f[1];
    Face t0 = mesh().faces[f0];
    int a = i, b = j;
    if (!starts_with(t0, a, b)) {
      std::swap(a, b);
      starts_with(t0, a, b);
    }
    // t0 = (a, b, k); t1 holds b -> a when the sheet is oriented, a -> b across a one-sided seam.
    const int k = t0[2];
    Face t1 = mesh().faces[f1];
    const bool oriented = starts_with(t1, b, a);
    int l = -1;
    for (int v : mesh().faces[f1])
      if (v != a && v != b) l = v;
    if (l < 0 || k == l) return;
    // A cluster's faces carry their sides: an edge between faces of different sheets is a seam
    // where sheets meet (never flipped), and surgery would lose the sides.
    const bool sided = !model_.face_bodies.empty();
    if (sided && (model_.face_bodies[f0].inside != model_.face_bodies[f1].inside ||
                  model_.face_bodies[f0].outside != model_.face_bodies[f1].outside))
      return;
    if (!violates_delaunay(mesh().point(a), mesh().point(b), mesh().point(k), mesh().point(l),
                           options_.angle_tolerance))
      return;
    const auto kl = edges_.find(key(k, l));
    if (kl != edges_.end()) {
      if (!options_.surgery || sided || !oriented || surgeries_ >= options_.max_surgeries ||
          !repair(f0, f1, a, b, k, l, kl->second))
        ++report_.refused;
      return;
    }
    if (e.flips >= options_.max_flips_per_edge) {
      ++report_.refused;
      return;
    }
    // New faces keep t0's orientation: (k, a, l) and (l, b, k).
    mesh().faces[f0] = {k, a, l};
    mesh().faces[f1] = {l, b, k};
    const int flips_here = e.flips + 1;
    edges_.erase(it);
    EdgeFaces ne;
    ne.f[0] = f0;
    ne.f[1] = f1;
    ne.count = 2;
    ne.flips = flips_here;
    edges_.emplace(key(k, l), ne);
    replace_face(edges_[key(a, l)], f1, f0);  // (a, l) moved from t1 to the new f0
    replace_face(edges_[key(b, k)], f0, f1);  // (b, k) moved from t0 to the new f1
    for (const std::uint64_t nk : {key(k, a), key(a, l), key(l, b), key(b, k)}) stack_.push_back(nk);
    ++report_.flips;
  }

  // Edge ab (faces f0 = (a, b, k), f1 = (b, a, l)) violates Delaunay and kl exists already.
  bool repair(int f0, int f1, int a, int b, int k, int l, const EdgeFaces& kl) {
    if (kl.count != 2) return false;  // kl on the boundary, or non-manifold
    bool has_akl = false, has_bkl = false;
    int g_a = -1, g_b = -1;
    for (int s = 0; s < 2; ++s) {
      const Face& g = mesh().faces[kl.f[s]];
      if (contains(g, a)) has_akl = true, g_a = kl.f[s];
      if (contains(g, b)) has_bkl = true, g_b = kl.f[s];
    }
    if (has_akl && has_bkl) return remove_tetrahedron(f0, f1, g_a, g_b, a, b, k, l);
    if (has_akl) return remove_valence3(a, b, k, l, f0, f1, g_a, true);
    if (has_bkl) return remove_valence3(b, a, k, l, f0, f1, g_b, false);
    return cut_neck(f0, f1, a, b, k, l);
  }

  bool remove_tetrahedron(int f0, int f1, int ga, int gb, int a, int b, int k, int l) {
    for (int v : {a, b, k, l})
      if (faces_of(v).size() != 3) return false;  // not an isolated tetrahedron
    for (int f : {f0, f1, ga, gb}) mesh().faces[f] = {-1, -1, -1};
    ++surgeries_;
    report_.events.push_back({TopologyEvent::Kind::TetrahedronRemoved});
    after_surgery({});
    return true;
  }

  // r (valence 3, faces f0, f1, g) is removed; s is the other end of the edge. The new face
  // reuses the three half-edges that r's faces leave behind (the half-edge collapse r -> s).
  bool remove_valence3(int r, int s, int k, int l, int f0, int f1, int g, bool r_is_a) {
    if (!movable(r) || faces_of(r).size() != 3) return false;
    const Face fresh = r_is_a ? Face{s, k, l} : Face{s, l, k};
    mesh().faces[f0] = fresh;
    mesh().faces[f1] = {-1, -1, -1};
    mesh().faces[g] = {-1, -1, -1};
    ++surgeries_;
    report_.events.push_back({TopologyEvent::Kind::VertexRemoved});
    after_surgery({f0});
    return true;
  }

  // Faces around v in counter-clockwise order, starting with the face whose first spoke (the
  // vertex after v) is `first_spoke`; empty if v's faces do not form one closed fan.
  std::vector<int> closed_fan(int v, int first_spoke) const {
    const std::vector<int> around = faces_of(v);
    std::unordered_map<int, int> by_spoke;
    for (int f : around) {
      const Face t = rotated_to(model_.mesh.faces[f], v);
      if (!by_spoke.emplace(t[1], f).second) return {};
    }
    std::vector<int> fan;
    auto it = by_spoke.find(first_spoke);
    while (it != by_spoke.end() && fan.size() <= around.size()) {
      fan.push_back(it->second);
      const Face t = rotated_to(model_.mesh.faces[it->second], v);
      if (t[2] == first_spoke) break;
      it = by_spoke.find(t[2]);
    }
    if (fan.size() != around.size() ||
        rotated_to(model_.mesh.faces[fan.back()], v)[2] != first_spoke)
      return {};
    return fan;
  }

  // The 2-exposed case: loops k-a-l and k-b-l go around a neck. Side B (the faces of k's fan
  // from spoke b to spoke l, and of l's from spoke k to spoke b) moves to copies k', l'.
  bool cut_neck(int f0, int f1, int a, int b, int k, int l) {
    if (!movable(k) || !movable(l)) return false;
    // k's fan starting at f0 = (k, a, b): after it come the faces from spoke b round to a.
    const std::vector<int> fan_k = closed_fan(k, a);
    const std::vector<int> fan_l = closed_fan(l, b);  // f1 = (l, b, a) first
    if (fan_k.empty() || fan_l.empty() || fan_k.front() != f0 || fan_l.front() != f1) return false;
    std::vector<int> side_b;
    // k: faces after f0 up to and including the one whose second spoke is l.
    bool found = false;
    for (std::size_t s = 1; s < fan_k.size(); ++s) {
      side_b.push_back(fan_k[s]);
      if (rotated_to(mesh().faces[fan_k[s]], k)[2] == l) {
        found = true;
        break;
      }
    }
    if (!found) return false;
    const std::size_t k_part = side_b.size();
    // l: faces from the one whose first spoke is k to the end (the last one ends at spoke b).
    found = false;
    std::vector<int> side_b_l;
    for (std::size_t s = 1; s < fan_l.size(); ++s) {
      if (rotated_to(mesh().faces[fan_l[s]], l)[1] == k) found = true;
      if (found) side_b_l.push_back(fan_l[s]);
    }
    if (!found || side_b_l.empty()) return false;
    // The face on kl of side B must be shared by both lists.
    if (std::find(side_b_l.begin(), side_b_l.end(), side_b[k_part - 1]) == side_b_l.end())
      return false;

    const int k2 = append_copy(k), l2 = append_copy(l);
    for (int f : side_b)
      for (int& v : mesh().faces[f])
        if (v == k) v = k2;
    for (int f : side_b_l)
      for (int& v : mesh().faces[f])
        if (v == l) v = l2;
    // Caps reuse the half-edges f0 and f1 leave: side A (k, a, l), side B (b, k', l').
    mesh().faces[f0] = {k, a, l};
    mesh().faces[f1] = {b, k2, l2};
    ++surgeries_;
    report_.vertices_added += 2;
    report_.events.push_back({TopologyEvent::Kind::NeckCut});
    after_surgery({f0, f1});
    return true;
  }

  int append_copy(int v) {
    const int n = mesh().num_vertices();
    mesh().x.conservativeResize(3 * (n + 1));
    mesh().x.segment<3>(3 * n) = mesh().x.segment<3>(3 * v);
    model_.constraints.push_back(model_.constraints[v]);
    return n;
  }

  void after_surgery(const std::vector<int>& touched) {
    rebuild();
    for (int f : touched)
      for (int s = 0; s < 3; ++s)
        stack_.push_back(key(mesh().faces[f][s], mesh().faces[f][(s + 1) % 3]));
  }

  // Drops deleted faces and faceless vertices; constraints follow the renumbering.
  void finish() {
    if (report_.events.empty()) return;
    auto& faces = mesh().faces;
    faces.erase(std::remove_if(faces.begin(), faces.end(), [](const Face& t) { return t[0] < 0; }),
                faces.end());
    const int before = mesh().num_vertices();
    const std::vector<int> remap = compact_vertices(mesh());
    std::vector<VertexConstraint> constraints(mesh().num_vertices());
    for (int v = 0; v < before; ++v)
      if (remap[v] >= 0) constraints[remap[v]] = model_.constraints[v];
    model_.constraints = std::move(constraints);
    report_.vertices_removed = before - mesh().num_vertices();
  }

  Model& model_;
  const FlipOptions& options_;
  std::unordered_map<std::uint64_t, EdgeFaces> edges_;
  std::vector<std::uint64_t> stack_;
  FlipReport report_;
  int surgeries_ = 0;
};

}  // namespace

std::string TopologyEvent::describe() const {
  switch (kind) {
    case Kind::VertexRemoved: return "valence-3 vertex removed (3-exposed edge)";
    case Kind::TetrahedronRemoved: return "isolated tetrahedron removed (4-exposed edge)";
    case Kind::NeckCut: return "neck cut (2-exposed edge): a component split off or a handle cut";
  }
  return "topology change";
}

bool violates_delaunay(const Vec3& i, const Vec3& j, const Vec3& k, const Vec3& l,
                       double tolerance) {
  return angle_at(k, i, j) + angle_at(l, i, j) > kPi + tolerance;
}

FlipReport delaunay_flip_pass(Model& model, const FlipOptions& options) {
  return FlipPass(model, options).run();
}

}  // namespace plateau::engine::remesh
