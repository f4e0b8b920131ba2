#include "remesh/bridge.hpp"

namespace plateau::engine::remesh {

// Placeholder until the bridge cut lands (issue 7, item 4): finds nothing.
BridgeReport cut_thin_bridges(Model&, double, const BridgeOptions&) { return {}; }

}  // namespace plateau::engine::remesh
