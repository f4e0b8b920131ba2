// `plateau serve`: the HTTP and WebSocket server until SIGINT or SIGTERM.
#include "plateau/server/cli.hpp"
#include "plateau/server/job_store.hpp"
#include "plateau/server/origin.hpp"
#include "plateau/server/server.hpp"

#include <signal.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

namespace plateau::server {
namespace {

const char* const kServeUsage =
    "Usage: plateau serve [options]\n"
    "\n"
    "Serves the web client, the REST batch-job API and live WebSocket sessions until SIGINT or\n"
    "SIGTERM. SIGTERM drains first: /healthz answers 503, no new job is claimed, sessions are\n"
    "told to reconnect, running jobs get --drain-timeout to finish. Then every session closes,\n"
    "jobs still running are interrupted and queued again (for another replica or the next\n"
    "start), and the process exits 0. SIGINT skips the drain.\n"
    "\n"
    "Options:\n"
    "  --host ADDR             address to bind (default 127.0.0.1; 0.0.0.0 for all)\n"
    "  --port N                HTTP port (default 8080; 0 picks a free one)\n"
    "  --ws-port N             WebSocket port (default 8081; 0 picks a free one)\n"
    "  --data DIR              job database and results (default ./plateau-data)\n"
    "  --store STORE           job store: postgresql://USER[:PASS]@HOST:PORT/DB shared by\n"
    "                          replicas (results in it, DATA a cache), or sqlite:PATH\n"
    "                          (default DATA/jobs.sqlite)\n"
    "  --job-lease S           a claimed job's lease; another replica claims it S after its\n"
    "                          replica died (default 30)\n"
    "  --drain-timeout S       on SIGTERM: stop claiming, tell sessions, give running jobs S\n"
    "                          to finish, then release them (default 30)\n"
    "  --store-connect-attempts N  tries to reach PostgreSQL at start, a second or more\n"
    "                          apart (default 10)\n"
    "  --web DIR               static web client (default: the installed or source web/)\n"
    "  --max-sessions N        concurrent live sessions (default 16)\n"
    "  --max-queued-jobs N     jobs waiting for a worker before 429 (default 64)\n"
    "  --max-vertices N        vertices per problem (default 200000)\n"
    "  --max-message-bytes N   largest HTTP body or WebSocket message (default 16777216)\n"
    "  --idle-timeout S        close a silent session whose solver is idle (default 600)\n"
    "  --workers N             batch-job worker threads (default 1)\n"
    "  --frame-rate F          frames per second per session, at most (default 30)\n"
    "  --engine-slots N        solver threads iterating at once, OpenMP threads included\n"
    "                          (default: the cores)\n"
    "  --slice-ms MS           a session's turn on an engine slot while others wait (default 2)\n"
    "  --allow-origin ORIGIN   also accept pages (and the Host) of ORIGIN (repeatable; * = any)\n"
    "  --public-url URL        the URL users reach the server by (a proxy in front): its\n"
    "                          origin is allowed as Origin and its host as Host\n"
    "  --http-threads N        HTTP worker threads, complete requests only (default 8)\n"
    "  --listen-backlog N      HTTP listen backlog (default 1024, at least 128)\n"
    "  --max-connections N     open HTTP connections; more get 503 (default 1024)\n"
    "  --header-timeout S      a request's head must arrive within S seconds (default 10)\n"
    "  --body-timeout S        its body within S seconds after the head (default 60)\n"
    "  --keep-alive-timeout S  idle keep-alive connections are closed after S (default 5)\n"
    "  --max-header-bytes N    request line and headers, at most (default 16384; else 431)\n"
    "  --max-headers N         header fields per request, at most (default 100; else 431)\n"
    "  --log-level LEVEL       debug, info, warn or error (default info)\n"
    "  -h, --help              show this help\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

template <typename T>
T parse_number(const std::string& option, const std::string& text, T lo, T hi) {
  T value{};
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (text.empty() || ec != std::errc() || ptr != end || !(value >= lo) || !(value <= hi)) {
    throw UsageError(option + ": expected a number in [" + std::to_string(lo) + ", " +
                     std::to_string(hi) + "], got '" + text + "'");
  }
  return value;
}

struct ServeArgs {
  ServerConfig config;
  bool web_given = false;
  spdlog::level::level_enum log_level = spdlog::level::info;
  bool help = false;
};

ServeArgs parse_args(const std::vector<std::string>& args) {
  ServeArgs out;
  ServerConfig& c = out.config;
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string arg = args[i];
    std::optional<std::string> inline_value;
    if (arg.rfind("--", 0) == 0 && arg.find('=') != std::string::npos) {
      inline_value = arg.substr(arg.find('=') + 1);
      arg = arg.substr(0, arg.find('='));
    }
    auto value = [&]() -> std::string {
      if (inline_value) return *inline_value;
      if (i + 1 >= args.size()) throw UsageError(arg + ": missing value");
      return args[++i];
    };
    if (arg == "-h" || arg == "--help") {
      if (inline_value) throw UsageError(arg + ": takes no value");
      out.help = true;
    } else if (arg == "--host") {
      c.host = value();
      if (c.host.empty()) throw UsageError("--host: expected an address");
    } else if (arg == "--port") {
      c.port = parse_number<int>(arg, value(), 0, 65535);
    } else if (arg == "--ws-port") {
      c.ws_port = parse_number<int>(arg, value(), 0, 65535);
    } else if (arg == "--data") {
      c.data_dir = value();
      if (c.data_dir.empty()) throw UsageError("--data: expected a directory");
    } else if (arg == "--store") {
      c.store = value();
      if (c.store.rfind("postgresql://", 0) != 0 && c.store.rfind("postgres://", 0) != 0 &&
          !(c.store.rfind("sqlite:", 0) == 0 && c.store.size() > 7)) {
        throw UsageError("--store: expected postgresql://USER@HOST:PORT/DB or sqlite:PATH, got '" +
                         redact_dsn(c.store) + "'");
      }
    } else if (arg == "--job-lease") {
      c.job_lease_seconds = parse_number<double>(arg, value(), 0.5, 86400.0);
    } else if (arg == "--drain-timeout") {
      c.drain_seconds = parse_number<double>(arg, value(), 0.0, 86400.0);
    } else if (arg == "--store-connect-attempts") {
      c.store_connect_attempts = parse_number<int>(arg, value(), 1, 1000);
    } else if (arg == "--web") {
      c.web_dir = value();
      out.web_given = true;
    } else if (arg == "--max-sessions") {
      c.max_sessions = parse_number<int>(arg, value(), 0, 100000);
    } else if (arg == "--max-queued-jobs") {
      c.max_queued_jobs = parse_number<int>(arg, value(), 0, 1000000);
    } else if (arg == "--max-vertices") {
      c.max_vertices = parse_number<int>(arg, value(), 20, 2000000);
    } else if (arg == "--max-message-bytes") {
      c.max_message_bytes = parse_number<std::size_t>(arg, value(), 1024, std::size_t{1} << 30);
    } else if (arg == "--idle-timeout") {
      c.idle_timeout_seconds = parse_number<double>(arg, value(), 0.0, 1e7);
    } else if (arg == "--workers") {
      c.workers = parse_number<int>(arg, value(), 1, 256);
    } else if (arg == "--engine-slots") {
      c.engine_slots = parse_number<int>(arg, value(), 1, 1024);
    } else if (arg == "--slice-ms") {
      c.slice_ms = parse_number<double>(arg, value(), 0.1, 10000.0);
    } else if (arg == "--frame-rate") {
      c.frame_rate = parse_number<double>(arg, value(), 0.1, 240.0);
    } else if (arg == "--allow-origin") {
      const std::string origin = value();
      if (origin != "*" && normalize_origin(origin).empty()) {
        throw UsageError("--allow-origin: expected * or http(s)://host[:port], got '" + origin +
                         "'");
      }
      c.allow_origins.push_back(origin);
    } else if (arg == "--public-url") {
      c.public_url = value();
      const std::size_t scheme_end = c.public_url.find("://");
      const std::size_t path = scheme_end == std::string::npos
                                   ? std::string::npos
                                   : c.public_url.find('/', scheme_end + 3);
      if (normalize_origin(c.public_url.substr(0, path)).empty()) {
        throw UsageError("--public-url: expected http(s)://host[:port][/path], got '" +
                         c.public_url + "'");
      }
    } else if (arg == "--listen-backlog") {
      c.listen_backlog = parse_number<int>(arg, value(), 128, 65535);
    } else if (arg == "--max-connections") {
      c.max_connections = parse_number<int>(arg, value(), 1, 1000000);
    } else if (arg == "--header-timeout") {
      c.header_timeout_seconds = parse_number<double>(arg, value(), 0.1, 3600.0);
    } else if (arg == "--body-timeout") {
      c.body_timeout_seconds = parse_number<double>(arg, value(), 0.1, 86400.0);
    } else if (arg == "--keep-alive-timeout") {
      c.keep_alive_seconds = parse_number<double>(arg, value(), 0.1, 3600.0);
    } else if (arg == "--max-header-bytes") {
      c.max_header_bytes = parse_number<std::size_t>(arg, value(), 1024, std::size_t{1} << 20);
    } else if (arg == "--max-headers") {
      c.max_headers = parse_number<int>(arg, value(), 8, 10000);
    } else if (arg == "--http-threads") {
      c.http_threads = parse_number<int>(arg, value(), 2, 1024);
    } else if (arg == "--log-level") {
      const std::string level = value();
      if (level == "debug") out.log_level = spdlog::level::debug;
      else if (level == "info") out.log_level = spdlog::level::info;
      else if (level == "warn") out.log_level = spdlog::level::warn;
      else if (level == "error") out.log_level = spdlog::level::err;
      else throw UsageError("--log-level: expected debug, info, warn or error, got '" + level + "'");
    } else {
      throw UsageError("unknown argument '" + args[i] + "'");
    }
  }
  return out;
}

// SIGINT and SIGTERM blocked in this thread for its lifetime, so every thread the server
// starts inherits the mask and the signal is taken only by sigwait() here: no handler, no
// global flag.
class BlockedSignals {
 public:
  BlockedSignals() {
    sigemptyset(&set_);
    sigaddset(&set_, SIGINT);
    sigaddset(&set_, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &set_, &previous_);
  }
  ~BlockedSignals() { pthread_sigmask(SIG_SETMASK, &previous_, nullptr); }
  BlockedSignals(const BlockedSignals&) = delete;
  BlockedSignals& operator=(const BlockedSignals&) = delete;

  int wait() const {
    int signal = 0;
    while (sigwait(&set_, &signal) != 0) {
    }
    return signal;
  }

 private:
  sigset_t set_;
  sigset_t previous_;
};

}  // namespace

int run_serve(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  ServeArgs parsed;
  try {
    parsed = parse_args(args);
  } catch (const UsageError& e) {
    err << "plateau serve: " << e.what() << "\n\n" << kServeUsage;
    return kExitBadInput;
  }
  if (parsed.help) {
    out << kServeUsage;
    return kExitOk;
  }
  if (!parsed.web_given) parsed.config.web_dir = default_web_dir();

  // Logs go to stderr: one line per request and per session event.
  auto logger = std::make_shared<spdlog::logger>(
      "plateau", std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
  logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");
  logger->set_level(parsed.log_level);
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
  // A client that vanishes mid-write must cost an error code, never the process.
  ::signal(SIGPIPE, SIG_IGN);

  BlockedSignals signals;
  Server server(parsed.config);
  try {
    server.start();
  } catch (const std::exception& e) {
    err << "plateau: " << e.what() << "\n";
    return kExitFailure;
  }
  const int signal = signals.wait();
  spdlog::info("plateau: {} received, shutting down", signal == SIGINT ? "SIGINT" : "SIGTERM");
  if (signal == SIGTERM) server.drain(parsed.config.drain_seconds);
  server.stop();
  return kExitOk;
}

}  // namespace plateau::server
