#include "ws_server.hpp"

#include "plateau/protocol/messages.hpp"
#include "plateau/server/api_error.hpp"
#include "plateau/server/origin.hpp"

#include <spdlog/spdlog.h>
#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace plateau::server {
namespace {

using Endpoint = websocketpp::server<websocketpp::config::asio>;
using websocketpp::connection_hdl;

constexpr auto kShutdownGrace = std::chrono::seconds(2);
// A connection a session closed is dropped this long after its close frame was queued
// (websocketpp's close handshake timeout is 1 s).
constexpr long kHardCloseMs = 1500;
// SO_SNDBUF of each connection (Linux doubles it): 128 KiB in flight is 2.5 MB/s at a 50 ms
// round trip, some 300 Draco frames a second.
constexpr int kSendBuffer = 64 * 1024;

std::string error_text(const char* code, const std::string& message) {
  return dump_json(
      protocol::to_json(protocol::ServerMessage{protocol::ErrorMessage{code, message, ""}}));
}

// One connection as a session sees it. send() and close() are thread-safe in websocketpp with
// the asio transport; every call takes the error-code overload, since the peer may be gone.
class ConnectionSink final : public SessionSink {
 public:
  ConnectionSink(Endpoint& endpoint, connection_hdl hdl) : endpoint_(endpoint), hdl_(hdl) {}

  bool send_text(const std::string& text) override {
    websocketpp::lib::error_code ec;
    endpoint_.send(hdl_, text, websocketpp::frame::opcode::text, ec);
    return !ec;
  }
  bool send_binary(const std::string& bytes) override {
    websocketpp::lib::error_code ec;
    endpoint_.send(hdl_, bytes, websocketpp::frame::opcode::binary, ec);
    return !ec;
  }
  std::size_t pending_bytes() const override {
    websocketpp::lib::error_code ec;
    const Endpoint::connection_ptr con = endpoint_.get_con_from_hdl(hdl_, ec);
    return ec || !con ? 0 : con->get_buffered_amount();
  }
  void close(std::uint16_t code, const std::string& reason) override {
    websocketpp::lib::error_code ec;
    endpoint_.close(hdl_, code, reason, ec);
    // The close frame queues behind everything already waiting; a client that does not read
    // never gets it, and websocketpp's shutdown then waits behind the same unsent bytes. So the
    // TCP connection is closed outright once the close handshake had its time.
    Endpoint& endpoint = endpoint_;
    const connection_hdl hdl = hdl_;
    endpoint_.set_timer(kHardCloseMs, [&endpoint, hdl](const websocketpp::lib::error_code&) {
      websocketpp::lib::error_code gone;
      const Endpoint::connection_ptr con = endpoint.get_con_from_hdl(hdl, gone);
      if (gone || !con) return;
      asio::error_code ignored;
      con->get_raw_socket().close(ignored);
    });
  }

 private:
  Endpoint& endpoint_;
  connection_hdl hdl_;
};

}  // namespace

class WsServer::Impl {
 public:
  Impl(const ServerConfig& config, SessionRegistry& sessions, Metrics& metrics)
      : config_(config), sessions_(sessions), metrics_(metrics) {
    // websocketpp logs to stdout by default; the server logs through spdlog instead.
    endpoint_.clear_access_channels(websocketpp::log::alevel::all);
    endpoint_.clear_error_channels(websocketpp::log::elevel::all);
    endpoint_.init_asio();
    endpoint_.set_reuse_addr(true);
    endpoint_.set_max_message_size(config_.max_message_bytes);
    endpoint_.set_close_handshake_timeout(1000);
    endpoint_.set_open_handshake_timeout(5000);
    endpoint_.set_socket_init_handler([](connection_hdl, asio::ip::tcp::socket& socket) {
      // Frames are latency-sensitive and written whole: no Nagle delay.
      asio::error_code ignored;
      socket.set_option(asio::ip::tcp::no_delay(true), ignored);
    });
    endpoint_.set_validate_handler([this](connection_hdl hdl) { return validate(hdl); });
    endpoint_.set_open_handler([this](connection_hdl hdl) { on_open(hdl); });
    endpoint_.set_close_handler([this](connection_hdl hdl) { on_close(hdl, "closed"); });
    endpoint_.set_fail_handler([this](connection_hdl hdl) { on_close(hdl, "failed"); });
    endpoint_.set_message_handler(
        [this](connection_hdl hdl, Endpoint::message_ptr msg) { on_message(hdl, msg); });
  }

  ~Impl() { stop(); }

  int bind(int http_port) {
    http_port_ = http_port;
    websocketpp::lib::error_code ec;
    endpoint_.listen(config_.host, std::to_string(config_.ws_port), ec);
    if (!ec) endpoint_.start_accept(ec);
    if (ec) {
      throw std::runtime_error("cannot listen for WebSocket on " + config_.host + ":" +
                               std::to_string(config_.ws_port) + ": " + ec.message());
    }
    asio::error_code aec;
    const int port = endpoint_.get_local_endpoint(aec).port();
    if (aec) throw std::runtime_error("WebSocket listener: " + aec.message());
    return port;
  }

  void set_policy(const OriginPolicy* policy) { policy_ = policy; }

  void start() {
    thread_ = std::thread([this] {
      try {
        endpoint_.run();
      } catch (const std::exception& e) {
        spdlog::error("ws: network thread failed: {}", e.what());
      }
      std::lock_guard<std::mutex> lock(mutex_);
      io_done_ = true;
      io_done_cv_.notify_all();
    });
  }

  void stop() {
    if (!thread_.joinable()) return;
    websocketpp::lib::error_code ec;
    endpoint_.stop_listening(ec);
    std::vector<connection_hdl> open;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const auto& [hdl, id] : connections_) open.push_back(hdl);
    }
    for (const connection_hdl& hdl : open) {
      endpoint_.close(hdl, websocketpp::close::status::going_away, "server shutting down", ec);
    }
    // The network thread ends once every close handshake is done (or timed out); a peer that
    // never answers must not hold up shutdown beyond the grace period.
    {
      std::unique_lock<std::mutex> lock(mutex_);
      io_done_cv_.wait_for(lock, kShutdownGrace, [&] { return io_done_; });
    }
    endpoint_.stop();
    thread_.join();
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [hdl, id] : connections_) sessions_.remove(id);
    connections_.clear();
  }

 private:
  bool validate(connection_hdl hdl) {
    websocketpp::lib::error_code ec;
    const Endpoint::connection_ptr con = endpoint_.get_con_from_hdl(hdl, ec);
    if (ec) return false;
    const std::string origin = con->get_request_header("Origin");
    const std::string host = con->get_request_header("Host");
    if (policy_ && !policy_->host_allowed(host)) {
      metrics_.sessions_rejected.fetch_add(1, std::memory_order_relaxed);
      spdlog::warn("ws: refused a connection from {} for Host '{}'", con->get_remote_endpoint(),
                   host);
      con->set_status(websocketpp::http::status_code::forbidden);
      con->set_body(error_text("forbidden_host", "this server does not answer to the host name '" +
                                                     host + "'"));
      return false;
    }
    if (policy_ && !policy_->origin_allowed(origin)) {
      metrics_.sessions_rejected.fetch_add(1, std::memory_order_relaxed);
      spdlog::warn("ws: refused a connection from {} with Origin '{}'",
                   con->get_remote_endpoint(), origin);
      con->set_status(websocketpp::http::status_code::forbidden);
      con->set_body(error_text("forbidden_origin", "this Origin may not open sessions"));
      return false;
    }
    return true;
  }

  void on_open(connection_hdl hdl) {
    websocketpp::lib::error_code ec;
    const Endpoint::connection_ptr con = endpoint_.get_con_from_hdl(hdl, ec);
    if (ec) return;
    {
      // A fixed send buffer (Linux autotunes it up to megabytes otherwise): a client that
      // reads slowly then holds the transport's queue, and the session skips frames instead
      // of the kernel queueing seconds of them. (The socket is open only from here on.)
      asio::error_code ignored;
      con->get_raw_socket().set_option(asio::socket_base::send_buffer_size(kSendBuffer), ignored);
    }
    const std::shared_ptr<Session> session =
        sessions_.create(std::make_shared<ConnectionSink>(endpoint_, hdl));
    if (!session && sessions_.closed()) {
      // Draining: the client reconnects, behind a proxy to another replica.
      spdlog::info("ws: refused {}: the server is shutting down", con->get_remote_endpoint());
      endpoint_.send(hdl,
                     error_text(protocol::kErrorLimit,
                                "the server is shutting down; reconnect to continue"),
                     websocketpp::frame::opcode::text, ec);
      endpoint_.close(hdl, websocketpp::close::status::try_again_later, "shutting down", ec);
      return;
    }
    if (!session) {
      spdlog::warn("ws: refused {}: {} sessions are open", con->get_remote_endpoint(),
                   sessions_.max_sessions());
      endpoint_.send(hdl,
                     error_text(protocol::kErrorLimit,
                                "the server has no free session (" +
                                    std::to_string(sessions_.max_sessions()) + " in use)"),
                     websocketpp::frame::opcode::text, ec);
      endpoint_.close(hdl, websocketpp::close::status::try_again_later, "no free session", ec);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      connections_[hdl] = session->id();
    }
    spdlog::info("session {}: open from {} (Origin '{}')", session->id(),
                 con->get_remote_endpoint(), con->get_request_header("Origin"));
  }

  void on_close(connection_hdl hdl, const char* how) {
    std::string id;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const auto it = connections_.find(hdl);
      if (it == connections_.end()) return;
      id = it->second;
      connections_.erase(it);
    }
    websocketpp::lib::error_code ec;
    const Endpoint::connection_ptr con = endpoint_.get_con_from_hdl(hdl, ec);
    if (!ec) {
      spdlog::info("session {}: {} (code {}{}{})", id, how, con->get_remote_close_code(),
                   con->get_remote_close_reason().empty() ? "" : ", ",
                   con->get_remote_close_reason());
    }
    sessions_.remove(id);  // the engine stops after its iteration; the reaper joins it
  }

  void on_message(connection_hdl hdl, const Endpoint::message_ptr& msg) {
    std::string id;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const auto it = connections_.find(hdl);
      if (it == connections_.end()) return;
      id = it->second;
    }
    const std::shared_ptr<Session> session = sessions_.find(id);
    if (!session) return;
    metrics_.ws_messages_received.fetch_add(1, std::memory_order_relaxed);
    // Error replies queue behind everything else the session sends, under the same bounds: a
    // client that floods bad messages and never reads is closed, it cannot grow the server.
    if (msg->get_opcode() != websocketpp::frame::opcode::text) {
      session->reply_error({protocol::kErrorInvalidInput,
                            "binary messages are not part of the client protocol", ""});
      return;
    }
    if (!session->post(std::move(msg->get_raw_payload()))) {
      session->reply_error({protocol::kErrorLimit,
                            "too many messages are waiting for the solver; the last one was "
                            "dropped",
                            ""});
    }
  }

  const ServerConfig& config_;
  SessionRegistry& sessions_;
  Metrics& metrics_;
  Endpoint endpoint_;
  int http_port_ = 0;
  const OriginPolicy* policy_ = nullptr;
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable io_done_cv_;
  bool io_done_ = false;
  std::map<connection_hdl, std::string, std::owner_less<connection_hdl>> connections_;
};

WsServer::WsServer(const ServerConfig& config, SessionRegistry& sessions, Metrics& metrics)
    : impl_(std::make_unique<Impl>(config, sessions, metrics)) {}

WsServer::~WsServer() = default;

int WsServer::bind(int http_port) { return impl_->bind(http_port); }
void WsServer::set_policy(const OriginPolicy* policy) { impl_->set_policy(policy); }
void WsServer::start() { impl_->start(); }
void WsServer::stop() { impl_->stop(); }

}  // namespace plateau::server
