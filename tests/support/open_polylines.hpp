// Open polylines (issue 7) come with the engine's curve work, written in parallel with the
// protocol: until it lands, Curve::polyline(points, false) throws "not supported yet" and the
// problem parser reports that at the polyline's "closed". Tests of documents with open
// polylines check that error instead of the full parse while the engine lacks them; once the
// engine has them, the same tests run in full. Remove this header when it has.
#pragma once
#include "plateau/engine/curve.hpp"
#include "plateau/engine/errors.hpp"

#include <nlohmann/json.hpp>

#include <string>

namespace plateau::test {

inline bool engine_has_open_polylines() {
  try {
    engine::Curve::polyline({engine::Vec3(0, 0, 0), engine::Vec3(1, 0, 0)}, false);
    return true;
  } catch (const engine::InvalidInput&) {
    return false;
  }
}

/// The index in doc["boundaries"] of the first polyline with "closed": false, or -1.
inline int first_open_polyline(const nlohmann::json& doc) {
  if (!doc.is_object() || !doc.contains("boundaries") || !doc["boundaries"].is_array()) return -1;
  const nlohmann::json& b = doc["boundaries"];
  for (std::size_t i = 0; i < b.size(); ++i) {
    if (b[i].is_object() && b[i].value("type", "") == "polyline" && b[i].contains("closed") &&
        b[i]["closed"] == false) {
      return static_cast<int>(i);
    }
  }
  return -1;
}

}  // namespace plateau::test
