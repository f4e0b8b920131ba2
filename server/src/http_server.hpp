// The HTTP listener: cpp-httplib's routing (the static web client and the Api routes) behind a
// front of our own. The only place that includes httplib.h in the server.
//
// cpp-httplib 0.11 (Debian's compiled build) reads each request on a pool thread with only a
// per-recv timeout, a listen backlog of 5, chunked bodies unlimited until complete and every
// range of a multi-range request assembled in memory. So the front owns the listening socket
// and every connection: one poll thread reads each request (head and body) under deadlines and
// size limits, and only a complete, checked request reaches a worker thread, which hands it to
// httplib's request processing from memory and writes the response to the socket.
#pragma once
#include "plateau/server/config.hpp"
#include "plateau/server/http_api.hpp"
#include "plateau/server/origin.hpp"

#include <atomic>
#include <memory>
#include <string>
#include <thread>

namespace httplib {
class Server;
}

namespace plateau::server {

class WsTunnels;

class HttpServer {
 public:
  HttpServer(const ServerConfig& config, const Api& api);
  /// Stops and joins every thread.
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  /// Binds config.host:config.port (port 0: any free port) with the configured backlog and
  /// returns the bound port. Throws std::runtime_error when the address cannot be bound.
  int bind();
  /// The allow-list for Origin and Host (known once both ports are bound); before start().
  void set_policy(const OriginPolicy* policy) { policy_ = policy; }
  /// Starts the front and worker threads.
  void start();
  /// Stops accepting, finishes requests in flight and joins. Idempotent. WebSocket tunnels
  /// stay open (the sessions' going-away close frames still pass): close_tunnels() ends them.
  void stop();
  /// Where GET /ws with Upgrade: websocket goes (the WebSocket listener); before start().
  /// Without it, /ws is an ordinary (404) route.
  void set_ws_target(const std::string& host, int port);
  /// Ends every /ws tunnel and joins its thread. Idempotent.
  void close_tunnels();
  /// /ws tunnels open now.
  int open_tunnels() const;

 private:
  class Front;
  const ServerConfig& config_;
  const Api& api_;
  const OriginPolicy* policy_ = nullptr;
  std::unique_ptr<httplib::Server> routes_;  // outlives front_, whose workers use it
  std::unique_ptr<WsTunnels> tunnels_;        // outlives front_, which hands connections to it
  std::unique_ptr<Front> front_;
  std::atomic<std::uint64_t> next_request_{1};
};

}  // namespace plateau::server
