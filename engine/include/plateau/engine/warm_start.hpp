// Continuing from a solved state after the user changes the boundary curves (warm start).
#pragma once
#include "plateau/engine/model.hpp"

#include <vector>

namespace plateau::engine {

/// Returns the model with its boundary curves replaced by `curves` (same count and order as
/// model.curves): every boundary vertex keeps its arc-length parameter on its curve and moves to
/// the same parameter on the new curve, and interior vertices follow by the displacement of the
/// nearest boundary vertices blended with inverse-distance weights (so a moved, rotated or
/// resized ring drags the film along instead of tearing triangles at the rim). Throws
/// InvalidInput("/boundaries", ...) when the number of curves differs.
Model with_boundaries(const Model& model, const std::vector<Curve>& curves);

}  // namespace plateau::engine
