// A weighted sum of energy terms, F = sum_i w_i F_i, with its gradient and sparse Hessian
// (term.hpp). The objectives of the solver (CVT-CMC: ECVT - 3t Vol + boundary spacing; the border
// phase: area; the polish: area - p Vol) are instances.
//
// Hessians are assembled into a fixed sparsity pattern: the pattern (the union of the terms'
// element stencils) is built once on the first assembly, with a map from every element block to
// its place in the CSC value array; later assemblies only zero and refill the values, allocating
// nothing: element Hessians are computed in parallel chunk by chunk and added in element order
// (the same result for any thread count). The pattern holds until a term is added.
//
// ReducedHessian contracts the same element blocks with one fixed direction per vertex, giving
// the Hessian in one scalar unknown per moving vertex (x_v = x0_v + s_v n_v): entries
// n_u^T H_uv n_v. The polish's Newton system is that of area - p Vol (polish.hpp).
#pragma once
#include "energy/terms/term.hpp"

#include <Eigen/SparseCore>

#include <memory>
#include <vector>

namespace plateau::engine::energy {

/// Fixed CSC pattern over the element stencils of some terms, in `block` unknowns per vertex
/// (3: coordinates; 1: one scalar per vertex). Vertices with unknown[v] < 0 are left out.
class HessianPattern {
 public:
  void build(const std::vector<const Term*>& terms, const std::vector<int>& unknown,
             int num_unknowns, int block);
  bool built() const { return built_; }
  Eigen::SparseMatrix<double>& matrix() { return m_; }
  /// Index into the value array of the block (term t, element e, stencil slots k, l), entry
  /// (i, j); -1 when either slot's vertex is left out.
  long base(int t, int e, int k, int l) const {
    return slots_[term_offset_[t] + 9 * static_cast<std::size_t>(e) + 3 * k + l];
  }
  long entry(long base, int col_vertex, int i, int j) const {
    return base + static_cast<long>(j) * block_ * col_count_[col_vertex] + i;
  }

 private:
  bool built_ = false;
  int block_ = 3;
  Eigen::SparseMatrix<double> m_;
  std::vector<std::size_t> term_offset_;
  std::vector<long> slots_;
  std::vector<int> col_count_;  // per vertex: the number of row vertices in its columns
};

class TermSum {
 public:
  explicit TermSum(int num_vertices) : n_(num_vertices) {}
  /// Adds a term with a weight; returns its index. Throws InvalidInput when the term's vertex
  /// count differs from the sum's.
  int add(std::unique_ptr<Term> term, double weight);
  int size() const { return static_cast<int>(terms_.size()); }
  int num_vertices() const { return n_; }
  Term& term(int i) { return *terms_[i]; }
  double weight(int i) const { return weights_[i]; }
  void set_weight(int i, double w) { weights_[i] = w; }
  bool has_exact_hessian() const;

  /// F(x); when grad is set it is overwritten with dF/dx (3N, resized if needed).
  double value_gradient(const Eigen::VectorXd& x, Eigen::VectorXd* grad);
  /// The 3N x 3N Hessian of the given kind (both triangles stored), in the fixed pattern.
  /// Exact needs has_exact_hessian(). The reference stays valid until the next call.
  const Eigen::SparseMatrix<double>& hessian(const Eigen::VectorXd& x, HessianKind kind);
  /// out = H v (3N), element by element, without assembling.
  void hessian_vector(const Eigen::VectorXd& x, const Eigen::VectorXd& v, HessianKind kind,
                      Eigen::VectorXd& out) const;

  std::vector<const Term*> term_pointers() const;

 private:
  int n_;
  std::vector<std::unique_ptr<Term>> terms_;
  std::vector<double> weights_;
  HessianPattern pattern_;
  std::vector<double> chunk_;  // element Hessians of one assembly chunk
};

/// The Hessian of a TermSum in one scalar unknown per moving vertex along fixed directions.
class ReducedHessian {
 public:
  /// unknown[v]: the unknown of vertex v, or -1 for a held vertex; num_unknowns = max + 1.
  ReducedHessian(const TermSum& sum, std::vector<int> unknown, int num_unknowns);
  /// K_uv = sum_i w_i n_u^T H_i,uv n_v with n_v = directions.segment<3>(3 v).
  const Eigen::SparseMatrix<double>& assemble(TermSum& sum, const Eigen::VectorXd& x,
                                              const Eigen::VectorXd& directions, HessianKind kind);
  int size() const { return k_; }

 private:
  std::vector<int> unknown_;
  int k_ = 0;
  HessianPattern pattern_;
  std::vector<double> chunk_;
};

}  // namespace plateau::engine::energy
