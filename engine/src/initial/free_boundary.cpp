#include "initial/builders.hpp"

#include "plateau/engine/errors.hpp"

namespace plateau::engine::detail {

Model build_surface_film(const Problem&) {
  throw InvalidInput("/boundaries", "on_surface boundaries are not built yet");
}

Model build_cable_film(const Problem&) {
  throw InvalidInput("/boundaries", "cables are not built yet");
}

}  // namespace plateau::engine::detail
