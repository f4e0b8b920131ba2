# Benchmarks: Release builds that print tables (never timed asserts in tests).
add_executable(plateau_bench_engine engine_bench.cpp)
target_include_directories(plateau_bench_engine PRIVATE ../engine/src ../tests)
target_link_libraries(plateau_bench_engine PRIVATE plateau::engine OpenMP::OpenMP_CXX plateau_warnings)

# Frame encoding: bytes and encode time per frame, Draco against plain .glb (issue 4).
add_executable(plateau_bench_frame frame_bench.cpp)
target_link_libraries(plateau_bench_frame PRIVATE plateau::protocol plateau::engine plateau_warnings)
