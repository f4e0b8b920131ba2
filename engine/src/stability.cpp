#include "plateau/engine/stability.hpp"

#include "energy/objective.hpp"
#include "energy/terms/area_term.hpp"
#include "energy/terms/cable_length_term.hpp"
#include "energy/terms/term_sum.hpp"
#include "energy/terms/volume_term.hpp"
#include "plateau/engine/errors.hpp"

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <Spectra/SymGEigsShiftSolver.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <sstream>

namespace plateau::engine {
namespace {

using SpMat = Eigen::SparseMatrix<double>;

// The moving vertices, their directions and lumped masses.
struct Frame {
  std::vector<int> vertex;   // per unknown
  std::vector<Vec3> dir;     // per unknown, unit
  std::vector<double> mass;  // per unknown: a third of the incident face areas
  std::vector<int> cable;    // per unknown: its cable, or -1
  std::vector<int> surface;  // per unknown: its support, or -1
  std::vector<char> free;    // per unknown: a free vertex off the boundary (the pressure fit)
  std::vector<int> unknown;  // per vertex: its unknown, or -1 (held)
  std::vector<std::array<int, 2>> along;  // per vertex: boundary neighbours (prev, next)
};

Frame build_frame(const Model& model, const Topology& topo) {
  const Mesh& mesh = model.mesh;
  const int n = mesh.num_vertices();
  std::vector<char> boundary(n, 0), non_manifold(n, 0);
  Frame f;
  f.along.assign(n, {-1, -1});
  f.unknown.assign(n, -1);
  for (const BoundaryHalfedge& h : topo.boundary) {
    boundary[h.from] = boundary[h.to] = 1;
    f.along[h.from][1] = h.to;
    f.along[h.to][0] = h.from;
  }
  for (int e = 0; e < topo.num_edges(); ++e)
    if (topo.edge_valence(e) > 2) non_manifold[topo.edges[e][0]] = non_manifold[topo.edges[e][1]] = 1;
  for (int v = 0; v < n; ++v) {
    if (non_manifold[v] || topo.vertex_face_offsets[v + 1] == topo.vertex_face_offsets[v]) continue;
    Vec3 normal = Vec3::Zero();
    double area = 0.0;
    for (int i = topo.vertex_face_offsets[v]; i < topo.vertex_face_offsets[v + 1]; ++i) {
      const Face& t = mesh.faces[topo.vertex_face_list[i][0]];
      const Vec3 a = mesh.point(t[0]);
      const Vec3 cross = (mesh.point(t[1]) - a).cross(mesh.point(t[2]) - a);
      normal += cross;
      area += cross.norm() / 6.0;
    }
    const VertexConstraint& c = model.constraints[v];
    Vec3 d = Vec3::Zero();
    int cable = -1, surface = -1;
    bool is_free = false;
    if (!boundary[v] && c.kind == VertexKind::Free) {
      d = normal;
      is_free = true;
    } else if (boundary[v] && f.along[v][0] >= 0 && f.along[v][1] >= 0 &&
               (c.kind == VertexKind::OnSurface || c.kind == VertexKind::Cable)) {
      const Vec3 chord = mesh.point(f.along[v][1]) - mesh.point(f.along[v][0]);
      if (c.kind == VertexKind::OnSurface) {
        surface = c.surface;
        d = model.surfaces[c.surface].normal_at(mesh.point(v)).cross(chord);
      } else {
        cable = c.cable;
        d = normal.cross(chord);
      }
    } else {
      continue;
    }
    const double len = d.norm();
    if (!(len > 0.0)) continue;
    f.unknown[v] = static_cast<int>(f.vertex.size());
    f.vertex.push_back(v);
    f.dir.push_back(d / len);
    f.mass.push_back(area);
    f.cable.push_back(cable);
    f.surface.push_back(surface);
    f.free.push_back(is_free ? 1 : 0);
  }
  return f;
}

// y = S x with S = Z (Z^T (K - sigma M) Z)^-1 Z^T, Z spanning {u : C^T u = 0}, by the Schur
// complement of the KKT system on a sparse LDL^T factor of K - sigma M.
class ConstrainedShiftInvert {
 public:
  using Scalar = double;
  ConstrainedShiftInvert(const SpMat& K, const Eigen::VectorXd& mass, const Eigen::MatrixXd& C)
      : K_(K), mass_(mass), C_(C), tmp_(K.rows()) {}
  Eigen::Index rows() const { return K_.rows(); }
  Eigen::Index cols() const { return K_.cols(); }

  // Factors K - sigma M; false when it fails or has a negative pivot (an eigenvalue below sigma).
  bool factor(double sigma) {
    SpMat A = K_;
    for (int i = 0; i < A.rows(); ++i) A.coeffRef(i, i) -= sigma * mass_[i];
    if (!analysed_) {
      ldlt_.analyzePattern(A);
      analysed_ = true;
    }
    ldlt_.factorize(A);
    if (ldlt_.info() != Eigen::Success) return false;
    const Eigen::VectorXd& D = ldlt_.vectorD();
    for (int i = 0; i < D.size(); ++i)
      if (!(D[i] > 0.0)) return false;
    if (C_.cols() > 0) {
      W_ = ldlt_.solve(C_);
      G_.compute(C_.transpose() * W_);
    }
    return true;
  }
  void set_shift(double) {}  // the shift is factored in factor()
  void perform_op(const double* x_in, double* y_out) const {
    Eigen::Map<const Eigen::VectorXd> x(x_in, rows());
    Eigen::Map<Eigen::VectorXd> y(y_out, rows());
    tmp_ = ldlt_.solve(x);
    if (C_.cols() > 0) tmp_ -= W_ * G_.solve(C_.transpose() * tmp_);
    y = tmp_;
  }

 private:
  const SpMat& K_;
  const Eigen::VectorXd& mass_;
  const Eigen::MatrixXd& C_;
  Eigen::SimplicialLDLT<SpMat> ldlt_;
  bool analysed_ = false;
  Eigen::MatrixXd W_;
  Eigen::LDLT<Eigen::MatrixXd> G_;
  mutable Eigen::VectorXd tmp_;
};

class DiagonalProduct {
 public:
  using Scalar = double;
  explicit DiagonalProduct(const Eigen::VectorXd& d) : d_(d) {}
  Eigen::Index rows() const { return d_.size(); }
  Eigen::Index cols() const { return d_.size(); }
  void perform_op(const double* x_in, double* y_out) const {
    for (Eigen::Index i = 0; i < d_.size(); ++i) y_out[i] = d_[i] * x_in[i];
  }

 private:
  const Eigen::VectorXd& d_;
};

struct Spectrum {
  Eigen::VectorXd values;   // ascending
  Eigen::MatrixXd vectors;  // M-orthonormal columns
};

Spectrum lowest_eigenpairs(const SpMat& K, const Eigen::VectorXd& mass, const Eigen::MatrixXd& C,
                           int nev, double area) {
  const int k = static_cast<int>(K.rows());
  const int dim = k - static_cast<int>(C.cols());
  if (dim < 2) throw InvalidInput("stability", "fewer than two free directions to analyse");
  nev = std::min(nev, dim - 1);
  const int ncv = std::min(k, std::max(2 * nev + 1, nev + 30));
  ConstrainedShiftInvert op(K, mass, C);
  DiagonalProduct bop(mass);
  // Below every eigenvalue: the sphere's unstable mode under fixed pressure is -8 pi / A.
  double sigma = -50.0 / area;
  bool ok = false;
  for (int attempt = 0; attempt < 30 && !ok; ++attempt) {
    ok = op.factor(sigma);
    if (!ok) sigma *= 3.0;
  }
  if (!ok) throw NumericalFailure("stability: K - sigma M could not be factored below its spectrum");
  Spectra::SymGEigsShiftSolver<ConstrainedShiftInvert, DiagonalProduct, Spectra::GEigsMode::ShiftInvert>
      solver(op, bop, nev, ncv, sigma);
  solver.init();
  solver.compute(Spectra::SortRule::LargestMagn, 2000, 1e-10, Spectra::SortRule::SmallestAlge);
  if (solver.info() != Spectra::CompInfo::Successful)
    throw NumericalFailure("stability: the eigensolver did not converge");
  Spectrum s;
  const Eigen::VectorXd values = solver.eigenvalues();
  const Eigen::MatrixXd vectors = solver.eigenvectors();
  std::vector<int> order(values.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return values[a] < values[b]; });
  s.values.resize(values.size());
  s.vectors.resize(k, values.size());
  for (int i = 0; i < static_cast<int>(order.size()); ++i) {
    s.values[i] = values[order[i]];
    s.vectors.col(i) = vectors.col(order[i]);
  }
  return s;
}

// The dimension of the rigid motions the boundary allows, as normal fields on the unknowns.
int rigid_dimension(const Model& model, const Frame& f, const Topology& topo) {
  const Mesh& mesh = model.mesh;
  const int n = mesh.num_vertices();
  Vec3 centre = Vec3::Zero();
  for (int v = 0; v < n; ++v) centre += mesh.point(v);
  centre /= std::max(1, n);
  double r2 = 0.0;
  for (int v = 0; v < n; ++v) r2 += (mesh.point(v) - centre).squaredNorm();
  const double rrms = std::sqrt(r2 / std::max(1, n));
  if (!(rrms > 0.0)) return 0;
  // Generator j's velocity at p: translations e_j, rotations e_j x (p - centre) / rrms.
  const auto velocity = [&](int j, const Vec3& p) -> Vec3 {
    if (j < 3) return Vec3::Unit(j);
    return Vec3::Unit(j - 3).cross(p - centre) / rrms;
  };
  std::vector<char> has_faces(n, 0);
  for (int v = 0; v < n; ++v)
    has_faces[v] = topo.vertex_face_offsets[v + 1] > topo.vertex_face_offsets[v] ? 1 : 0;
  // Gram matrix of the violations: velocity at held vertices (pinned: all of it; sliding: its
  // part off the curve's tangent; contact: its part along the support normal).
  Eigen::Matrix<double, 6, 6> V = Eigen::Matrix<double, 6, 6>::Zero();
  int rows = 0;
  Eigen::Matrix<double, 3, 6> w;
  for (int v = 0; v < n; ++v) {
    if (!has_faces[v]) continue;
    const VertexConstraint& c = model.constraints[v];
    const Vec3 p = mesh.point(v);
    for (int j = 0; j < 6; ++j) w.col(j) = velocity(j, p);
    Eigen::Matrix3d P;
    if (c.kind == VertexKind::OnCurve && c.curve >= 0) {
      const Vec3 t = model.curves[c.curve].tangent_at(p);
      P = Eigen::Matrix3d::Identity() - t * t.transpose();
    } else if (c.kind == VertexKind::OnSurface && c.surface >= 0) {
      const Vec3 ns = model.surfaces[c.surface].normal_at(p);
      P = ns * ns.transpose();
    } else if (c.kind == VertexKind::Pinned || (f.unknown[v] < 0 && c.kind != VertexKind::Cable)) {
      P = Eigen::Matrix3d::Identity();
    } else {
      continue;
    }
    const Eigen::Matrix<double, 3, 6> pw = P * w;
    V += pw.transpose() * pw;
    ++rows;
  }
  Eigen::Matrix<double, 6, Eigen::Dynamic> admissible;
  if (rows == 0) {
    admissible = Eigen::Matrix<double, 6, 6>::Identity();
  } else {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(V / rows);
    std::vector<int> cols;
    // Mean squared violation below 1e-6 of a unit velocity: the boundary allows it.
    for (int j = 0; j < 6; ++j)
      if (es.eigenvalues()[j] < 1e-6) cols.push_back(j);
    admissible.resize(6, static_cast<int>(cols.size()));
    for (int i = 0; i < static_cast<int>(cols.size()); ++i) admissible.col(i) = es.eigenvectors().col(cols[i]);
  }
  if (admissible.cols() == 0) return 0;
  // Their normal fields, and the rank of their M-Gram matrix relative to the area.
  const int k = static_cast<int>(f.vertex.size());
  Eigen::MatrixXd U(k, admissible.cols());
  double area = 0.0;
  for (int i = 0; i < k; ++i) {
    const Vec3 p = mesh.point(f.vertex[i]);
    for (int j = 0; j < 6; ++j) w.col(j) = velocity(j, p);
    U.row(i) = (f.dir[i].transpose() * w) * admissible;
    area += f.mass[i];
  }
  Eigen::MatrixXd G = U.transpose() * Eigen::VectorXd::Map(f.mass.data(), k).asDiagonal() * U;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> gs(G);
  int r = 0;
  for (int j = 0; j < gs.eigenvalues().size(); ++j)
    if (gs.eigenvalues()[j] > 1e-3 * area) ++r;
  return r;
}

StabilityCount count(const Spectrum& s, int rigid, double area, const Frame& f, int num_vertices) {
  StabilityCount c;
  c.rigid = rigid;
  const int m = static_cast<int>(s.values.size());
  for (int i = 0; i < m; ++i) c.lowest.push_back(s.values[i]);
  // The rigid ones: the `rigid` eigenvalues nearest zero.
  std::vector<int> by_size(m);
  std::iota(by_size.begin(), by_size.end(), 0);
  std::sort(by_size.begin(), by_size.end(),
            [&](int a, int b) { return std::abs(s.values[a]) < std::abs(s.values[b]); });
  std::vector<char> is_rigid(m, 0);
  for (int i = 0; i < std::min(rigid, m); ++i) is_rigid[by_size[i]] = 1;
  c.nullity = std::min(rigid, m);
  int lowest = -1, nonrigid = 0, negative = 0;
  for (int i = 0; i < m; ++i) {
    if (is_rigid[i]) continue;
    ++nonrigid;
    if (lowest < 0) lowest = i;
    if (std::abs(s.values[i]) * area < kNullTolerance) {
      ++c.nullity;
    } else if (s.values[i] < 0.0) {
      ++c.index;
      ++negative;
    }
  }
  c.complete = !(nonrigid > 0 && negative == nonrigid);
  c.mode = Eigen::VectorXd::Zero(num_vertices);
  if (lowest >= 0) {
    c.lowest_nonrigid = s.values[lowest];
    const Eigen::VectorXd u = s.vectors.col(lowest);
    Eigen::Index at = 0;
    const double umax = u.cwiseAbs().maxCoeff(&at);
    const double scale = umax > 0.0 ? (u[at] > 0.0 ? 1.0 : -1.0) / umax : 0.0;
    for (int i = 0; i < static_cast<int>(f.vertex.size()); ++i) c.mode[f.vertex[i]] = scale * u[i];
  } else {
    c.lowest_nonrigid = std::numeric_limits<double>::quiet_NaN();
  }
  return c;
}

std::string describe(const char* name, const StabilityCount& c) {
  std::ostringstream os;
  os << name << ": index " << c.index << (c.complete ? "" : "+") << ", nullity " << c.nullity;
  if (!c.lowest.empty()) os << ", lowest " << c.lowest.front();
  return os.str();
}

}  // namespace

StabilityResult analyse_stability(const Model& model, const Control& control,
                                  const StabilityOptions& options) {
  check_model(model);
  if (model.is_cluster()) throw InvalidInput("stability", "is not available for bubble clusters");
  if (options.eigenvalues < 1) throw InvalidInput("stability", "needs at least one eigenvalue");
  const Mesh& mesh = model.mesh;
  const int n = mesh.num_vertices();
  const Topology topo = build_topology(mesh);
  const Frame f = build_frame(model, topo);
  const int k = static_cast<int>(f.vertex.size());
  if (k < 3) throw InvalidInput("stability", "the surface has fewer than three moving vertices");

  const Eigen::VectorXd& x = mesh.x;
  energy::Assembler assembler(model);
  Eigen::VectorXd ga(3 * n), gv(3 * n);
  const energy::EnergyValues values = assembler.evaluate(x, {nullptr, &gv, &ga, false});

  // The pressure on the free vertices only.
  double num = 0.0, den = 0.0;
  for (int i = 0; i < k; ++i) {
    if (!f.free[i]) continue;
    const int v = f.vertex[i];
    const double a = f.dir[i].dot(ga.segment<3>(3 * v)), q = f.dir[i].dot(gv.segment<3>(3 * v));
    num += a * q;
    den += q * q;
  }
  const bool minimal = control.kind == Control::Kind::T && control.value == 0.0;
  const double p = minimal || !(den > 0.0) ? 0.0 : num / den;

  // Cable tensions: grad A - p grad Vol + tau grad L = 0 along the cable vertices' directions.
  energy::TermSum sum(n);
  sum.add(std::make_unique<energy::AreaTerm>(mesh), 1.0);
  sum.add(std::make_unique<energy::VolumeTerm>(model), -p);
  Eigen::VectorXd glag = ga - p * gv;
  const int cables = static_cast<int>(model.cables.size());
  Eigen::MatrixXd Ccable = Eigen::MatrixXd::Zero(k, cables);
  for (int c = 0; c < cables; ++c) {
    auto term = std::make_unique<energy::CableLengthTerm>(model, c);
    Eigen::VectorXd gl = Eigen::VectorXd::Zero(3 * n);
    term->value_gradient(x, 1.0, &gl);
    double tn = 0.0, td = 0.0;
    for (int i = 0; i < k; ++i) {
      const int v = f.vertex[i];
      const double l = f.dir[i].dot(gl.segment<3>(3 * v));
      Ccable(i, c) = l;
      if (f.cable[i] != c) continue;
      tn += f.dir[i].dot(glag.segment<3>(3 * v)) * l;
      td += l * l;
    }
    const double tau = td > 0.0 ? -tn / td : 0.0;
    glag += tau * gl;
    sum.add(std::move(term), tau);
  }

  Eigen::VectorXd dirs = Eigen::VectorXd::Zero(3 * n);
  for (int i = 0; i < k; ++i) dirs.segment<3>(3 * f.vertex[i]) = f.dir[i];
  energy::ReducedHessian reduced(sum, f.unknown, k);
  SpMat K = reduced.assemble(sum, x, dirs, energy::HessianKind::Exact);
  // Contact vertices follow their support: x(s) = P(x0 + s d), which adds g . x'' (zero on a plane).
  double edge = 0.0;
  for (const Face& t : mesh.faces) edge += (mesh.point(t[1]) - mesh.point(t[0])).norm();
  edge /= std::max(1, mesh.num_faces());
  for (int i = 0; i < k; ++i) {
    if (f.surface[i] < 0) continue;
    const Surface& s = model.surfaces[f.surface[i]];
    if (s.kind() == Surface::Kind::Plane) continue;
    const Vec3 x0 = s.closest_point(mesh.point(f.vertex[i]));
    const double h = 1e-3 * edge;
    const Vec3 xpp =
        (s.closest_point(x0 + h * f.dir[i]) + s.closest_point(x0 - h * f.dir[i]) - 2.0 * x0) / (h * h);
    K.coeffRef(i, i) += glag.segment<3>(3 * f.vertex[i]).dot(xpp);
  }
  K = (0.5 * (K + SpMat(K.transpose()))).eval();

  const Eigen::VectorXd mass = Eigen::VectorXd::Map(f.mass.data(), k);
  double area = values.area;
  const int rigid = rigid_dimension(model, f, topo);

  StabilityResult result;
  result.pressure = p;
  result.unknowns = k;
  const Spectrum fp = lowest_eigenpairs(K, mass, Ccable, options.eigenvalues, area);
  result.fixed_pressure = count(fp, rigid, area, f, n);
  result.constraints = cables;
  if (!minimal) {
    Eigen::MatrixXd Cv(k, cables + 1);
    Cv.leftCols(cables) = Ccable;
    for (int i = 0; i < k; ++i) Cv(i, cables) = f.dir[i].dot(gv.segment<3>(3 * f.vertex[i]));
    const Spectrum fv = lowest_eigenpairs(K, mass, Cv, options.eigenvalues, area);
    result.fixed_volume = count(fv, rigid, area, f, n);
    result.constraints = cables + 1;
  }
  const bool by_volume = control.kind == Control::Kind::Volume && result.fixed_volume;
  const StabilityCount& judged = by_volume ? *result.fixed_volume : result.fixed_pressure;
  result.judged_under = by_volume ? "fixed_volume" : "fixed_pressure";
  result.stable = judged.index == 0;
  std::ostringstream os;
  os << (result.stable ? "stable" : "unstable") << " under " << (by_volume ? "fixed volume" : "fixed pressure")
     << " (" << describe("fixed pressure", result.fixed_pressure);
  if (result.fixed_volume) os << "; " << describe("fixed volume", *result.fixed_volume);
  os << ")";
  result.message = os.str();
  return result;
}

}  // namespace plateau::engine
