# The libFuzzer harnesses: a project of its own, configured with clang++-14 by run_fuzz.sh (from
# ctest) into BUILD/tests/fuzz-build. Only the sources the parsers need are compiled, with
# -fsanitize=fuzzer,address,undefined (the engine's solver, remeshing and the server are not).
cmake_minimum_required(VERSION 3.25)
project(plateau_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
# -O1 with line tables only: the usual fuzzing build (fast enough to run, quick to compile,
# symbolised stacks); no CMAKE_BUILD_TYPE flags on top.
set(CMAKE_CXX_FLAGS "${CMAKE_CXX_FLAGS} -O1 -gline-tables-only")
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzzers need clang (libFuzzer); got ${CMAKE_CXX_COMPILER_ID}")
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(draco REQUIRED)
find_package(TinyGLTF REQUIRED)  # frame.cpp: the encoder messages.cpp reaches (export replies)

get_filename_component(ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
set(SAN -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)

# Everything the parsers reach, instrumented for coverage and the sanitizers (no main).
add_library(fuzz_targets STATIC
  ${ROOT}/engine/src/mesh.cpp
  ${ROOT}/engine/src/curve.cpp
  ${ROOT}/engine/src/surface.cpp
  ${ROOT}/engine/src/io.cpp
  ${ROOT}/engine/src/quality.cpp
  ${ROOT}/protocol/src/json_read.cpp
  ${ROOT}/protocol/src/boundary_overlap.cpp
  ${ROOT}/protocol/src/problem_json.cpp
  ${ROOT}/protocol/src/messages.cpp
  ${ROOT}/protocol/src/frame.cpp
  ${ROOT}/protocol/src/frame_decode.cpp
)
target_include_directories(fuzz_targets PUBLIC ${ROOT}/engine/include ${ROOT}/protocol/include
                           PRIVATE ${ROOT}/engine/src ${ROOT}/protocol/src)
target_compile_options(fuzz_targets PUBLIC ${SAN} PRIVATE -fsanitize=fuzzer-no-link)
target_link_libraries(fuzz_targets PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json draco::draco
                      TinyGLTF::TinyGLTF)
target_link_options(fuzz_targets PUBLIC ${SAN})

function(plateau_fuzzer name source)
  add_executable(fuzz_${name} ${source})
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${name} PRIVATE fuzz_targets)
  target_compile_definitions(fuzz_${name} PRIVATE ${ARGN})
endfunction()

plateau_fuzzer(problem fuzz_problem.cpp)
plateau_fuzzer(client_message fuzz_client_message.cpp)
plateau_fuzzer(mesh_obj fuzz_mesh.cpp PLATEAU_FUZZ_FORMAT=Obj)
plateau_fuzzer(mesh_off fuzz_mesh.cpp PLATEAU_FUZZ_FORMAT=Off)
plateau_fuzzer(mesh_ply fuzz_mesh.cpp PLATEAU_FUZZ_FORMAT=Ply)
plateau_fuzzer(frame_decode fuzz_frame_decode.cpp)
