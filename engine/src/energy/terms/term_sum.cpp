#include "energy/terms/term_sum.hpp"

#include "plateau/engine/errors.hpp"

#include <algorithm>
#include <numeric>
#include <stdexcept>

namespace plateau::engine::energy {
namespace {

// Elements per chunk of the assembly, and the chunk size below which it runs on one thread.
constexpr int kChunk = 4096;
constexpr int kParallelElements = 512;

// Adds the element blocks of every term into the pattern's values: block 3 copies the 3x3
// blocks, block 1 contracts them with the directions (n_r^T H_rc n_c). The element Hessians of a
// chunk are computed in parallel into the chunk buffer, then added in element order, so that the
// result is the same for any thread count.
void assemble_into(HessianPattern& pattern, std::vector<double>& chunk,
                   const std::vector<const Term*>& terms, const std::vector<double>& weights,
                   const std::vector<int>& unknown, const Eigen::VectorXd& x,
                   const Eigen::VectorXd* directions, HessianKind kind) {
  Eigen::SparseMatrix<double>& m = pattern.matrix();
  double* val = m.valuePtr();
  std::fill(val, val + m.nonZeros(), 0.0);
  chunk.resize(81 * static_cast<std::size_t>(kChunk));
  for (int t = 0; t < static_cast<int>(terms.size()); ++t) {
    const Term& term = *terms[t];
    const double w = weights[t];
    if (w == 0.0) continue;
    const int ne = term.num_elements();
    for (int begin = 0; begin < ne; begin += kChunk) {
      const int count = std::min(kChunk, ne - begin);
#pragma omp parallel for schedule(static) if (count >= kParallelElements)
      for (int i = 0; i < count; ++i)
        term.element_hessian(x, begin + i, w, kind, chunk.data() + 81 * static_cast<std::size_t>(i));
      for (int i = 0; i < count; ++i) {
        const int e = begin + i;
        const double* h = chunk.data() + 81 * static_cast<std::size_t>(i);
        const Stencil s = term.element(e);
        for (int k = 0; k < 3; ++k) {
          if (s[k] < 0) continue;
          for (int l = 0; l < 3; ++l) {
            if (s[l] < 0) continue;
            const long base = pattern.base(t, e, k, l);
            if (base < 0) continue;
            if (directions) {
              const double* nr = directions->data() + 3 * s[k];
              const double* nc = directions->data() + 3 * s[l];
              double sum = 0.0;
              for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b) sum += nr[a] * h[9 * (3 * k + a) + 3 * l + b] * nc[b];
              val[base] += sum;
            } else {
              const int col = unknown.empty() ? s[l] : unknown[s[l]];
              for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b)
                  val[pattern.entry(base, col, a, b)] += h[9 * (3 * k + a) + 3 * l + b];
            }
          }
        }
      }
    }
  }
}

}  // namespace

void HessianPattern::build(const std::vector<const Term*>& terms, const std::vector<int>& unknown,
                           int num_unknowns, int block) {
  block_ = block;
  const auto id = [&](int v) { return v < 0 ? -1 : (unknown.empty() ? v : unknown[v]); };
  std::vector<std::vector<int>> rows(num_unknowns);
  for (int u = 0; u < num_unknowns; ++u) rows[u].push_back(u);  // the diagonal, always
  for (const Term* term : terms)
    for (int e = 0; e < term->num_elements(); ++e) {
      const Stencil s = term->element(e);
      for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) {
          const int r = id(s[k]), c = id(s[l]);
          if (r >= 0 && c >= 0) rows[c].push_back(r);
        }
    }
  col_count_.assign(num_unknowns, 0);
  std::vector<Eigen::Triplet<double>> triplets;
  std::size_t total = 0;
  for (int c = 0; c < num_unknowns; ++c) {
    std::sort(rows[c].begin(), rows[c].end());
    rows[c].erase(std::unique(rows[c].begin(), rows[c].end()), rows[c].end());
    col_count_[c] = static_cast<int>(rows[c].size());
    total += rows[c].size();
  }
  triplets.reserve(total * block * block);
  for (int c = 0; c < num_unknowns; ++c)
    for (int r : rows[c])
      for (int i = 0; i < block; ++i)
        for (int j = 0; j < block; ++j) triplets.emplace_back(block * r + i, block * c + j, 0.0);
  m_.resize(block * num_unknowns, block * num_unknowns);
  m_.setFromTriplets(triplets.begin(), triplets.end());
  m_.makeCompressed();

  term_offset_.assign(terms.size() + 1, 0);
  for (std::size_t t = 0; t < terms.size(); ++t)
    term_offset_[t + 1] = term_offset_[t] + 9 * static_cast<std::size_t>(terms[t]->num_elements());
  slots_.assign(term_offset_.back(), -1);
  const int* outer = m_.outerIndexPtr();
  for (std::size_t t = 0; t < terms.size(); ++t)
    for (int e = 0; e < terms[t]->num_elements(); ++e) {
      const Stencil s = terms[t]->element(e);
      for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) {
          const int r = id(s[k]), c = id(s[l]);
          if (r < 0 || c < 0) continue;
          const auto& col = rows[c];
          const long rank = std::lower_bound(col.begin(), col.end(), r) - col.begin();
          slots_[term_offset_[t] + 9 * static_cast<std::size_t>(e) + 3 * k + l] =
              outer[block * c] + block * rank;
        }
    }
  built_ = true;
}

int TermSum::add(std::unique_ptr<Term> term, double weight) {
  if (!term) throw std::logic_error("TermSum::add: null term");
  if (term->num_vertices() != n_)
    throw InvalidInput("term " + term->name(), "has a different vertex count than the sum");
  terms_.push_back(std::move(term));
  weights_.push_back(weight);
  pattern_ = HessianPattern();
  return size() - 1;
}

bool TermSum::has_exact_hessian() const {
  return std::all_of(terms_.begin(), terms_.end(),
                     [](const auto& t) { return t->has_exact_hessian(); });
}

std::vector<const Term*> TermSum::term_pointers() const {
  std::vector<const Term*> out;
  for (const auto& t : terms_) out.push_back(t.get());
  return out;
}

double TermSum::value_gradient(const Eigen::VectorXd& x, Eigen::VectorXd* grad) {
  if (grad) {
    if (grad->size() != 3 * n_) grad->resize(3 * n_);
    grad->setZero();
  }
  double f = 0.0;
  for (int i = 0; i < size(); ++i) f += weights_[i] * terms_[i]->value_gradient(x, weights_[i], grad);
  return f;
}

const Eigen::SparseMatrix<double>& TermSum::hessian(const Eigen::VectorXd& x, HessianKind kind) {
  if (kind == HessianKind::Exact && !has_exact_hessian())
    throw std::logic_error("TermSum::hessian: a term has no exact Hessian");
  const std::vector<const Term*> terms = term_pointers();
  if (!pattern_.built()) pattern_.build(terms, {}, n_, 3);
  assemble_into(pattern_, chunk_, terms, weights_, {}, x, nullptr, kind);
  return pattern_.matrix();
}

void TermSum::hessian_vector(const Eigen::VectorXd& x, const Eigen::VectorXd& v, HessianKind kind,
                             Eigen::VectorXd& out) const {
  out.setZero(3 * n_);
  for (int i = 0; i < size(); ++i) terms_[i]->hessian_vector(x, v, weights_[i], kind, out);
}

ReducedHessian::ReducedHessian(const TermSum& sum, std::vector<int> unknown, int num_unknowns)
    : unknown_(std::move(unknown)), k_(num_unknowns) {
  if (static_cast<int>(unknown_.size()) != sum.num_vertices())
    throw std::logic_error("ReducedHessian: one unknown index per vertex expected");
  pattern_.build(sum.term_pointers(), unknown_, k_, 1);
}

const Eigen::SparseMatrix<double>& ReducedHessian::assemble(TermSum& sum, const Eigen::VectorXd& x,
                                                            const Eigen::VectorXd& directions,
                                                            HessianKind kind) {
  std::vector<double> weights(sum.size());
  for (int i = 0; i < sum.size(); ++i) weights[i] = sum.weight(i);
  assemble_into(pattern_, chunk_, sum.term_pointers(), weights, unknown_, x, &directions, kind);
  return pattern_.matrix();
}

}  // namespace plateau::engine::energy
