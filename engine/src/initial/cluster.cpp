#include "initial/builders.hpp"

#include "plateau/engine/errors.hpp"

namespace plateau::engine::detail {

Model build_cluster(const Problem&) { throw InvalidInput("/bodies", "clusters are not built yet"); }

}  // namespace plateau::engine::detail
