find_package(PkgConfig REQUIRED)
# The Debian .so is built with OpenSSL/zlib/brotli macros: its pkg-config flags must be used by
# every translation unit that includes httplib.h (ours and the tests' clients).
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(websocketpp REQUIRED)
find_path(ASIO_INCLUDE_DIR asio.hpp REQUIRED)
find_package(SQLite3 REQUIRED)
# libpq (Debian libpq-dev) for the PostgreSQL job store that replicas share (--store).
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)
find_package(Threads REQUIRED)
include(GNUInstallDirs)

# The protocol's schemas compiled in (GET /api/v1/schemas/..., components of openapi.json),
# regenerated whenever a schema file changes.
set(PLATEAU_SCHEMA_DIR "${PROJECT_SOURCE_DIR}/protocol/schema")
file(GLOB PLATEAU_SCHEMA_FILES CONFIGURE_DEPENDS "${PLATEAU_SCHEMA_DIR}/*.schema.json")
set(PLATEAU_SCHEMAS_CPP "${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_schemas.cpp")
add_custom_command(
  OUTPUT "${PLATEAU_SCHEMAS_CPP}"
  COMMAND ${CMAKE_COMMAND} -DSCHEMA_DIR=${PLATEAU_SCHEMA_DIR} -DOUTPUT=${PLATEAU_SCHEMAS_CPP}
          -P "${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_schemas.cmake"
  DEPENDS ${PLATEAU_SCHEMA_FILES} "${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_schemas.cmake"
  COMMENT "Embedding protocol schemas"
  VERBATIM)

add_library(plateau_server
  src/cli.cpp
  src/cli_solve.cpp
  src/cli_serve.cpp
  src/api_error.cpp
  src/metrics.cpp
  src/engine_scheduler.cpp
  src/origin.cpp
  src/job_store.cpp
  src/pg_job_store.cpp
  src/jobs.cpp
  src/session.cpp
  src/session_phase.cpp
  src/session_registry.cpp
  src/http_api.cpp
  src/openapi.cpp
  src/http_server.cpp
  src/ws_server.cpp
  src/ws_tunnel.cpp
  src/socket_io.cpp
  src/ws_client.cpp
  src/server.cpp
  "${PLATEAU_SCHEMAS_CPP}"
)
add_library(plateau::server ALIAS plateau_server)
target_include_directories(plateau_server PUBLIC include PRIVATE src)
target_include_directories(plateau_server SYSTEM PRIVATE ${ASIO_INCLUDE_DIR})
target_link_libraries(plateau_server
  PUBLIC plateau::protocol PkgConfig::HTTPLIB Threads::Threads
  PRIVATE plateau_warnings spdlog::spdlog websocketpp::websocketpp SQLite::SQLite3 PkgConfig::LIBPQ
          OpenMP::OpenMP_CXX)
# websocketpp on standalone Asio (no Boost); C++11 STL replacements for its Boost shims.
target_compile_definitions(plateau_server PRIVATE
  ASIO_STANDALONE _WEBSOCKETPP_CPP11_STL_ _WEBSOCKETPP_CPP11_THREAD_
  PLATEAU_VERSION="${PROJECT_VERSION}"
  PLATEAU_WEB_SOURCE_DIR="${PROJECT_SOURCE_DIR}/web"
  PLATEAU_WEB_INSTALL_SUBDIR="${CMAKE_INSTALL_DATADIR}/plateau/web")

add_executable(plateau src/main.cpp)
target_link_libraries(plateau PRIVATE plateau::server plateau_warnings)

install(TARGETS plateau RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The web client (its own issue) is installed beside the binary when it exists at configure time.
if(EXISTS "${PROJECT_SOURCE_DIR}/web")
  install(DIRECTORY "${PROJECT_SOURCE_DIR}/web/" DESTINATION ${CMAKE_INSTALL_DATADIR}/plateau/web
    PATTERN "test" EXCLUDE PATTERN "tests" EXCLUDE)
endif()
