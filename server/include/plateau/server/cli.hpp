// The `plateau` command line: a table of subcommands, each a function from arguments to an
// exit code, so new ones (`serve`) are one table row and tests can call them without a process.
#pragma once
#include <iosfwd>
#include <string>
#include <vector>

namespace plateau::server {

/// Process exit codes shared by every subcommand.
inline constexpr int kExitOk = 0;        ///< converged / done
inline constexpr int kExitFailure = 1;   ///< numerical or internal failure
inline constexpr int kExitBadInput = 2;  ///< bad problem file, option or usage
inline constexpr int kExitStopped = 3;   ///< stopped before converging: limit, stall, Ctrl-C, divergence, no film

/// Program version, "0.1.0" (PLATEAU_VERSION when the build defines it).
const char* version();

/// Entry point of a subcommand: the arguments after its name, stdout and stderr.
using SubcommandFn = int (*)(const std::vector<std::string>& args, std::ostream& out,
                             std::ostream& err);

struct Subcommand {
  const char* name;
  const char* summary;  ///< one line for `plateau --help`
  SubcommandFn run;
};

/// The subcommands in help order.
const std::vector<Subcommand>& subcommands();

/// Runs `plateau ARGS...` (without the program name) and returns the exit code.
int run_cli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

/// `plateau solve PROBLEM.json -o OUT.obj|off|ply|stl [--report R.json] [--seed N] [--quiet]`.
/// Installs a SIGINT/SIGTERM handler for the run that stops the solver after its iteration.
int run_solve(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

/// `plateau serve [--host H] [--port N] [--ws-port N] [--data DIR] [--web DIR] [limits]`: runs
/// the HTTP and WebSocket server until SIGINT/SIGTERM, then shuts down cleanly (exit 0).
int run_serve(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

}  // namespace plateau::server
