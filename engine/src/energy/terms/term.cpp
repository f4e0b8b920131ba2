#include "energy/terms/term.hpp"

#include <Eigen/Eigenvalues>

namespace plateau::engine::energy {

void Term::hessian_vector(const Eigen::VectorXd& x, const Eigen::VectorXd& v, double weight,
                          HessianKind kind, Eigen::VectorXd& out) const {
  double h[81];
  for (int e = 0; e < num_elements(); ++e) {
    const Stencil s = element(e);
    element_hessian(x, e, weight, kind, h);
    for (int k = 0; k < 3; ++k) {
      if (s[k] < 0) continue;
      for (int i = 0; i < 3; ++i) {
        double sum = 0.0;
        for (int l = 0; l < 3; ++l) {
          if (s[l] < 0) continue;
          for (int j = 0; j < 3; ++j) sum += h[9 * (3 * k + i) + 3 * l + j] * v[3 * s[l] + j];
        }
        out[3 * s[k] + i] += sum;
      }
    }
  }
}

void project_psd(double* h, int n) {
  Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> m(h, n, n);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 9, 9> a = 0.5 * (m + m.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 9, 9>> es(a);
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 9, 1> lambda = es.eigenvalues().cwiseMax(0.0);
  m = es.eigenvectors() * lambda.asDiagonal() * es.eigenvectors().transpose();
}

}  // namespace plateau::engine::energy

namespace plateau::engine::energy {
namespace {
// Below this face count the OpenMP fork/join costs more than the face loop.
constexpr int kParallelFaces = 2000;
}  // namespace

FaceGather::FaceGather(const Mesh& mesh) : n_(mesh.num_vertices()), faces_(mesh.faces) {
  const Topology topo = build_topology(mesh);
  vf_offsets_ = topo.vertex_face_offsets;
  vf_list_ = topo.vertex_face_list;
  buf_.assign(9 * faces_.size(), 0.0);
}

bool FaceGather::parallel() const { return num_faces() >= kParallelFaces; }

void FaceGather::gather(double weight, Eigen::VectorXd& grad) const {
  const double* buf = buf_.data();
  double* g = grad.data();
#pragma omp parallel for schedule(static) if (parallel())
  for (int v = 0; v < n_; ++v) {
    double s[3] = {0.0, 0.0, 0.0};
    for (int i = vf_offsets_[v]; i < vf_offsets_[v + 1]; ++i) {
      const auto [f, k] = vf_list_[i];
      const double* out = buf + 9 * static_cast<std::size_t>(f) + 3 * k;
      for (int d = 0; d < 3; ++d) s[d] += out[d];
    }
    for (int d = 0; d < 3; ++d) g[3 * v + d] += weight * s[d];
  }
}

}  // namespace plateau::engine::energy
