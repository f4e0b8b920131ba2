// The WebSocket listener: websocketpp on standalone Asio, one network thread, one Session per
// connection. The only place that includes the websocketpp server headers.
#pragma once
#include "plateau/server/config.hpp"
#include "plateau/server/metrics.hpp"
#include "plateau/server/origin.hpp"
#include "plateau/server/session_registry.hpp"

#include <memory>

namespace plateau::server {

class WsServer {
 public:
  WsServer(const ServerConfig& config, SessionRegistry& sessions, Metrics& metrics);
  /// Stops and joins the network thread.
  ~WsServer();
  WsServer(const WsServer&) = delete;
  WsServer& operator=(const WsServer&) = delete;

  /// Binds config.host:config.ws_port (0: any free port) and returns the bound port; throws
  /// std::runtime_error when the address cannot be bound. `http_port` is the page origin
  /// allowed by the Origin check.
  int bind(int http_port);
  /// The allow-list for Origin and Host; before start().
  void set_policy(const OriginPolicy* policy);
  /// Starts the network thread.
  void start();
  /// Stops accepting, closes every connection with 1001 (going away), joins. Idempotent.
  void stop();

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace plateau::server
