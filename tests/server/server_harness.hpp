// Test support for the server tests: a real `plateau serve` (plateau::server::Server) on
// ephemeral ports inside the test process, an HTTP client, WebSocket clients (the C++ WsClient
// and a raw-socket one that can misbehave on purpose), a log capture and bounded waits.
//
// Every wait here has a deadline and fails the test cleanly when it passes: nothing can hang.
#pragma once
#include "plateau/engine/mesh.hpp"
#include "plateau/server/config.hpp"
#include "plateau/server/server.hpp"
#include "plateau/server/ws_client.hpp"
#include "support/temp_dir.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace plateau::test {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

/// Generous bounds: long enough for a loaded 2-core machine, short enough to fail cleanly.
inline constexpr auto kWait = std::chrono::seconds(60);

/// Polls `done` every `poll` until it returns true or `timeout` passes; returns its last value.
bool wait_until(const std::function<bool()>& done, std::chrono::milliseconds timeout = kWait,
                std::chrono::milliseconds poll = 20ms);

/// Threads of this process (entries of /proc/self/task).
int process_threads();

/// Collects every spdlog line the server writes while it lives (replaces the default logger,
/// restores the previous one on destruction).
class LogCapture {
 public:
  LogCapture();
  ~LogCapture();
  LogCapture(const LogCapture&) = delete;
  LogCapture& operator=(const LogCapture&) = delete;
  /// Everything logged so far.
  std::string text() const;
  /// Lines containing every one of `parts`.
  std::vector<std::string> lines_with(const std::vector<std::string>& parts) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A server config for tests: ephemeral ports, `data_dir`, no web client, small limits.
server::ServerConfig test_config(const std::filesystem::path& data_dir);

/// A started in-process server; stopped (every thread joined) on destruction.
class TestServer {
 public:
  explicit TestServer(server::ServerConfig config);
  ~TestServer();
  TestServer(const TestServer&) = delete;
  TestServer& operator=(const TestServer&) = delete;

  server::Server& server() { return *server_; }
  int http_port() const { return server_->http_port(); }
  std::string ws_url() const { return server_->ws_url(); }
  void stop() { server_->stop(); }

 private:
  std::unique_ptr<server::Server> server_;
};

struct HttpResult {
  int status = 0;  ///< 0: no response (connection failed or timed out)
  std::string body;
  std::multimap<std::string, std::string> headers;
  std::string header(const std::string& name) const;
  nlohmann::json json() const;  ///< the body parsed; fails the test when it is not JSON
};

/// One request to 127.0.0.1:port, with bounded connect/read timeouts.
HttpResult http_request(int port, const std::string& method, const std::string& path,
                        const std::string& body = "",
                        const std::string& content_type = "application/json");
inline HttpResult http_get(int port, const std::string& path) {
  return http_request(port, "GET", path);
}

/// Prometheus text exposition parsed into "name{labels}" -> value; fails the test on a line
/// that is not a comment, a sample or empty, or on a sample whose metric has no # TYPE.
std::map<std::string, double> parse_prometheus(const std::string& text);
/// GET /metrics parsed; the value of `name` (0 when absent).
double metric(int port, const std::string& name);

/// A catenoid-like problem: two coaxial rings of radius 1.1854652182 at z = +-half_height,
/// initial tube, t = 0, `vertices` vertices. Fields can be overwritten by the caller.
nlohmann::json catenoid_problem(int vertices = 200, std::uint64_t seed = 1);
/// The boundaries array of catenoid_problem with the rings at z = top_z and z = bottom_z.
nlohmann::json catenoid_rings(double top_z = 0.6, double bottom_z = -0.6);

/// A client message: `fields` with "protocol": 1 and "type": type.
nlohmann::json msg(const std::string& type, nlohmann::json fields = nlohmann::json::object());

/// One received WebSocket message: text (parsed JSON) or a binary frame.
struct WsMessage {
  bool binary = false;
  std::string bytes;         ///< binary payload, or the raw text
  nlohmann::json doc;        ///< the parsed text (null for binary)
  std::string type() const;  ///< doc["type"] or "" (binary, or no type)
};

/// A session client: WsClient plus a log of everything received, with bounded waits.
class SessionClient {
 public:
  /// Connects (fails the test when the handshake fails).
  explicit SessionClient(const std::string& url, const std::string& origin = "");
  bool connected() const { return connected_; }
  server::WsClient& ws() { return ws_; }

  void send(const nlohmann::json& message);
  /// Sends {"protocol": 1, "type": "start", "problem": problem, "options": options}.
  void start(const nlohmann::json& problem,
             const nlohmann::json& options = nlohmann::json::object());
  /// The next message, or nothing after `timeout`.
  std::optional<WsMessage> next(std::chrono::milliseconds timeout = kWait);
  /// Reads until a text message satisfies `match` (returned) or `timeout` passes (nothing).
  /// Every message read on the way is kept in received().
  std::optional<WsMessage> wait_for(const std::function<bool(const WsMessage&)>& match,
                                    std::chrono::milliseconds timeout = kWait);
  /// wait_for a text message of this type.
  std::optional<WsMessage> wait_type(const std::string& type,
                                     std::chrono::milliseconds timeout = kWait);
  /// Everything read so far, in order.
  const std::vector<WsMessage>& received() const { return received_; }
  /// Binary frames among received(), from index `from` of received() on.
  std::vector<std::string> frames(std::size_t from = 0) const;
  /// Text messages of `type` among received(), from index `from` on.
  std::vector<nlohmann::json> texts(const std::string& type, std::size_t from = 0) const;

 private:
  server::WsClient ws_;
  bool connected_ = false;
  std::vector<WsMessage> received_;
};

/// Starts `problem` (frame options `options`), waits for done and requires it converged; the
/// done message.
WsMessage solve_to_done(SessionClient& c, const nlohmann::json& problem,
                        const nlohmann::json& options = {{"frame_format", "glb"}});

/// The session's current mesh, by an export message of format obj (fails the test without an
/// answer).
engine::Mesh export_obj(SessionClient& c);

/// A WebSocket client on a bare TCP socket, for what WsClient refuses to do: send broken
/// frames, stop mid-handshake, vanish without a close handshake.
class RawWs {
 public:
  /// Connects to 127.0.0.1:port (fails the test when it cannot). A `receive_buffer` > 0 fixes
  /// the socket's SO_RCVBUF (no autotuning): a client whose kernel takes little while it does
  /// not read.
  explicit RawWs(int port, int receive_buffer = 0);
  ~RawWs();
  RawWs(const RawWs&) = delete;
  RawWs& operator=(const RawWs&) = delete;

  /// Sends `bytes` as they are.
  bool send_raw(const std::string& bytes);
  /// Sends a valid client handshake and reads the response head; returns its status code
  /// (101 on success, 0 when none arrived).
  int handshake(const std::string& origin = "", const std::string& path = "/");
  /// Sends one frame (masked unless `mask` is false).
  bool send_frame(int opcode, const std::string& payload, bool fin = true, bool mask = true);
  bool send_text(const std::string& text) { return send_frame(0x1, text); }

  struct Frame {
    int opcode = -1;  ///< -1: none (timeout or connection ended)
    std::string payload;
  };
  /// Reads one server frame, waiting up to `timeout`.
  Frame read_frame(std::chrono::milliseconds timeout = kWait);
  /// Reads until a close frame or the end of the connection; the close code (1005 when the
  /// close frame had none, 0 when the connection ended without one, -1 on timeout).
  int read_until_closed(std::chrono::milliseconds timeout = kWait);
  /// Resets the connection (SO_LINGER 0): no close handshake, as a crashed browser tab.
  void drop();

 private:
  bool read_exact(std::string& out, std::size_t n, Clock::time_point deadline);
  int fd_ = -1;
  std::string buffer_;
};

/// Decoded frames must be meshes: returns the vertex count (fails the test otherwise).
int check_frame(const std::string& glb);

}  // namespace plateau::test
