// Assembly of the CVT-CMC energies over a mesh's flat arrays (docs/METHOD.md sections 1-3).
#pragma once
#include "plateau/engine/model.hpp"

#include <Eigen/Core>

#include <vector>

namespace plateau::engine::energy {

/// Values of the assembled functionals at one configuration.
struct EnergyValues {
  double ecvt = 0.0;    ///< F_ECVT = N * sum_T E_T
  double volume = 0.0;  ///< Vol (open surfaces closed by cones to each loop's anchor); F_Vol = 3 Vol
  double area = 0.0;
};

/// Which gradients to compute (each is 3N, flat like the positions).
struct EnergyGradients {
  Eigen::VectorXd* ecvt = nullptr;
  Eigen::VectorXd* volume = nullptr;  ///< dVol/dx (not F_Vol: multiply by 3)
  Eigen::VectorXd* area = nullptr;
  bool ecvt_value = true;  ///< false: skip F_ECVT entirely (volume-only evaluations)
};

/// Evaluates F_ECVT, Vol and area with gradients on a fixed connectivity. Construct after every
/// remeshing step; evaluate() allocates nothing and runs the per-triangle loop on all cores.
class Assembler {
 public:
  explicit Assembler(const Model& model);

  EnergyValues evaluate(const Eigen::VectorXd& x, const EnergyGradients& grads);
  int num_vertices() const { return n_; }

 private:
  int n_ = 0;
  std::vector<Face> faces_;
  std::vector<int> vf_offsets_;               // vertex -> (face, corner) CSR
  std::vector<std::array<int, 2>> vf_list_;
  std::vector<BoundaryHalfedge> boundary_;    // cone faces (anchor, to, from) close open loops
  std::vector<Vec3> anchors_;                 // per boundary loop
  std::vector<double> face_buf_;              // per face: 27 gradient values
};

}  // namespace plateau::engine::energy
