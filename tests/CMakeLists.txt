find_package(doctest REQUIRED)
include(doctest)

add_executable(plateau_tests
  main.cpp
  support/test_meshes.cpp
  support/solver_cases.cpp
  support/temp_dir.cpp
  support/moebius.cpp
  support/term_checks.cpp
  engine/mesh_test.cpp
  engine/curve_test.cpp
  engine/energy_ecvt_test.cpp
  engine/energy_objective_test.cpp
  engine/energy_term_ecvt_test.cpp
  engine/energy_term_area_test.cpp
  engine/energy_term_volume_test.cpp
  engine/energy_term_body_volume_test.cpp
  engine/energy_term_boundary_spacing_test.cpp
  engine/energy_term_cable_length_test.cpp
  engine/energy_term_sum_test.cpp
  engine/remesh_flips_test.cpp
  engine/remesh_surgery_test.cpp
  engine/remesh_density_test.cpp
  engine/polish_test.cpp
  engine/polish_newton_test.cpp
  engine/robust_start_test.cpp
  engine/optim_lbfgs_test.cpp
  engine/solver_test.cpp
  engine/solver_stages_test.cpp
  engine/solver_free_test.cpp
  engine/solver_cluster_test.cpp
  engine/io_test.cpp
  engine/quality_test.cpp
  engine/remesh_bridge_test.cpp
  engine/process_test.cpp
  engine/initial_test.cpp
  engine/initial_free_test.cpp
  engine/initial_cluster_test.cpp
  protocol/problem_json_test.cpp
  protocol/messages_test.cpp
  protocol/frame_test.cpp
  protocol/schema_test.cpp
  protocol/issue7_json_test.cpp
  server/cli_solve_test.cpp
  server/server_harness.cpp
  server/jobs_test.cpp
  server/http_test.cpp
  server/session_test.cpp
  server/process_test.cpp
  server/issue7_e2e_test.cpp
)
target_include_directories(plateau_tests PRIVATE . ../engine/src)
target_link_libraries(plateau_tests PRIVATE plateau::server plateau::protocol plateau::engine
  doctest::doctest OpenMP::OpenMP_CXX OpenMeshCore plateau_warnings)
# The server tests capture the server's spdlog lines (httplib comes with plateau::server).
target_link_libraries(plateau_tests PRIVATE spdlog::spdlog)
target_compile_definitions(plateau_tests PRIVATE
  PLATEAU_BINARY="$<TARGET_FILE:plateau>"
  PLATEAU_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PLATEAU_FIXTURE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/fixtures")
add_dependencies(plateau_tests plateau)
# Each TEST_CASE becomes its own ctest test so `ctest -j` spreads them over the cores.
# One OpenMP thread per test process: ctest -j2 already runs two at once on two cores, and two
# spinning 2-thread teams per core made a 1.5 s solve take 70 s.
doctest_discover_tests(plateau_tests PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=1")

# Real-browser test of the web client (issue 6): Debian chromium driven by npm playwright-core
# (web/node_modules, installed by docker/install-deps.sh) against `plateau serve` on free ports.
find_program(PLATEAU_NODE node REQUIRED)
add_test(NAME web_client
  COMMAND ${PLATEAU_NODE} ${PROJECT_SOURCE_DIR}/tests/web/client_test.mjs $<TARGET_FILE:plateau>
          --out ${CMAKE_CURRENT_BINARY_DIR}/web)
set_tests_properties(web_client PROPERTIES TIMEOUT 300)
# The client's pure modules under Node: generated meshes, messages against the schema.
add_test(NAME web_client_modules COMMAND ${PLATEAU_NODE} ${PROJECT_SOURCE_DIR}/tests/web/client_modules_test.mjs)
