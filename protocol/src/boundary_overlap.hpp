// Refusal of closed boundary curves that touch, cross or coincide (boundary_overlap.cpp).
#pragma once
#include "plateau/engine/curve.hpp"

#include <string>
#include <vector>

namespace plateau::protocol::detail {

/// Throws ProblemError at `ptr`/items[j] for the first closed curve j that comes closer than
/// 1e-4 of the shorter curve's length to an earlier closed curve i (the message names
/// `ptr`/items[i]). `items[k]` is the document index of curves[k]. Open polylines are skipped,
/// and so are documents with more than 16 closed curves (refused for their count elsewhere).
void check_curves_apart(const std::vector<engine::Curve>& curves, const std::vector<int>& items,
                        const std::string& ptr);

}  // namespace plateau::protocol::detail
