add_library(plateau_protocol
  src/problem_json.cpp
  src/report_json.cpp
)
add_library(plateau::protocol ALIAS plateau_protocol)
target_include_directories(plateau_protocol PUBLIC include PRIVATE src)
target_link_libraries(plateau_protocol
  PUBLIC plateau::engine nlohmann_json::nlohmann_json
  PRIVATE plateau_warnings)
