find_package(draco REQUIRED)      # draco::draco; its headers include Eigen
find_package(TinyGLTF REQUIRED)   # prebuilt: never define TINYGLTF_IMPLEMENTATION

add_library(plateau_protocol
  src/json_read.cpp
  src/problem_json.cpp
  src/boundary_overlap.cpp
  src/report_json.cpp
  src/messages.cpp
  src/job_json.cpp
  src/frame.cpp
  src/frame_decode.cpp
)
add_library(plateau::protocol ALIAS plateau_protocol)
target_include_directories(plateau_protocol PUBLIC include PRIVATE src)
target_link_libraries(plateau_protocol
  PUBLIC plateau::engine nlohmann_json::nlohmann_json
  PRIVATE draco::draco TinyGLTF::TinyGLTF Eigen3::Eigen plateau_warnings)
