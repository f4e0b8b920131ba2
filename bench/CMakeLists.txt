# Benchmarks: Release builds that print tables (never timed asserts in tests).
# The benchmarks pose the tests' problems (tests/support/solver_cases: set-ups and analytic answers).
add_executable(plateau_bench_engine engine_bench.cpp ../tests/support/solver_cases.cpp)
target_include_directories(plateau_bench_engine PRIVATE ../engine/src ../tests)
target_link_libraries(plateau_bench_engine PRIVATE plateau::engine OpenMP::OpenMP_CXX plateau_warnings)

# Frame encoding: bytes and encode time per frame, Draco against plain .glb.
add_executable(plateau_bench_frame frame_bench.cpp ../tests/support/solver_cases.cpp)
target_include_directories(plateau_bench_frame PRIVATE ../tests)
target_link_libraries(plateau_bench_frame PRIVATE plateau::protocol plateau::engine plateau_warnings)

# Live sessions (frames/s, frame latency) and batch jobs per minute against an in-process server
# on ephemeral ports.
add_executable(plateau_bench_server server_bench.cpp)
target_link_libraries(plateau_bench_server PRIVATE plateau::server spdlog::spdlog plateau_warnings)

# Sessions: time from a warm-started set_boundaries (one ring of the catenoid moved) to done, with
# a real WebSocket client against an in-process server on ephemeral ports.
add_executable(plateau_bench_session session_bench.cpp)
target_compile_definitions(plateau_bench_session PRIVATE PLATEAU_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(plateau_bench_session PRIVATE plateau::server spdlog::spdlog plateau_warnings)

# Plateau against Surface Evolver side by side: markdown table, CSV and PNG plots.
# The PNG writer needs zlib (zlib1g-dev, which libcpp-httplib-dev already pulls in).
find_package(ZLIB REQUIRED)
add_executable(plateau_bench_compare compare_bench.cpp ../tests/support/solver_cases.cpp
                                     ../tests/support/test_meshes.cpp)
target_include_directories(plateau_bench_compare PRIVATE ../engine/src ../tests)
target_link_libraries(plateau_bench_compare PRIVATE plateau::engine OpenMP::OpenMP_CXX ZLIB::ZLIB
                                                    plateau_warnings)

# Microbenchmarks at 1k, 10k, 100k vertices with scaling exponents.
add_executable(plateau_bench_micro micro_bench.cpp ../tests/support/solver_cases.cpp)
target_include_directories(plateau_bench_micro PRIVATE ../engine/src ../tests)
target_link_libraries(plateau_bench_micro PRIVATE plateau::protocol plateau::engine
                                                  OpenMP::OpenMP_CXX plateau_warnings)

# The polish on the bench cases, Newton against L-BFGS on the same solved state.
add_executable(plateau_bench_polish polish_bench.cpp ../tests/support/solver_cases.cpp
                                    ../tests/support/test_meshes.cpp)
target_include_directories(plateau_bench_polish PRIVATE ../engine/src ../tests)
target_link_libraries(plateau_bench_polish PRIVATE plateau::engine OpenMP::OpenMP_CXX plateau_warnings)

# The per-example table (example, vertices, smallest angle, share below 40 deg, polish, stop,
# seconds): the tests' mesh-quality tool (tests/tools/film_quality.cpp) without --check.
#   build/bench/plateau_bench_examples [examples/*.json]   (OMP_NUM_THREADS as for any bench)
add_executable(plateau_bench_examples ../tests/tools/film_quality.cpp)
target_compile_definitions(plateau_bench_examples PRIVATE PLATEAU_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(plateau_bench_examples PRIVATE plateau::protocol plateau::engine plateau_warnings)
