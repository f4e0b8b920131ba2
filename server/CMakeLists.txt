add_library(plateau_server
  src/cli.cpp
  src/cli_solve.cpp
)
add_library(plateau::server ALIAS plateau_server)
target_include_directories(plateau_server PUBLIC include PRIVATE src)
target_link_libraries(plateau_server
  PUBLIC plateau::protocol
  PRIVATE plateau_warnings spdlog::spdlog)

add_executable(plateau src/main.cpp)
target_link_libraries(plateau PRIVATE plateau::server plateau_warnings)

install(TARGETS plateau RUNTIME DESTINATION bin)
