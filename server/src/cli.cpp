// `plateau` argument dispatch: global flags, then the subcommand table.
#include "plateau/server/cli.hpp"

#include <algorithm>
#include <ostream>
#include <string>

namespace plateau::server {
namespace {

void print_usage(std::ostream& os) {
  os << "Usage: plateau <command> [arguments]\n"
        "       plateau --help | --version\n"
        "\n"
        "CVT-CMC form finding: minimal and constant-mean-curvature surfaces as well-shaped "
        "meshes.\n"
        "\n"
        "Commands:\n";
  for (const Subcommand& c : subcommands()) {
    std::string name = c.name;
    name.resize(std::max<std::size_t>(name.size() + 2, 10), ' ');
    os << "  " << name << c.summary << "\n";
  }
  os << "\n"
        "Run 'plateau <command> --help' for the arguments of a command.\n";
}

}  // namespace

const char* version() {
#ifdef PLATEAU_VERSION
  return PLATEAU_VERSION;
#else
  return "0.1.0";
#endif
}

const std::vector<Subcommand>& subcommands() {
  static const std::vector<Subcommand> kTable = {
      {"solve", "solve a problem file; write the mesh and a report", &run_solve},
      {"serve", "serve the web client, batch jobs and live sessions over HTTP/WebSocket",
       &run_serve},
  };
  return kTable;
}

int run_cli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  if (args.empty()) {
    err << "plateau: missing command\n\n";
    print_usage(err);
    return kExitBadInput;
  }
  const std::string& first = args[0];
  if (first == "-h" || first == "--help" || first == "help") {
    print_usage(out);
    return kExitOk;
  }
  if (first == "--version") {
    out << "plateau " << version() << "\n";
    return kExitOk;
  }
  for (const Subcommand& c : subcommands()) {
    if (first == c.name) return c.run({args.begin() + 1, args.end()}, out, err);
  }
  if (!first.empty() && first[0] == '-') {
    err << "plateau: unknown option '" << first << "'\n\n";
  } else {
    err << "plateau: unknown command '" << first << "'\n\n";
  }
  print_usage(err);
  return kExitBadInput;
}

}  // namespace plateau::server
