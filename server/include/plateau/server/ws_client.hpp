// A small blocking WebSocket client (websocketpp) for tests, benchmarks and scripts that talk to
// `plateau serve` the way the web client does.
#pragma once
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

namespace plateau::server {

class WsClient {
 public:
  struct Message {
    bool binary = false;
    std::string data;
  };
  /// Receives every message on the client's network thread (while it runs, nothing more is
  /// read from the socket: a slow handler is a slow client).
  using Handler = std::function<void(Message&&)>;

  WsClient();
  /// Closes the connection if open and joins the network thread.
  ~WsClient();
  WsClient(const WsClient&) = delete;
  WsClient& operator=(const WsClient&) = delete;

  /// Replaces the default handler (which queues messages for next()). Call before connect().
  void set_handler(Handler handler);
  /// Connects to `url` ("ws://host:port/"), sending `origin` as the Origin header when not
  /// empty. Returns false when the handshake fails (handshake_status() tells the HTTP status)
  /// or does not finish within `timeout`; true once it succeeded, even if the server has closed
  /// the connection again since (is_open() tells).
  bool connect(const std::string& url, const std::string& origin = "",
               std::chrono::milliseconds timeout = std::chrono::seconds(5));
  /// Sends a text message; false when the connection is not open.
  bool send_text(const std::string& text);
  /// The next queued message, waiting up to `timeout`; nothing on timeout or once closed and
  /// drained.
  std::optional<Message> next(std::chrono::milliseconds timeout);
  /// Starts the close handshake and waits up to `timeout` for the connection to end.
  void close(std::uint16_t code = 1000, std::chrono::milliseconds timeout = std::chrono::seconds(2));
  /// Waits up to `timeout` for the server to end the connection; true when it has.
  bool wait_closed(std::chrono::milliseconds timeout);

  bool is_open() const;
  /// HTTP status of a refused handshake (403 for a bad Origin), 0 otherwise.
  int handshake_status() const;
  /// Close code the server sent (0 while open or when none was sent).
  int close_code() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace plateau::server
