// What the film does to its supports, in physical units.
//
// The film's energy is T A (T the isotropic tension in N/m: the prestress of a membrane, 2 gamma
// for a two-sided soap film). The force it exerts on a boundary vertex v is -T dA/dx_v: the
// reaction per unit length T times the conormal, integrated over the vertex's share of the curve
// (the discrete form of T nu ds). Summed over a curve's vertices this is the resultant on that
// curve, and sum_v x_v x f_v its moment about the origin. A cable carries its share to its ends;
// its tension is tau T (tau the multiplier per unit tension of SolveResult::cables).
//
// On a support surface (a contact line) the film pulls along its conormal at the contact line and
// the enclosed gas pushes on the patch of the support inside the line: p T times the oriented
// area of the cone that closes the volume there (Model::loop_anchor; for a plane, the flat patch),
// which is how the volume functional closes the film (docs/METHOD.md section 3). It is taken by
// virtual work, p T d(Vol)/d(rigid motion of the support with its contact vertices and cone
// anchor), which tends to that area as h -> 0 and balances the pull exactly as the discrete
// equilibrium does (up to the CVT's tangential area gradient). For a
// hemisphere of radius R on a table the pull is 2 pi R T up and the gas load p pi R^2 T down,
// with p = 2 / R: their sum is zero.
//
// Units: lengths of the model are in `length` (metres or millimetres); forces come out in N,
// moments in N m, pressures in Pa (p T / length scale). Without units T = 1 and lengths are the
// model's own.
#pragma once
#include "plateau/engine/model.hpp"

#include <optional>
#include <string>
#include <vector>

namespace plateau::engine {

struct Units {
  enum class Length { Metre, Millimetre };
  Length length = Length::Metre;
  double tension = 1.0;  ///< T in N/m
  /// Metres per model length unit.
  double metres() const { return length == Length::Millimetre ? 1e-3 : 1.0; }
};

/// A force and its moment about the origin (N, N m).
struct Wrench {
  Vec3 force = Vec3::Zero();
  Vec3 moment = Vec3::Zero();
};

struct SupportForce {
  Wrench pull;      ///< the film's pull along the contact line
  Wrench pressure;  ///< the gas on the support's patch inside the contact line
  Wrench total;     ///< their sum
  double normal = 0.0;      ///< total . the support's normal (N)
  double tangential = 0.0;  ///< |the rest of the total| (N)
};

struct ForcesResult {
  std::vector<Wrench> curves;          ///< per model curve (Model::curves order)
  std::vector<SupportForce> surfaces;  ///< per model surface (Model::surfaces order)
  std::vector<Wrench> cables;          ///< per model cable
  std::vector<double> cable_tensions;  ///< per cable, N
  double pressure_pa = 0.0;            ///< p T / (metres per unit)
  double tension = 1.0;                ///< T used (N/m)
  double metres_per_unit = 1.0;
  bool physical = false;               ///< units were given
};

/// Measures the film's forces on `model`'s supports. `pressure` is p = 2H per unit tension (one
/// body); `body_pressures` per body of a cluster (model.bodies order); `cable_tensions` tau per
/// cable, per unit tension.
ForcesResult measure_forces(const Model& model, double pressure,
                            const std::vector<double>& body_pressures,
                            const std::vector<double>& cable_tensions,
                            const std::optional<Units>& units);

}  // namespace plateau::engine
