// The HTTP listener: cpp-httplib serving the static web client and the Api routes. The only
// place that includes httplib.h in the server.
#pragma once
#include "plateau/server/config.hpp"
#include "plateau/server/http_api.hpp"

#include <atomic>
#include <memory>
#include <thread>

namespace httplib {
class Server;
}

namespace plateau::server {

class HttpServer {
 public:
  HttpServer(const ServerConfig& config, const Api& api);
  /// Stops and joins the listener thread.
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  /// Binds config.host:config.port (port 0: any free port) and returns the bound port. Throws
  /// std::runtime_error when the address cannot be bound.
  int bind();
  /// Starts accepting on a thread of its own; returns once the listener runs.
  void start();
  /// Stops accepting, finishes requests in flight and joins. Idempotent.
  void stop();

 private:
  const ServerConfig& config_;
  const Api& api_;
  std::unique_ptr<httplib::Server> server_;
  std::thread thread_;
  std::atomic<std::uint64_t> next_request_{1};
  std::atomic<bool> listener_exited_{false};
};

}  // namespace plateau::server
