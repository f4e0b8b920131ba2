// `plateau solve`: problem file in, mesh and report out, live progress on stderr.
#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/io.hpp"
#include "plateau/engine/solve.hpp"
#include "plateau/protocol/frame.hpp"
#include "plateau/protocol/problem_json.hpp"
#include "plateau/protocol/report_json.hpp"
#include "plateau/server/cli.hpp"

#include <atomic>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

namespace plateau::server {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// A problem file holds at most a 64 MiB mesh string plus its JSON escaping and the boundaries.
constexpr std::uintmax_t kMaxProblemBytes = std::uintmax_t{256} << 20;
constexpr auto kProgressInterval = std::chrono::milliseconds(100);

const char* const kSolveUsage =
    "Usage: plateau solve PROBLEM.json -o OUT.obj|off|ply|stl|glb [options]\n"
    "\n"
    "Finds the surface the problem file describes and writes it as a mesh. A problem with a\n"
    "\"process\" solves, then moves its boundaries step by step to process.to; the mesh is the\n"
    "last step's and the report has every step.\n"
    "\n"
    "Options:\n"
    "  -o, --output FILE     mesh to write; the extension picks the format (.glb: Draco glTF)\n"
    "  --report FILE         also write a JSON report of the run and of the mesh quality\n"
    "  --vertex-curvature    put per-vertex mean curvature into the report\n"
    "  --seed N              override the problem's seed (a non-negative integer)\n"
    "  -q, --quiet           no live progress line on stderr\n"
    "  -h, --help            show this help\n"
    "\n"
    "Exit status: 0 converged; 3 stopped before converging by an iteration or time limit, a\n"
    "stall or Ctrl-C (outputs written); 2 bad input or usage; 1 numerical or internal failure\n"
    "(last good state written). A process's status is that of the last step it solved.\n";

// A command-line mistake: reported with the usage text, exit code 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A problem the user must fix (file, field, option value): one line, exit code 2.
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct SolveArgs {
  std::string problem_path;
  std::string output_path;
  std::string report_path;
  std::optional<std::uint64_t> seed;
  bool quiet = false;
  bool vertex_curvature = false;
  bool help = false;
};

std::uint64_t parse_seed(const std::string& text) {
  std::uint64_t value = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (text.empty() || ec != std::errc() || ptr != end) {
    throw UsageError("--seed: expected a non-negative integer, got '" + text + "'");
  }
  return value;
}

SolveArgs parse_args(const std::vector<std::string>& args) {
  SolveArgs out;
  bool options_done = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string arg = args[i];
    std::optional<std::string> inline_value;
    if (!options_done && arg.rfind("--", 0) == 0 && arg.find('=') != std::string::npos) {
      inline_value = arg.substr(arg.find('=') + 1);
      arg = arg.substr(0, arg.find('='));
    }
    // Options that take a value accept "--opt VALUE" and "--opt=VALUE".
    auto value = [&](const char* name) -> std::string {
      if (inline_value) return *inline_value;
      if (i + 1 >= args.size()) throw UsageError(std::string(name) + ": missing value");
      return args[++i];
    };
    auto no_value = [&]() {
      if (inline_value) throw UsageError(arg + ": takes no value");
    };
    if (options_done || arg.empty() || arg[0] != '-' || arg == "-") {
      if (!out.problem_path.empty()) throw UsageError("more than one problem file: '" + arg + "'");
      out.problem_path = args[i];
    } else if (arg == "--") {
      options_done = true;
    } else if (arg == "-o" || arg == "--output") {
      out.output_path = value("-o");
    } else if (arg == "--report") {
      out.report_path = value("--report");
    } else if (arg == "--seed") {
      out.seed = parse_seed(value("--seed"));
    } else if (arg == "-q" || arg == "--quiet") {
      no_value();
      out.quiet = true;
    } else if (arg == "--vertex-curvature") {
      no_value();
      out.vertex_curvature = true;
    } else if (arg == "-h" || arg == "--help") {
      no_value();
      out.help = true;
    } else {
      throw UsageError("unknown option '" + args[i] + "'");
    }
  }
  if (out.help) return out;
  if (out.problem_path.empty()) throw UsageError("missing PROBLEM.json");
  if (out.output_path.empty()) throw UsageError("missing -o OUT.obj|off|ply|stl|glb");
  if (fs::path(out.output_path).filename().empty()) {
    throw UsageError("-o: expected a file name");
  }
  return out;
}

// Error text may come from parsers that quote input; the contract is one line on stderr.
std::string one_line(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return text;
}

// Fails before any work when an output could never be written (missing directory, typo).
void check_output_dir(const std::string& path, const char* option) {
  const fs::path dir = fs::path(path).parent_path();
  if (dir.empty()) return;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw InputError(std::string(option) + ": directory '" + dir.string() + "' does not exist");
  }
}

std::string read_problem_file(const std::string& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw InputError(path + ": cannot open (is a directory)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open (" + std::strerror(errno) + ")");
  const std::uintmax_t size = fs::file_size(path, ec);
  if (!ec && size > kMaxProblemBytes) {
    throw InputError(path + ": too large (" + std::to_string(size) +
                     " bytes; a problem file holds at most 256 MiB)");
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw InputError(path + ": cannot read (" + std::strerror(errno) + ")");
  return text.str();
}

// A signal handler can reach nothing but a global; this one is set only while a solve runs
// (SignalGuard) and read by the solver through the pointer it is handed.
std::atomic<bool> g_cancel_requested{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the cancel flag is set in a signal handler");

extern "C" void request_cancel(int /*signal*/) {
  g_cancel_requested.store(true);
}

// Routes SIGINT and SIGTERM to the cancel flag for its lifetime. SA_RESETHAND restores the
// default action after the first signal, so a second Ctrl-C kills a run that does not stop.
class SignalGuard {
 public:
  SignalGuard() {
    g_cancel_requested.store(false);
    struct sigaction action {};
    action.sa_handler = &request_cancel;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESETHAND;
    sigaction(SIGINT, &action, &old_int_);
    sigaction(SIGTERM, &action, &old_term_);
  }
  ~SignalGuard() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }
  SignalGuard(const SignalGuard&) = delete;
  SignalGuard& operator=(const SignalGuard&) = delete;

 private:
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

// One stderr line rewritten in place with '\r', at most every kProgressInterval, padded so a
// shorter line fully covers the previous one (no terminal escape codes: stderr may be a log).
class ProgressLine {
 public:
  ProgressLine(std::ostream& err, bool enabled) : err_(err), enabled_(enabled) {}

  // A boundary process shows its step ("step 2/10  ") before each line; -1: no process.
  void set_step(int step, int steps) {
    if (step < 0) {
      prefix_.clear();
      return;
    }
    prefix_ = "step " + std::to_string(step) + "/" + std::to_string(steps) + "  ";
    step_changed_ = true;  // each step shows at least one line, however fast it solves
  }

  void update(const engine::IterationStatus& s) {
    if (!enabled_) return;
    const Clock::time_point now = Clock::now();
    if (shown_ && !step_changed_ && now - last_ < kProgressInterval) return;
    last_ = now;
    step_changed_ = false;
    char buf[256];
    if (s.polishing) {
      // The polish after convergence (engine/polish.hpp): its own iterations and residual.
      std::snprintf(buf, sizeof buf, "polish  iter %d  residual %.3e  (solve: %d iterations)",
                    s.polish_iterations, s.polish_residual, s.iteration);
    } else {
      std::snprintf(buf, sizeof buf,
                    "iter %d  round %d  energy %.9g  area %.9g  grad %.3e  flips %d",
                    s.iteration, s.round, s.energy, s.area, s.grad_norm, s.flips);
    }
    std::string line = prefix_ + buf;
    const std::size_t length = line.size();
    if (line.size() < width_) line.resize(width_, ' ');
    width_ = length;
    err_ << '\r' << line << std::flush;
    shown_ = true;
  }

  // Ends the rewritten line so the summary starts on a fresh one.
  void finish() {
    if (shown_) err_ << '\n' << std::flush;
    shown_ = false;
  }

 private:
  std::ostream& err_;
  bool enabled_;
  bool shown_ = false;
  bool step_changed_ = false;
  std::size_t width_ = 0;
  Clock::time_point last_;
  std::string prefix_;
};

// Writes through a hidden sibling file and renames it into place, so a run killed while writing
// never leaves a truncated mesh or report under the requested name.
template <typename WriteFn>
void write_atomically(const std::string& path, const std::string& extension, WriteFn write) {
  const fs::path target(path);
  const fs::path partial =
      target.parent_path() / ("." + target.stem().string() + ".partial" + extension);
  try {
    write(partial.string());
    fs::rename(partial, target);
  } catch (const std::exception& e) {
    std::error_code ignored;
    fs::remove(partial, ignored);
    throw std::runtime_error(path + ": cannot write (" + one_line(e.what()) + ")");
  }
}

bool is_glb(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".glb";
}

// .glb: the live frames' encoder (Draco-compressed glTF with normals, mean curvature and the
// run's metrics in extras); the other formats through the engine's writers.
void write_mesh(const engine::Mesh& mesh, const engine::IterationStatus& status,
                const std::string& path, const std::vector<float>& mode) {
  write_atomically(path, fs::path(path).extension().string(), [&](const std::string& p) {
    if (!is_glb(path)) {
      engine::write_mesh_file(mesh, p);
      return;
    }
    // With a stability analysis the lowest mode goes along as _MODE.
    const std::string glb = protocol::encode_frame(mesh, status, protocol::FrameOptions{},
                                                   mode.empty() ? nullptr : &mode);
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(glb.data(), static_cast<std::streamsize>(glb.size()));
    out.close();
    if (!out) throw std::runtime_error(std::strerror(errno));
  });
}

void write_report(const nlohmann::json& report, const std::string& path) {
  write_atomically(path, ".json", [&](const std::string& p) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out << report.dump(2) << "\n";
    out.close();
    if (!out) throw std::runtime_error(std::strerror(errno));
  });
}

int exit_code_for(engine::StopReason reason) {
  switch (reason) {
    case engine::StopReason::Converged:
      return kExitOk;
    case engine::StopReason::IterationLimit:
    case engine::StopReason::TimeLimit:
    case engine::StopReason::Cancelled:
    // A stall leaves a valid, unconverged state, like a limit; 1 is kept for runs that fail.
    case engine::StopReason::Stalled:
    // The user's own control has no stable equilibrium, or leaves no film: the problem's limit,
    // not a failure of the program.
    case engine::StopReason::Diverged:
    case engine::StopReason::NoFilm:
      return kExitStopped;
    case engine::StopReason::NumericalFailure:
      break;
  }
  return kExitFailure;
}

std::string summary_line(const engine::SolveResult& result) {
  const engine::IterationStatus& s = result.status;
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "%s after %d iterations (%d rounds, %d flips, %.2f s): %d vertices, area %.9g, "
                "volume %.9g, grad %.3e",
                engine::to_string(result.reason), s.iteration, s.round, s.flips, s.seconds,
                result.model.mesh.num_vertices(), s.area, s.volume, s.grad_norm);
  std::string line = buf;
  if (!result.message.empty()) line += "; " + one_line(result.message);
  return line;
}

// Engine errors name the engine's vectors ("/cables/0/length"); the user wrote one
// "boundaries" array, so they are reported at the document's pointer.
[[noreturn]] void rethrow_in_document(const engine::InvalidInput& e,
                                      const protocol::BoundarySources& sources) {
  throw protocol::in_document(e, sources);
}

int solve(const SolveArgs& args, std::ostream& err) {
  // Validate everything the user typed before any work, so a typo costs no solve.
  if (!is_glb(args.output_path)) engine::mesh_format_from_path(args.output_path, "-o");
  check_output_dir(args.output_path, "-o");
  if (!args.report_path.empty()) check_output_dir(args.report_path, "--report");

  protocol::BoundarySources sources;
  engine::Problem problem =
      protocol::parse_problem_text(read_problem_file(args.problem_path), sources);
  if (args.seed) problem.seed = *args.seed;
  engine::Model initial;
  try {
    initial = engine::build_initial_model(problem);
  } catch (const engine::InvalidInput& e) {
    rethrow_in_document(e, sources);
  }

  ProgressLine progress(err, !args.quiet);
  // The last good state the CLI holds, should the solver throw: the start of the step being
  // solved, kept when the step changes (a copy per step, not per iteration).
  engine::IterationStatus last_status;
  engine::Model held = initial;
  engine::SolveObserver observer;
  observer.event = [&](const engine::SolverEvent& e) {
    if (e.kind == engine::SolverEvent::Kind::Step) progress.set_step(e.step, e.steps);
  };
  int current = 0;
  observer.iteration = [&](int step, const engine::Model& m, const engine::IterationStatus& s) {
    if (step != current) {
      current = step;
      held = m;
    }
    last_status = s;
    progress.update(s);
  };

  engine::SolveRun run;
  engine::SolveResult& result = run.result;
  {
    SignalGuard signals;
    engine::SolverOptions options;
    options.polish_progress = [&](const engine::IterationStatus& s) { progress.update(s); };
    options.initial_from_problem = true;  // coarse to fine applies (solver.hpp)
    try {
      // One entry point for a plain solve, a boundary process and a sweep (engine/solve.hpp).
      run = engine::solve(problem, std::move(initial), observer, &g_cancel_requested, options);
    } catch (const engine::InvalidInput& e) {
      progress.finish();
      rethrow_in_document(e, sources);
    } catch (const std::exception& e) {
      // The solver is meant to return NumericalFailure itself; should it throw instead, the
      // last state held is written, as the contract says.
      progress.finish();
      result.model = std::move(held);
      result.status = last_status;
      result.reason = engine::StopReason::NumericalFailure;
      result.message = e.what();
    }
  }
  progress.finish();

  int code = exit_code_for(result.reason);
  try {
    write_mesh(result.model.mesh, result.status, args.output_path, protocol::mode_attribute(result));
    if (!args.report_path.empty()) {
      protocol::ReportExtras extras;
      extras.version = version();
      extras.mesh_file = args.output_path;
      extras.vertex_mean_curvature = args.vertex_curvature;
      extras.sources = sources;
      write_report(protocol::make_report(run, extras), args.report_path);
    }
  } catch (const std::exception& e) {
    err << "plateau: " << one_line(e.what()) << "\n";
    code = kExitFailure;
  }
  std::string summary = summary_line(result);
  if (run.stepped()) {
    summary += std::string(run.kind == engine::RunKind::Sweep ? "; sweep: " : "; process: ") +
               std::to_string(run.steps_done) + " of " + std::to_string(run.planned_steps) + " steps";
    if (run.branch_end) summary += "; " + run.branch_message;
  }
  err << "plateau: " << summary << "\n";
  return code;
}

}  // namespace

int run_solve(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  SolveArgs parsed;
  try {
    parsed = parse_args(args);
  } catch (const UsageError& e) {
    err << "plateau solve: " << e.what() << "\n\n" << kSolveUsage;
    return kExitBadInput;
  }
  if (parsed.help) {
    out << kSolveUsage;
    return kExitOk;
  }
  try {
    return solve(parsed, err);
  } catch (const InputError& e) {
    err << "plateau: " << one_line(e.what()) << "\n";
    return kExitBadInput;
  } catch (const engine::InvalidInput& e) {
    err << "plateau: " << one_line(e.what()) << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    err << "plateau: " << one_line(e.what()) << "\n";
    return kExitFailure;
  }
}

}  // namespace plateau::server
