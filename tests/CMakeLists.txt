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
  engine/stability_test.cpp
  engine/forces_test.cpp
  engine/sweep_test.cpp
  engine/robust_start_test.cpp
  engine/optim_lbfgs_test.cpp
  engine/optim_preconditioner_test.cpp
  engine/solver_test.cpp
  engine/solver_stages_test.cpp
  engine/solver_free_test.cpp
  engine/solver_contact_test.cpp
  engine/solver_cluster_test.cpp
  engine/io_test.cpp
  engine/quality_test.cpp
  engine/remesh_bridge_test.cpp
  engine/process_test.cpp
  engine/initial_test.cpp
  engine/initial_free_test.cpp
  engine/initial_cluster_test.cpp
  engine/solver_shrink_test.cpp
  protocol/problem_json_test.cpp
  protocol/stability_json_test.cpp
  protocol/messages_test.cpp
  protocol/frame_test.cpp
  protocol/schema_test.cpp
  protocol/free_boundary_json_test.cpp
  protocol/boundary_overlap_test.cpp
  protocol/fuzz_regression_test.cpp
  server/cli_solve_test.cpp
  server/server_harness.cpp
  server/jobs_test.cpp
  server/http_test.cpp
  server/session_test.cpp
  server/session_live_edit_test.cpp
  server/session_phase_test.cpp
  server/solve_entry_test.cpp
  server/scheduling_test.cpp
  server/ws_path_test.cpp
  server/process_test.cpp
  server/free_boundary_e2e_test.cpp
  abuse/abuse_test.cpp
  abuse/origin_policy_test.cpp
  abuse/http_front_test.cpp
  server/no_film_test.cpp
  server/storage_fault_test.cpp
  server/store_integrity_test.cpp
  server/job_store_test.cpp
)
target_include_directories(plateau_tests PRIVATE . ../engine/src)
target_link_libraries(plateau_tests PRIVATE plateau::server plateau::protocol plateau::engine
  doctest::doctest OpenMP::OpenMP_CXX OpenMeshCore plateau_warnings)
# The server tests capture the server's spdlog lines (httplib comes with plateau::server).
target_link_libraries(plateau_tests PRIVATE spdlog::spdlog)
# The job store test writes an older SQLite schema itself.
find_package(SQLite3 REQUIRED)
target_link_libraries(plateau_tests PRIVATE SQLite::SQLite3)
target_compile_definitions(plateau_tests PRIVATE
  PLATEAU_BINARY="$<TARGET_FILE:plateau>"
  PLATEAU_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PLATEAU_FIXTURE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/fixtures")
add_dependencies(plateau_tests plateau)
# Each TEST_CASE becomes its own ctest test so `ctest -j` spreads them over the cores.
# One OpenMP thread per test process: ctest -j2 already runs two at once on two cores, and two
# spinning 2-thread teams per core made a 1.5 s solve take 70 s.
doctest_discover_tests(plateau_tests PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=1")

# Node runs the web client's tests and the presets' quality check below.
find_program(PLATEAU_NODE node REQUIRED)

# Mesh quality of every example and every web preset (docs/METHOD.md section "Angle floor"):
# each solved as `plateau solve` does, with the smallest angle at least 35 deg, at most 2 % of
# triangles with a smallest angle below 40 deg, the run and its polish converged, at the end of
# every step of a process or sweep. The same program prints the bench's per-example table.
add_executable(plateau_film_quality tools/film_quality.cpp)
target_compile_definitions(plateau_film_quality PRIVATE PLATEAU_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(plateau_film_quality PRIVATE plateau::protocol plateau::engine plateau_warnings)
# Clusters are not held to the floor yet: their sheets and borders have no density control and
# their polish is the border phase. Remove a name once its cluster meets the floor.
set(PLATEAU_QUALITY_CLUSTERS cluster_on_table double_bubble double_bubble_unequal triple_bubble)
# Single films still below the floor (docs/METHOD.md section 11 says why); each is solved and
# its row printed by plateau_bench_examples. cable_frame: the cable of length 1.2 on a unit
# chord meets the frame at 90 - 58.8 = 31.2 deg, an angle of the input no triangle there can
# exceed, and the triangles in that wedge reach 31-35 deg. moebius_process: the last step cuts
# the band's bridge and leaves 10 deg triangles at the cut's pinned vertices.
set(PLATEAU_QUALITY_BELOW cable_frame moebius_process)
file(GLOB PLATEAU_EXAMPLE_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/examples/*.json)
foreach(file ${PLATEAU_EXAMPLE_FILES})
  get_filename_component(name ${file} NAME_WE)
  if(NOT name IN_LIST PLATEAU_QUALITY_CLUSTERS AND NOT name IN_LIST PLATEAU_QUALITY_BELOW)
    add_test(NAME example_quality_${name} COMMAND plateau_film_quality --check ${file})
    set_tests_properties(example_quality_${name} PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=1"
                                                            TIMEOUT 180)
  endif()
endforeach()
# The web presets: problemJson of each preset (web/src), written as files and solved the same way.
add_test(NAME web_presets_quality
  COMMAND ${PLATEAU_NODE} ${PROJECT_SOURCE_DIR}/tests/web/presets_quality_test.mjs
          $<TARGET_FILE:plateau_film_quality> ${CMAKE_CURRENT_BINARY_DIR}/presets
          --skip square_cable,moebius)
set_tests_properties(web_presets_quality PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=1" TIMEOUT 600)

# Real-browser test of the web client: Debian chromium driven by npm playwright-core
# (web/node_modules, installed by docker/install-deps.sh) against `plateau serve` on free ports.
add_test(NAME web_client
  COMMAND ${PLATEAU_NODE} ${PROJECT_SOURCE_DIR}/tests/web/client_test.mjs $<TARGET_FILE:plateau>
          --out ${CMAKE_CURRENT_BINARY_DIR}/web)
set_tests_properties(web_client PROPERTIES TIMEOUT 300)
# The client's pure modules under Node: generated meshes, messages against the schema.
add_test(NAME web_client_modules COMMAND ${PLATEAU_NODE} ${PROJECT_SOURCE_DIR}/tests/web/client_modules_test.mjs)
# The OpenAPI document of a real `plateau serve`: npm @apidevtools/swagger-parser validates it,
# and every example in it validates under ajv's 2020-12 build (both pinned in web/).
add_test(NAME openapi_document
  COMMAND ${PLATEAU_NODE} ${PROJECT_SOURCE_DIR}/tests/web/openapi_test.mjs $<TARGET_FILE:plateau>)
set_tests_properties(openapi_document PROPERTIES TIMEOUT 60)
# The Python package clients/python (plateau_client): installed offline into a venv made by
# Debian's python3 (--system-site-packages: python3-websockets, -numpy, -pytest), then its pytest
# suite runs against real `plateau serve` processes; fewer passed tests than given fails.
set(PLATEAU_PY_VENV ${CMAKE_CURRENT_BINARY_DIR}/python-venv)
set(PLATEAU_PY_DRIVER ${PROJECT_SOURCE_DIR}/clients/python/tests/ctest_venv.sh)
add_test(NAME python_client_venv COMMAND bash ${PLATEAU_PY_DRIVER} setup ${PLATEAU_PY_VENV})
set_tests_properties(python_client_venv PROPERTIES FIXTURES_SETUP plateau_python_venv TIMEOUT 180)
add_test(NAME python_client
  COMMAND bash ${PLATEAU_PY_DRIVER} run ${PLATEAU_PY_VENV} 15 $<TARGET_FILE:plateau>
          test_glb.py test_jobs.py test_session.py)
# The parametric study (examples/parametric_study.py): 20 jobs on a two-worker server.
add_test(NAME python_parametric_study
  COMMAND bash ${PLATEAU_PY_DRIVER} run ${PLATEAU_PY_VENV} 1 $<TARGET_FILE:plateau>
          test_parametric_study.py)
set_tests_properties(python_client python_parametric_study PROPERTIES
  FIXTURES_REQUIRED plateau_python_venv TIMEOUT 240)

# Deployment (tests/deploy): PostgreSQL (Debian postgresql, run as the postgres user when CI is
# root), two `plateau serve` replicas sharing it, HAProxy with docker/haproxy.cfg; 40 jobs, a
# SIGTERM drain with a session, a kill -9 with jobs running. Debian's python3 for its
# python3-websockets; all installed by docker/install-deps.sh.
find_program(PLATEAU_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
add_test(NAME deploy_replicas
  COMMAND ${PLATEAU_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/deploy/replicas_test.py
          $<TARGET_FILE:plateau> ${PROJECT_SOURCE_DIR})
set_tests_properties(deploy_replicas PROPERTIES TIMEOUT 240 RUN_SERIAL TRUE)
# The Kubernetes manifests of docker/k8s/ against npm kubernetes-models' API schemas, with an
# unknown-key check and negative cases (tests/deploy/k8s-check, npm ci by install-deps.sh).
add_test(NAME deploy_k8s_manifests
  COMMAND ${PLATEAU_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/deploy/k8s-check/check.mjs
          ${PROJECT_SOURCE_DIR}/docker/k8s)
set_tests_properties(deploy_k8s_manifests PROPERTIES TIMEOUT 60)

# Fuzzers (tests/fuzz): libFuzzer harnesses built with Debian's clang-14 and its runtime
# (libclang-rt-14-dev), both installed by docker/install-deps.sh. REQUIRED: without them the
# configure fails, so the test command can never pass with the fuzzers silently left out.
find_program(PLATEAU_FUZZ_CXX clang++-14 REQUIRED)
execute_process(COMMAND ${PLATEAU_FUZZ_CXX} -print-runtime-dir OUTPUT_VARIABLE PLATEAU_FUZZ_RT
                OUTPUT_STRIP_TRAILING_WHITESPACE)
foreach(lib fuzzer asan ubsan_standalone)
  if(NOT EXISTS "${PLATEAU_FUZZ_RT}/libclang_rt.${lib}-x86_64.a")
    message(FATAL_ERROR "libclang_rt.${lib}-x86_64.a is missing in '${PLATEAU_FUZZ_RT}': the "
                        "fuzzers need libclang-rt-14-dev (bash docker/install-deps.sh)")
  endif()
endforeach()
set(PLATEAU_FUZZ_BUILD ${CMAKE_CURRENT_BINARY_DIR}/fuzz-build)
set(PLATEAU_FUZZ_SECONDS 30)
add_test(NAME fuzz_build
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run_fuzz.sh build ${PROJECT_SOURCE_DIR}
          ${PLATEAU_FUZZ_BUILD} ${PLATEAU_FUZZ_CXX} ${CMAKE_CXX_COMPILER_LAUNCHER})
set_tests_properties(fuzz_build PROPERTIES FIXTURES_SETUP plateau_fuzzers TIMEOUT 1800)
foreach(name problem client_message mesh_obj mesh_off mesh_ply frame_decode)
  add_test(NAME fuzz_${name}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/run_fuzz.sh run ${PLATEAU_FUZZ_BUILD} ${name}
            ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/${name} ${PLATEAU_FUZZ_SECONDS})
  set_tests_properties(fuzz_${name} PROPERTIES FIXTURES_REQUIRED plateau_fuzzers TIMEOUT 300)
endforeach()
