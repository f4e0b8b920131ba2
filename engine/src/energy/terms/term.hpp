// The common interface of the energy terms (docs/METHOD.md sections 1-3): a scalar function of the 3N
// vertex coordinates on a fixed connectivity, with its gradient and a sparse Hessian built from
// per-element blocks.
//
// A term is a sum over elements (triangles, cone faces, edges), each touching at most three
// vertices. Each element gives its 9x9 Hessian block (rows and columns 3k + d for its k-th vertex
// and coordinate d; unused vertex slots are -1 and their rows zero) in one of two kinds:
//  - Exact: the exact second derivative (where the term has one), for Hessian-vector products and
//    Newton steps. It may be indefinite (volume, area).
//  - Projected: a positive-semidefinite approximation, for preconditioners and projected Newton:
//    the exact block times the weight, with negative eigenvalues clamped to zero by a 9x9
//    eigen-decomposition (project_psd), or a term's own PSD surrogate (ECVT: see ecvt_term.hpp).
// The weight is applied before the projection, so a negative weight (a pressure term -p Vol)
// still gives a PSD block.
//
// The element list is fixed per connectivity, so the sparsity pattern is too: TermSum builds it
// once and fills values into the same CSC arrays on every assembly (term_sum.hpp).
//
// Adding a term: derive from Term in a file pair engine/src/energy/terms/<name>_term.{hpp,cpp},
// implement value_gradient, the element list and element_hessian, and give it a test
// tests/engine/energy_term_<name>_test.cpp built on tests/support/term_checks.hpp (finite
// differences of the gradient and the Hessian-vector product, PSD of the projection).
#pragma once
#include "plateau/engine/mesh.hpp"

#include <Eigen/Core>
#include <omp.h>

#include <algorithm>
#include <array>
#include <string>
#include <vector>

namespace plateau::engine::energy {

enum class HessianKind { Exact, Projected };

/// Vertices of one element; unused slots are -1 (cone faces and edges use two).
using Stencil = std::array<int, 3>;

class Term {
 public:
  virtual ~Term() = default;
  virtual std::string name() const = 0;
  /// Number of vertices of the connectivity (the gradient has 3 * num_vertices() entries).
  virtual int num_vertices() const = 0;
  /// The term's value at x; when grad is set, adds weight * dterm/dx into it (3N, sized by the
  /// caller). Allocates nothing.
  virtual double value_gradient(const Eigen::VectorXd& x, double weight,
                                Eigen::VectorXd* grad) = 0;
  double value(const Eigen::VectorXd& x) { return value_gradient(x, 1.0, nullptr); }

  virtual int num_elements() const = 0;
  virtual Stencil element(int e) const = 0;
  /// Whether element_hessian can give the Exact kind (ECVT gives only its PSD surrogate).
  virtual bool has_exact_hessian() const { return true; }
  /// weight * (the element's Hessian block) of the given kind into h (81 values, row-major).
  /// Thread-safe for distinct e (const, no shared scratch).
  virtual void element_hessian(const Eigen::VectorXd& x, int e, double weight, HessianKind kind,
                               double* h) const = 0;

  /// out += weight * H v over all elements (H of the given kind); v and out are 3N.
  void hessian_vector(const Eigen::VectorXd& x, const Eigen::VectorXd& v, double weight,
                      HessianKind kind, Eigen::VectorXd& out) const;
};

/// Replaces the symmetric n x n matrix h (row-major, n <= 9) by its projection onto the PSD cone:
/// the eigen-decomposition with negative eigenvalues set to zero. h is symmetrised first.
void project_psd(double* h, int n);

/// Row-major 9x9 block helpers for element Hessians.
inline void add_block(double* h, int k, int l, const Eigen::Matrix3d& m) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) h[9 * (3 * k + i) + 3 * l + j] += m(i, j);
}

/// Cross-product matrix [v]x with [v]x w = v x w.
inline Eigen::Matrix3d cross_matrix(const Vec3& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

}  // namespace plateau::engine::energy

namespace plateau::engine::energy {

/// Per-face gradient pieces gathered per vertex without atomics: a face loop writes 9 values per
/// face into a preallocated buffer (in parallel above a size threshold), then each vertex sums its
/// incident faces' pieces in a fixed order (reproducible for any thread count).
class FaceGather {
 public:
  explicit FaceGather(const Mesh& mesh);
  int num_faces() const { return static_cast<int>(faces_.size()); }
  int num_vertices() const { return n_; }
  const std::vector<Face>& faces() const { return faces_; }
  /// Runs f(face index, a, b, c, out9) over all faces and returns the sum of its results; when
  /// grad is set adds weight * the gathered pieces into it. f must be thread-safe.
  template <class F>
  double run(const Eigen::VectorXd& x, double weight, Eigen::VectorXd* grad, F&& f);
  bool parallel() const;

 private:
  void gather(double weight, Eigen::VectorXd& grad) const;
  int n_ = 0;
  std::vector<Face> faces_;
  std::vector<int> vf_offsets_;
  std::vector<std::array<int, 2>> vf_list_;
  std::vector<double> buf_;
};

template <class F>
double FaceGather::run(const Eigen::VectorXd& x, double weight, Eigen::VectorXd* grad, F&& f) {
  const int m = num_faces();
  const double* px = x.data();
  double* buf = buf_.data();
  // Per-thread partial sums over contiguous face ranges, added in thread order: reproducible for
  // a given thread count.
  constexpr int kMaxThreads = 64;
  std::array<double, kMaxThreads> partial{};
  const bool par = parallel();
  int used = 1;
#pragma omp parallel if (par)
  {
    const int nt = std::min(omp_get_num_threads(), kMaxThreads);
    const int tid = omp_get_thread_num();
    if (tid == 0) used = nt;
    if (tid < nt) {
      const int begin = static_cast<int>(static_cast<long long>(m) * tid / nt);
      const int end = static_cast<int>(static_cast<long long>(m) * (tid + 1) / nt);
      double sum = 0.0;
      for (int i = begin; i < end; ++i) {
        const Face& t = faces_[i];
        const Vec3 a(px + 3 * t[0]), b(px + 3 * t[1]), c(px + 3 * t[2]);
        sum += f(i, a, b, c, buf + 9 * static_cast<std::size_t>(i));
      }
      partial[tid] = sum;
    }
  }
  double sum = 0.0;
  for (int i = 0; i < used; ++i) sum += partial[i];
  if (grad) gather(weight, *grad);
  return sum;
}

}  // namespace plateau::engine::energy
