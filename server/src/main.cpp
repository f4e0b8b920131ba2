// The `plateau` executable: everything lives in the server library so tests can drive it.
#include "plateau/server/cli.hpp"

#include <exception>
#include <iostream>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  try {
    const std::vector<std::string> args(argv + 1, argv + argc);
    return plateau::server::run_cli(args, std::cout, std::cerr);
  } catch (const std::exception& e) {
    // Subcommands map their expected errors to exit codes; anything reaching here is a bug or
    // resource exhaustion, which still deserves one readable line rather than std::terminate.
    std::cerr << "plateau: internal error: " << e.what() << "\n";
    return plateau::server::kExitFailure;
  }
}
