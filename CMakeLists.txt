cmake_minimum_required(VERSION 3.25)
project(plateau VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)            # websocketpp 0.8 does not compile as C++20
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(PLATEAU_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(PLATEAU_BUILD_TESTS "Build the doctest test executable" ON)
option(PLATEAU_BUILD_BENCH "Build the benchmarks in bench/" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenMesh REQUIRED)          # no version file: never ask for a version
find_package(nlohmann_json 3.11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
# Spectra (libspectra-dev) installs its config under /usr/share/spectra/cmake
find_package(Spectra 1.0 REQUIRED PATHS /usr/share/spectra/cmake)

# Warnings for our own targets only (third-party headers are included as SYSTEM).
add_library(plateau_warnings INTERFACE)
target_compile_options(plateau_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wno-maybe-uninitialized)

if(PLATEAU_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(engine)
add_subdirectory(protocol)
add_subdirectory(server)

if(PLATEAU_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PLATEAU_BUILD_BENCH)
  add_subdirectory(bench)
endif()
