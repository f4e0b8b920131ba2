// Settings of `plateau serve`: addresses, directories and the limits that keep one process safe
// for many users.
#pragma once
#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

namespace plateau::server {

struct ServerConfig {
  std::string host = "127.0.0.1";  ///< address both listeners bind to
  int port = 8080;                 ///< HTTP; 0 picks a free port
  int ws_port = 8081;              ///< WebSocket; 0 picks a free port
  std::filesystem::path data_dir = "plateau-data";  ///< jobs.sqlite and results/ (a cache with --store)
  std::filesystem::path web_dir;   ///< static web client; empty: none (built-in index page)

  int max_sessions = 16;            ///< concurrent WebSocket sessions
  int max_queued_jobs = 64;         ///< jobs waiting for a worker; one more gives 429
  int max_vertices = 200000;        ///< per problem, jobs and sessions alike
  std::size_t max_message_bytes = std::size_t{16} << 20;  ///< HTTP body / WebSocket message
  double idle_timeout_seconds = 600;  ///< close a silent session whose solver is not running
  int workers = 1;                  ///< batch-job worker threads
  double frame_rate = 30.0;         ///< frames per second per session, at most
  std::vector<std::string> allow_origins;  ///< extra allowed Origin values ("*": any)
  /// The URL users reach the server by when a proxy is in front ("https://plateau.example/"):
  /// its origin is allowed as Origin and its host as Host.
  std::string public_url;
  int http_threads = 8;             ///< HTTP worker threads (run complete requests only)
  int listen_backlog = 1024;        ///< HTTP listen backlog (at least 128)
  int max_connections = 1024;       ///< open HTTP connections; more get 503 at once
  double header_timeout_seconds = 10;  ///< a request's complete head, from its first byte
  double body_timeout_seconds = 60;    ///< a request's complete body, from the end of its head
  double keep_alive_seconds = 5;       ///< an idle keep-alive connection waits this long
  std::size_t max_header_bytes = 16384;  ///< request line plus headers; more: 431
  int max_headers = 100;            ///< header fields per request; more: 431
  int job_omp_threads = 0;          ///< OpenMP threads per job worker; 0: cores / workers
  /// Job store: "" for DATA/jobs.sqlite, "sqlite:PATH", or "postgresql://USER@HOST:PORT/DB"
  /// shared by replicas.
  std::string store;
  double job_lease_seconds = 30;    ///< a claimed job's lease (renewed at a third of it)
  double drain_seconds = 30;        ///< SIGTERM: running jobs get this long to finish
  int store_connect_attempts = 10;  ///< tries to reach a PostgreSQL store at start
  /// Engine slots (solver threads iterating at once, OpenMP threads included); 0: the cores.
  int engine_slots = 0;
  double slice_ms = 2;              ///< a session's turn on a slot while others wait
};

/// The static web client directory to serve when --web is not given: the installed
/// share/plateau/web beside the executable, else the source tree's web/ (builds run in place),
/// else empty when neither exists.
std::filesystem::path default_web_dir();

}  // namespace plateau::server
