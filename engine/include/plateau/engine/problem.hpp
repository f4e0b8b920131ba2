// A form-finding problem as the engine receives it (the protocol parses JSON into this).
#pragma once
#include "plateau/engine/curve.hpp"
#include "plateau/engine/mesh.hpp"

#include <cstdint>
#include <vector>

namespace plateau::engine {

struct InitialSpec {
  enum class Kind { Auto, Disk, Tube, Sphere, Mesh };
  Kind kind = Kind::Auto;
  Vec3 center = Vec3::Zero();  ///< Sphere
  double radius = 0.0;         ///< Sphere; 0 = choose from the control (volume) or 1
  Mesh mesh;                   ///< Mesh: already read and validated (io.hpp)
};

/// Shape control. Sign convention (documented in the README): positive t, pressure or volume
/// inflate along the surface normal (a sphere's outward normal; a disk spanning a circle
/// bulges toward the circle's normal).
struct Control {
  enum class Kind { T, TAuto, Pressure, Volume };
  Kind kind = Kind::T;
  double value = 0.0;  ///< t, p = 2H (Laplace pressure per unit tension), or the target volume
};

enum class BoundaryMode { Slide, Pin };
enum class EnergyForm { Ecvt, SqrtEcvt };  ///< F_ECVT - t F_Vol, or sqrt(F_ECVT) - t F_Vol
enum class Sampling { Poisson, Random };

struct Problem {
  std::vector<Curve> boundaries;
  InitialSpec initial;
  /// Vertex count of a generated initial mesh. Unless edge_length is set, the solver holds the
  /// count it starts with (about this for a generated mesh) as the area changes (solver.hpp).
  int vertices = 1000;
  /// > 0: the target edge length (model units) the solver keeps between L-BFGS rounds, adding or
  /// removing vertices as the area grows or shrinks (remesh/density.hpp); 0: hold the count.
  double edge_length = 0.0;
  /// Run the accuracy polish (polish.hpp) after convergence: on for batch work; interactive
  /// sessions turn it off.
  bool polish = true;
  Control control;
  BoundaryMode boundary_mode = BoundaryMode::Slide;
  EnergyForm energy = EnergyForm::Ecvt;
  Sampling sampling = Sampling::Poisson;
  int max_iterations = 20000;        ///< total L-BFGS iterations over all rounds
  double time_limit_seconds = 0.0;   ///< wall-clock limit; 0 = none
  double tolerance = 1e-7;           ///< on the scaled projected gradient (solver.hpp)
  std::uint64_t seed = 1;
};

}  // namespace plateau::engine
