#include "energy/objective.hpp"

#include "energy/ecvt_stencil.hpp"

#include <omp.h>

#include <algorithm>
#include <array>

namespace plateau::engine::energy {
namespace {

constexpr int kStride = 27;  // per face: 9 ecvt, 9 volume, 9 area gradient values
constexpr int kMaxThreads = 64;
// Below this face count the threads cost more than they save.
constexpr int kParallelFaces = 2000;

}  // namespace

Assembler::Assembler(const Model& model)
    : n_(model.mesh.num_vertices()), faces_(model.mesh.faces) {
  const Topology topo = build_topology(model.mesh);
  vf_offsets_ = topo.vertex_face_offsets;
  vf_list_ = topo.vertex_face_list;
  boundary_ = topo.boundary;
  for (const auto& loop : topo.boundary_loops) anchors_.push_back(model.loop_anchor(loop));
  face_buf_.assign(kStride * faces_.size(), 0.0);
}

EnergyValues Assembler::evaluate(const Eigen::VectorXd& x, const EnergyGradients& grads) {
  const int m = static_cast<int>(faces_.size());
  const bool want_ecvt = grads.ecvt != nullptr;
  const bool want_vol = grads.volume != nullptr;
  const bool want_area = grads.area != nullptr;
  double* buf = face_buf_.data();
  const double* px = x.data();

  // Per-face terms; the sums are kept per thread and added in thread order, so that a run is
  // reproducible for a given thread count without a second pass over the buffer.
  const bool parallel = m >= kParallelFaces;
  const int threads = parallel ? std::min(omp_get_max_threads(), kMaxThreads) : 1;
  std::array<std::array<double, 3>, kMaxThreads> partial{};
#pragma omp parallel num_threads(threads) if (parallel)
  {
    const int tid = omp_get_thread_num();
    const int nt = omp_get_num_threads();
    const int begin = static_cast<int>(static_cast<long long>(m) * tid / nt);
    const int end = static_cast<int>(static_cast<long long>(m) * (tid + 1) / nt);
    double se = 0.0, sv = 0.0, sa = 0.0;
    for (int f = begin; f < end; ++f) {
      const Face& t = faces_[f];
      const Vec3 a(px + 3 * t[0]), b(px + 3 * t[1]), c(px + 3 * t[2]);
      double* out = buf + static_cast<std::size_t>(kStride) * f;
      if (want_ecvt) {
        const TriangleEnergy e = ecvt_triangle(a, b, c);
        se += e.energy;
        for (int k = 0; k < 3; ++k)
          for (int d = 0; d < 3; ++d) out[3 * k + d] = e.grad[k][d];
      } else if (grads.ecvt_value) {
        se += ecvt_triangle_energy(a, b, c);
      }
      const TriangleVolume v = volume_triangle(a, b, c);
      sv += v.volume;
      if (want_vol)
        for (int k = 0; k < 3; ++k)
          for (int d = 0; d < 3; ++d) out[9 + 3 * k + d] = v.grad[k][d];
      const TriangleArea ar = area_triangle(a, b, c);
      sa += ar.area;
      if (want_area)
        for (int k = 0; k < 3; ++k)
          for (int d = 0; d < 3; ++d) out[18 + 3 * k + d] = ar.grad[k][d];
    }
    partial[tid] = {se, sv, sa};
  }

  // Gather per vertex through the incidence lists: no atomics, the same order on every run.
  if (want_ecvt || want_vol || want_area) {
    double* ge = want_ecvt ? grads.ecvt->data() : nullptr;
    double* gv = want_vol ? grads.volume->data() : nullptr;
    double* ga = want_area ? grads.area->data() : nullptr;
    const double scale = static_cast<double>(n_);  // the factor N of F_ECVT
#pragma omp parallel for schedule(static) num_threads(threads) if (parallel)
    for (int v = 0; v < n_; ++v) {
      double e[3] = {0, 0, 0}, w[3] = {0, 0, 0}, s[3] = {0, 0, 0};
      for (int i = vf_offsets_[v]; i < vf_offsets_[v + 1]; ++i) {
        const auto [f, k] = vf_list_[i];
        const double* out = buf + static_cast<std::size_t>(kStride) * f + 3 * k;
        for (int d = 0; d < 3; ++d) {
          if (ge) e[d] += out[d];
          if (gv) w[d] += out[9 + d];
          if (ga) s[d] += out[18 + d];
        }
      }
      for (int d = 0; d < 3; ++d) {
        if (ge) ge[3 * v + d] = scale * e[d];
        if (gv) gv[3 * v + d] = w[d];
        if (ga) ga[3 * v + d] = s[d];
      }
    }
  }

  EnergyValues values;
  for (int i = 0; i < threads; ++i) {
    values.ecvt += partial[i][0];
    values.volume += partial[i][1];
    values.area += partial[i][2];
  }
  values.ecvt *= static_cast<double>(n_);

  // Cone faces (anchor, to, from) close each boundary loop; they use the opposite half-edge.
  for (const BoundaryHalfedge& h : boundary_) {
    const Vec3& g = anchors_[h.loop];
    const Vec3 p(px + 3 * h.from), q(px + 3 * h.to);
    values.volume += g.dot(q.cross(p)) / 6.0;
    if (want_vol) {
      grads.volume->segment<3>(3 * h.to) += p.cross(g) / 6.0;
      grads.volume->segment<3>(3 * h.from) += g.cross(q) / 6.0;
    }
  }
  return values;
}

}  // namespace plateau::engine::energy
