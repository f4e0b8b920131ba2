#include "energy/terms/area_term.hpp"

#include <algorithm>

namespace plateau::engine::energy {

void area_triangle_hessian(const Vec3& a, const Vec3& b, const Vec3& c, double* h) {
  std::fill(h, h + 81, 0.0);
  const Vec3 w = (b - a).cross(c - a);
  const double len = w.norm();
  if (!(len > 0.0)) return;
  const Vec3 n = w / len;
  const std::array<Eigen::Matrix3d, 3> J = {cross_matrix(c - b), cross_matrix(a - c),
                                            cross_matrix(b - a)};
  const Eigen::Matrix3d P = (Eigen::Matrix3d::Identity() - n * n.transpose()) / (2.0 * len);
  const Eigen::Matrix3d N = 0.5 * cross_matrix(n);
  for (int k = 0; k < 3; ++k)
    for (int l = 0; l < 3; ++l) {
      Eigen::Matrix3d m = J[k].transpose() * P * J[l];
      if (l == (k + 1) % 3) m -= N;  // (a,b), (b,c), (c,a)
      if (k == (l + 1) % 3) m += N;  // (b,a), (c,b), (a,c)
      add_block(h, k, l, m);
    }
}

AreaTerm::AreaTerm(const Mesh& mesh) : gather_(mesh) {}

double AreaTerm::value_gradient(const Eigen::VectorXd& x, double weight, Eigen::VectorXd* grad) {
  const bool want = grad != nullptr;
  return gather_.run(x, weight, grad,
                     [want](int, const Vec3& a, const Vec3& b, const Vec3& c, double* out) {
                       const Vec3 w = (b - a).cross(c - a);
                       const double len = w.norm();
                       if (want) {
                         const Vec3 n = len > 0.0 ? Vec3(w / len) : Vec3::Zero();
                         const Vec3 ga = 0.5 * n.cross(c - b), gb = 0.5 * n.cross(a - c),
                                    gc = 0.5 * n.cross(b - a);
                         for (int d = 0; d < 3; ++d) {
                           out[d] = ga[d];
                           out[3 + d] = gb[d];
                           out[6 + d] = gc[d];
                         }
                       }
                       return 0.5 * len;
                     });
}

void AreaTerm::element_hessian(const Eigen::VectorXd& x, int e, double weight, HessianKind kind,
                               double* h) const {
  const Face& t = gather_.faces()[e];
  area_triangle_hessian(x.segment<3>(3 * t[0]), x.segment<3>(3 * t[1]), x.segment<3>(3 * t[2]), h);
  for (int i = 0; i < 81; ++i) h[i] *= weight;
  if (kind == HessianKind::Projected) project_psd(h, 9);
}

}  // namespace plateau::engine::energy
