# Benchmarks: Release builds that print tables (never timed asserts in tests).
add_executable(plateau_bench_engine engine_bench.cpp)
target_include_directories(plateau_bench_engine PRIVATE ../engine/src ../tests)
target_link_libraries(plateau_bench_engine PRIVATE plateau::engine OpenMP::OpenMP_CXX plateau_warnings)
