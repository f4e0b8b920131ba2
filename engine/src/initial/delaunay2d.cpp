// Incremental 2D Delaunay triangulation (Bowyer-Watson with ghost triangles and exact predicates).
//
// Robustness comes from two choices. The orientation and in-circle predicates are exact
// (a floating-point filter with Shewchuk's error bounds, then expansion arithmetic), so many
// cocircular boundary samples cannot produce an inconsistent cavity. The hull is handled by
// ghost triangles through one vertex at infinity instead of a finite super-triangle, so the
// result covers the convex hull exactly: a finite super-triangle loses hull edges whenever its
// vertices are not far enough away, and "far enough" has no safe finite value.
#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <string>
#include <vector>

namespace plateau::engine {
namespace {

// ---------------------------------------------------------------------------------------------
// Exact arithmetic on nonoverlapping expansions (Shewchuk 1997). Used only when the filter
// cannot decide the sign, so simplicity wins over speed here.

using Expansion = std::vector<double>;  // nonoverlapping, increasing magnitude, no zeros

inline void two_sum(double a, double b, double& x, double& y) {
  x = a + b;
  const double bv = x - a;
  const double av = x - bv;
  y = (a - av) + (b - bv);
}

inline void two_product(double a, double b, double& x, double& y) {
  x = a * b;
  y = std::fma(a, b, -x);  // exact low part; immune to FMA contraction of the surrounding code
}

// e + b; keeps the expansion invariants (Shewchuk's Grow-Expansion with zero elimination).
Expansion grow(const Expansion& e, double b) {
  Expansion h;
  h.reserve(e.size() + 1);
  double q = b;
  for (double ei : e) {
    double s, t;
    two_sum(q, ei, s, t);
    if (t != 0.0) h.push_back(t);
    q = s;
  }
  if (q != 0.0) h.push_back(q);
  return h;
}

Expansion add(const Expansion& e, const Expansion& f) {
  Expansion h = e;
  for (double fi : f) h = grow(h, fi);
  return h;
}

Expansion negate(Expansion e) {
  for (double& c : e) c = -c;
  return e;
}

Expansion mul(const Expansion& e, const Expansion& f) {
  Expansion h;
  for (double fi : f) {
    for (double ei : e) {
      double x, y;
      two_product(ei, fi, x, y);
      if (y != 0.0) h = grow(h, y);
      h = grow(h, x);
    }
  }
  return h;
}

Expansion diff(double a, double b) {
  double x, y;
  two_sum(a, -b, x, y);
  Expansion h;
  if (y != 0.0) h.push_back(y);
  if (x != 0.0) h.push_back(x);
  return h;
}

inline int sign_of(const Expansion& e) {
  if (e.empty()) return 0;
  return e.back() > 0.0 ? 1 : -1;  // the largest component decides
}

constexpr double kEps = 1.1102230246251565e-16;  // 2^-53
constexpr double kCcwErrBound = (3.0 + 16.0 * kEps) * kEps;
constexpr double kIccErrBound = (10.0 + 96.0 * kEps) * kEps;

int orient_exact(const double* a, const double* b, const double* c) {
  const Expansion acx = diff(a[0], c[0]), acy = diff(a[1], c[1]);
  const Expansion bcx = diff(b[0], c[0]), bcy = diff(b[1], c[1]);
  return sign_of(add(mul(acx, bcy), negate(mul(acy, bcx))));
}

// > 0 when a, b, c turn counter-clockwise, < 0 clockwise, 0 collinear. Exact.
int orient(const double* a, const double* b, const double* c) {
  const double detleft = (a[0] - c[0]) * (b[1] - c[1]);
  const double detright = (a[1] - c[1]) * (b[0] - c[0]);
  const double det = detleft - detright;
  double detsum;
  if (detleft > 0.0) {
    if (detright <= 0.0) return det > 0.0 ? 1 : (det < 0.0 ? -1 : 0);
    detsum = detleft + detright;
  } else if (detleft < 0.0) {
    if (detright >= 0.0) return det > 0.0 ? 1 : (det < 0.0 ? -1 : 0);
    detsum = -detleft - detright;
  } else {
    return det > 0.0 ? 1 : (det < 0.0 ? -1 : 0);
  }
  const double bound = kCcwErrBound * detsum;
  if (det >= bound) return 1;
  if (-det >= bound) return -1;
  return orient_exact(a, b, c);
}

int incircle_exact(const double* a, const double* b, const double* c, const double* d) {
  const Expansion adx = diff(a[0], d[0]), ady = diff(a[1], d[1]);
  const Expansion bdx = diff(b[0], d[0]), bdy = diff(b[1], d[1]);
  const Expansion cdx = diff(c[0], d[0]), cdy = diff(c[1], d[1]);
  const Expansion alift = add(mul(adx, adx), mul(ady, ady));
  const Expansion blift = add(mul(bdx, bdx), mul(bdy, bdy));
  const Expansion clift = add(mul(cdx, cdx), mul(cdy, cdy));
  const Expansion bc = add(mul(bdx, cdy), negate(mul(bdy, cdx)));
  const Expansion ca = add(mul(cdx, ady), negate(mul(cdy, adx)));
  const Expansion ab = add(mul(adx, bdy), negate(mul(ady, bdx)));
  return sign_of(add(add(mul(alift, bc), mul(blift, ca)), mul(clift, ab)));
}

// > 0 when d lies strictly inside the circle through the counter-clockwise a, b, c. Exact.
int incircle(const double* a, const double* b, const double* c, const double* d) {
  const double adx = a[0] - d[0], ady = a[1] - d[1];
  const double bdx = b[0] - d[0], bdy = b[1] - d[1];
  const double cdx = c[0] - d[0], cdy = c[1] - d[1];
  const double bdxcdy = bdx * cdy, cdxbdy = cdx * bdy;
  const double cdxady = cdx * ady, adxcdy = adx * cdy;
  const double adxbdy = adx * bdy, bdxady = bdx * ady;
  const double alift = adx * adx + ady * ady;
  const double blift = bdx * bdx + bdy * bdy;
  const double clift = cdx * cdx + cdy * cdy;
  const double det =
      alift * (bdxcdy - cdxbdy) + blift * (cdxady - adxcdy) + clift * (adxbdy - bdxady);
  const double permanent = (std::abs(bdxcdy) + std::abs(cdxbdy)) * alift +
                           (std::abs(cdxady) + std::abs(adxcdy)) * blift +
                           (std::abs(adxbdy) + std::abs(bdxady)) * clift;
  const double bound = kIccErrBound * permanent;
  if (det > bound) return 1;
  if (-det > bound) return -1;
  return incircle_exact(a, b, c, d);
}

// ---------------------------------------------------------------------------------------------
// Insertion order: a biased randomised insertion order (BRIO) whose rounds are Hilbert-sorted
// by recursive median splits (as CGAL's spatial_sort). The median version adapts to the point
// distribution, which matters for the tube's exponential annulus map where the radii span many
// orders of magnitude and a fixed-resolution Hilbert grid would collapse the inner rows.

class HilbertMedianSort {
 public:
  explicit HilbertMedianSort(const std::vector<double>& xy) : xy_(xy) {}

  void sort(int* begin, int* end) const { sort_rec(begin, end, 0, false, false); }

 private:
  int* split(int* begin, int* end, int axis, bool up) const {
    if (begin >= end) return begin;
    int* middle = begin + (end - begin) / 2;
    const std::vector<double>& xy = xy_;
    if (up) {
      std::nth_element(begin, middle, end,
                       [&](int i, int j) { return xy[2 * i + axis] < xy[2 * j + axis]; });
    } else {
      std::nth_element(begin, middle, end,
                       [&](int i, int j) { return xy[2 * i + axis] > xy[2 * j + axis]; });
    }
    return middle;
  }

  void sort_rec(int* begin, int* end, int x, bool upx, bool upy) const {
    if (end - begin <= 1) return;
    const int y = 1 - x;
    int* m0 = begin;
    int* m4 = end;
    int* m2 = split(m0, m4, x, upx);
    int* m1 = split(m0, m2, y, upy);
    int* m3 = split(m2, m4, y, !upy);
    sort_rec(m0, m1, y, upy, upx);
    sort_rec(m1, m2, x, upx, upy);
    sort_rec(m2, m3, x, upx, upy);
    sort_rec(m3, m4, y, !upy, !upx);
  }

  const std::vector<double>& xy_;
};

void multiscale_sort(const HilbertMedianSort& hilbert, int* begin, int* end) {
  int* middle = begin;
  if (end - begin >= 64) {
    middle = begin + (end - begin) / 4;
    multiscale_sort(hilbert, begin, middle);
  }
  hilbert.sort(middle, end);
}

// ---------------------------------------------------------------------------------------------
// The triangulation. Triangles are counter-clockwise; n[i] is the triangle across the edge
// opposite v[i]. A ghost triangle (u, w, kInf) sits on hull edge u -> w with the outside to the
// left, so the plane plus the vertex at infinity is a triangulated sphere with no special cases
// in the cavity code.

struct Tri {
  int v[3];
  int n[3];
};

class Triangulator {
 public:
  explicit Triangulator(const std::vector<double>& xy)
      : xy_(xy), num_points_(static_cast<int>(xy.size() / 2)), inf_(num_points_) {}

  std::vector<Face> run(std::vector<int> order) {
    if (!start(order)) return {};
    start_of_.assign(num_points_ + 1, -1);
    for (std::size_t k = 3; k < order.size(); ++k) insert(order[k]);
    std::vector<Face> faces;
    faces.reserve(tris_.size() / 2 + 1);
    for (const Tri& t : tris_) {
      if (!is_ghost(t)) faces.push_back({t.v[0], t.v[1], t.v[2]});
    }
    return faces;
  }

 private:
  const double* p(int i) const { return &xy_[2 * i]; }
  bool is_ghost(const Tri& t) const { return t.v[0] == inf_ || t.v[1] == inf_ || t.v[2] == inf_; }

  // Builds the first real triangle and its three ghosts; false when all points are collinear.
  bool start(std::vector<int>& order) {
    if (order.size() < 3) return false;
    const int a = order[0], b = order[1];
    std::size_t k = 2;
    while (k < order.size() && orient(p(a), p(b), p(order[k])) == 0) ++k;
    if (k == order.size()) return false;
    std::swap(order[2], order[k]);
    int c = order[2];
    int a0 = a, b0 = b;
    if (orient(p(a0), p(b0), p(c)) < 0) std::swap(a0, b0);
    tris_.push_back({{a0, b0, c}, {-1, -1, -1}});
    tris_.push_back({{c, b0, inf_}, {-1, -1, -1}});
    tris_.push_back({{a0, c, inf_}, {-1, -1, -1}});
    tris_.push_back({{b0, a0, inf_}, {-1, -1, -1}});
    // Four triangles: link by matching reversed edges directly.
    for (int t = 0; t < 4; ++t) {
      for (int i = 0; i < 3; ++i) {
        const int u = tris_[t].v[(i + 1) % 3], w = tris_[t].v[(i + 2) % 3];
        for (int s = 0; s < 4; ++s) {
          if (s == t) continue;
          for (int j = 0; j < 3; ++j) {
            if (tris_[s].v[(j + 1) % 3] == w && tris_[s].v[(j + 2) % 3] == u) tris_[t].n[i] = s;
          }
        }
      }
    }
    stamp_.assign(4, 0);
    hint_ = 0;
    return true;
  }

  // Whether point q lies in the (open) circumdisk of triangle t; for a ghost, the open outer
  // half-plane of its hull edge plus the open edge itself.
  bool in_conflict(int t, int q) const {
    const Tri& tr = tris_[t];
    int k = -1;
    for (int i = 0; i < 3; ++i) {
      if (tr.v[i] == inf_) k = i;
    }
    if (k < 0) return incircle(p(tr.v[0]), p(tr.v[1]), p(tr.v[2]), p(q)) > 0;
    const int u = tr.v[(k + 1) % 3], w = tr.v[(k + 2) % 3];
    const int o = orient(p(u), p(w), p(q));
    if (o != 0) return o > 0;
    // Collinear with the hull edge: in conflict only strictly between its endpoints.
    const double* pu = p(u);
    const double* pw = p(w);
    const double* pq = p(q);
    const int axis = pu[0] != pw[0] ? 0 : 1;
    const double lo = std::min(pu[axis], pw[axis]), hi = std::max(pu[axis], pw[axis]);
    return pq[axis] > lo && pq[axis] < hi;
  }

  // A triangle whose conflict region contains q: the real triangle holding it, or a ghost whose
  // hull edge q is strictly outside of. Visibility walk from the last triangle created.
  int locate(int q) {
    int t = hint_;
    if (is_ghost(tris_[t])) {
      for (int i = 0; i < 3; ++i) {
        if (tris_[t].v[i] == inf_) t = tris_[t].n[i];
      }
    }
    std::uint32_t rng = 0x9e3779b9u ^ static_cast<std::uint32_t>(q);
    for (;;) {
      rng = rng * 1664525u + 1013904223u;  // a random first edge prevents walking in cycles
      const int first = static_cast<int>((rng >> 16) % 3);
      int next = -1;
      for (int e = 0; e < 3 && next < 0; ++e) {
        const int i = (first + e) % 3;
        const Tri& tr = tris_[t];
        if (orient(p(tr.v[(i + 1) % 3]), p(tr.v[(i + 2) % 3]), p(q)) < 0) next = tr.n[i];
      }
      if (next < 0) return t;
      t = next;
      if (is_ghost(tris_[t])) return t;
    }
  }

  void insert(int q) {
    ++current_;
    const int seed = locate(q);
    cavity_.clear();
    boundary_.clear();
    cavity_.push_back(seed);
    stamp_[seed] = current_;
    // Depth-first growth over triangles whose circumdisk holds q. The region is connected and
    // star-shaped from q when the predicates are exact.
    for (std::size_t c = 0; c < cavity_.size(); ++c) {
      const int t = cavity_[c];
      for (int i = 0; i < 3; ++i) {
        const int o = tris_[t].n[i];
        if (stamp_[o] == current_) continue;  // already in the cavity
        if (stamp_[o] != -current_ && in_conflict(o, q)) {
          stamp_[o] = current_;
          cavity_.push_back(o);
        } else {
          stamp_[o] = -current_;  // outside; a triangle may border the cavity on several edges
          boundary_.push_back({t, i});
        }
      }
    }
    // One new triangle (q, a, b) per boundary edge a -> b; cavity slots are reused first.
    std::size_t reuse = 0;
    new_tris_.clear();
    for (const auto& be : boundary_) {
      const Tri& old = tris_[be.t];
      const int a = old.v[(be.i + 1) % 3], b = old.v[(be.i + 2) % 3], outside = old.n[be.i];
      new_tris_.push_back({a, b, outside});
    }
    created_.clear();
    for (const auto& nt : new_tris_) {
      int slot;
      if (reuse < cavity_.size()) {
        slot = cavity_[reuse++];
      } else {
        slot = static_cast<int>(tris_.size());
        tris_.push_back({});
        stamp_.push_back(0);
      }
      tris_[slot] = {{q, nt.a, nt.b}, {nt.outside, -1, -1}};
      Tri& out = tris_[nt.outside];
      for (int j = 0; j < 3; ++j) {
        if (out.v[j] != nt.a && out.v[j] != nt.b) out.n[j] = slot;
      }
      start_of_[nt.a] = slot;
      created_.push_back(slot);
    }
    for (int slot : created_) {
      const int b = tris_[slot].v[2];
      const int next = start_of_[b];
      tris_[slot].n[1] = next;  // edge (b, q), opposite a
      tris_[next].n[2] = slot;  // edge (q, b), opposite the next triangle's far vertex
    }
    hint_ = created_.front();
  }

  struct BoundaryEdge {
    int t;
    int i;
  };
  struct NewTri {
    int a, b, outside;
  };

  const std::vector<double>& xy_;
  const int num_points_;
  const int inf_;
  std::vector<Tri> tris_;
  std::vector<int> stamp_;  // +k: in the cavity of insertion k, -k: tested outside
  int current_ = 0;
  int hint_ = 0;
  std::vector<int> start_of_;  // new triangle (q, a, b) by its vertex a
  std::vector<int> cavity_, created_;
  std::vector<BoundaryEdge> boundary_;
  std::vector<NewTri> new_tris_;
};

}  // namespace

std::vector<Face> delaunay_2d(const std::vector<double>& xy) {
  if (xy.size() % 2 != 0) throw InvalidInput("xy", "odd number of coordinates");
  const int n = static_cast<int>(xy.size() / 2);
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(xy[2 * i]) || !std::isfinite(xy[2 * i + 1])) {
      throw InvalidInput("point " + std::to_string(i), "non-finite coordinate");
    }
  }
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  {
    // Duplicates would make a zero-area triangle; find them once, up front, by sorting.
    std::vector<int> sorted = order;
    std::sort(sorted.begin(), sorted.end(), [&](int i, int j) {
      if (xy[2 * i] != xy[2 * j]) return xy[2 * i] < xy[2 * j];
      if (xy[2 * i + 1] != xy[2 * j + 1]) return xy[2 * i + 1] < xy[2 * j + 1];
      return i < j;
    });
    for (int k = 1; k < n; ++k) {
      const int i = sorted[k - 1], j = sorted[k];
      if (xy[2 * i] == xy[2 * j] && xy[2 * i + 1] == xy[2 * j + 1]) {
        throw InvalidInput("point " + std::to_string(j), "duplicates point " + std::to_string(i));
      }
    }
  }
  // A fixed seed keeps the triangulation of cocircular input reproducible.
  // Fisher-Yates by hand: std::shuffle's algorithm differs between standard libraries.
  std::mt19937_64 rng(0x5eed5eedULL);
  for (int i = n - 1; i > 0; --i) {
    std::swap(order[i], order[static_cast<int>(rng() % static_cast<std::uint64_t>(i + 1))]);
  }
  const HilbertMedianSort hilbert(xy);
  multiscale_sort(hilbert, order.data(), order.data() + n);
  return Triangulator(xy).run(std::move(order));
}

}  // namespace plateau::engine
