// The protocol's JSON Schemas (protocol/schema/*.schema.json), compiled into the server.
#pragma once
#include <string>
#include <utility>
#include <vector>

namespace plateau::server {

/// (file name, JSON text) of every schema, sorted by name.
const std::vector<std::pair<std::string, std::string>>& embedded_schemas();

}  // namespace plateau::server
