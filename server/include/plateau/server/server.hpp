// `plateau serve` as an object: HTTP (web client, REST jobs, metrics) and WebSocket sessions
// in one process, started and stopped as a unit so tests can run it in-process.
#pragma once
#include "plateau/server/config.hpp"
#include "plateau/server/metrics.hpp"

#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace plateau::server {

class Api;
class EngineScheduler;
class HttpServer;
class JobManager;
class OriginPolicy;
class SessionRegistry;
class WsServer;

class Server {
 public:
  explicit Server(ServerConfig config);
  /// stop().
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Opens the data directory, binds both ports (0 picks free ones), re-queues unfinished jobs
  /// and starts every thread. Throws std::runtime_error (or StoreError, filesystem_error) when
  /// something cannot be opened or bound; nothing keeps running then.
  void start();
  /// A graceful shutdown (SIGTERM): /healthz answers 503 "draining" so a proxy sends no new
  /// work, workers claim no new job, every session is told it is going away (going_away event,
  /// close 1001), running jobs get `seconds` to finish; then stop() releases the leases of the
  /// rest. Returns how many jobs were still running when the time ran out.
  int drain(double seconds);
  /// Stops accepting, closes every session, interrupts running jobs (queued again at the next
  /// start) and joins every thread. Idempotent.
  void stop();

  int http_port() const { return http_port_; }
  int ws_port() const { return ws_port_; }
  /// "http://HOST:PORT" and "ws://HOST:PORT/" for clients on this machine.
  std::string http_url() const;
  std::string ws_url() const;
  const ServerConfig& config() const { return config_; }
  Metrics& metrics() { return metrics_; }

 private:
  void housekeeping_main();

  ServerConfig config_;
  Metrics metrics_;
  std::unique_ptr<EngineScheduler> scheduler_;  // outlives the sessions and jobs that use it
  std::unique_ptr<JobManager> jobs_;
  std::unique_ptr<SessionRegistry> sessions_;
  std::unique_ptr<Api> api_;
  std::unique_ptr<OriginPolicy> policy_;
  std::unique_ptr<HttpServer> http_;
  std::unique_ptr<WsServer> ws_;
  int http_port_ = 0;
  int ws_port_ = 0;

  std::mutex mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread housekeeping_;
};

}  // namespace plateau::server
