// WebSocket on the HTTP port: the HTTP front hands a connection whose request is an Upgrade to
// websocket on /ws to a tunnel, which copies its bytes (the request included) to the WebSocket
// listener on loopback and back. The page then reaches its sessions on its own origin and port.
#pragma once
#include <atomic>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace plateau::server {

/// The tunnels of one HTTP listener. Thread-safe.
class WsTunnels {
 public:
  WsTunnels() = default;
  /// close_all().
  ~WsTunnels();
  WsTunnels(const WsTunnels&) = delete;
  WsTunnels& operator=(const WsTunnels&) = delete;

  /// Where the WebSocket listener is (its bound host: 0.0.0.0 and :: become loopback).
  void set_target(const std::string& host, int port);
  /// True once set_target named a port.
  bool enabled() const { return port_.load() > 0; }
  /// Takes the client socket `fd` (its request head and any bytes after it already read, in
  /// `received`) and copies both ways until either side closes. Owns and closes `fd`.
  void open(int fd, std::string received, const std::string& peer);
  /// Tunnels open now.
  int open_count() const;
  /// Ends every tunnel (both sockets shut down) and joins their threads. Idempotent.
  void close_all();

 private:
  struct Tunnel {
    int client = -1;
    std::atomic<int> upstream{-1};
    std::atomic<bool> done{false};
    std::thread thread;
  };
  void run(Tunnel& t, std::string received, std::string peer);
  void reap_locked();

  std::string host_;
  std::atomic<int> port_{0};
  mutable std::mutex mutex_;
  std::list<std::unique_ptr<Tunnel>> tunnels_;
  std::atomic<bool> closing_{false};
};

/// True when the request head (up to its blank line) is a GET of /ws (or /ws?...) asking to
/// upgrade to websocket.
bool is_ws_upgrade(const std::string& head);

}  // namespace plateau::server
