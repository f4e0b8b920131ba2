#include "plateau/server/ws_client.hpp"

#include <websocketpp/client.hpp>
#include <websocketpp/config/asio_no_tls_client.hpp>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>

namespace plateau::server {
namespace {

using Endpoint = websocketpp::client<websocketpp::config::asio_client>;
using websocketpp::connection_hdl;

enum class Phase { Idle, Connecting, Open, Closed };

}  // namespace

class WsClient::Impl {
 public:
  Impl() {
    endpoint_.clear_access_channels(websocketpp::log::alevel::all);
    endpoint_.clear_error_channels(websocketpp::log::elevel::all);
    endpoint_.init_asio();
    endpoint_.set_close_handshake_timeout(1000);
    endpoint_.set_socket_init_handler([](connection_hdl, asio::ip::tcp::socket& socket) {
      asio::error_code ignored;
      socket.set_option(asio::ip::tcp::no_delay(true), ignored);
    });
    endpoint_.set_open_handler([this](connection_hdl) {
      opened_ = true;
      set_phase(Phase::Open);
    });
    endpoint_.set_fail_handler([this](connection_hdl hdl) {
      websocketpp::lib::error_code ec;
      const Endpoint::connection_ptr con = endpoint_.get_con_from_hdl(hdl, ec);
      if (!ec) handshake_status_ = static_cast<int>(con->get_response_code());
      set_phase(Phase::Closed);
    });
    endpoint_.set_close_handler([this](connection_hdl hdl) {
      websocketpp::lib::error_code ec;
      const Endpoint::connection_ptr con = endpoint_.get_con_from_hdl(hdl, ec);
      if (!ec) close_code_ = con->get_remote_close_code();
      set_phase(Phase::Closed);
    });
    endpoint_.set_message_handler([this](connection_hdl, Endpoint::message_ptr msg) {
      Message m{msg->get_opcode() == websocketpp::frame::opcode::binary,
                std::move(msg->get_raw_payload())};
      if (handler_) {
        handler_(std::move(m));
        return;
      }
      {
        std::lock_guard<std::mutex> lock(mutex_);
        queue_.push_back(std::move(m));
      }
      cv_.notify_all();
    });
  }

  ~Impl() {
    close(1000, std::chrono::seconds(2));
    endpoint_.stop();
    if (thread_.joinable()) thread_.join();
  }

  void set_handler(Handler handler) { handler_ = std::move(handler); }

  bool connect(const std::string& url, const std::string& origin,
               std::chrono::milliseconds timeout) {
    websocketpp::lib::error_code ec;
    const Endpoint::connection_ptr con = endpoint_.get_connection(url, ec);
    if (ec) return false;
    if (!origin.empty()) con->replace_header("Origin", origin);
    hdl_ = con->get_handle();
    set_phase(Phase::Connecting);
    endpoint_.connect(con);
    thread_ = std::thread([this] { endpoint_.run(); });
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, timeout, [&] { return phase_ != Phase::Connecting; });
    // A server may accept and close at once (no free session): the handshake still succeeded.
    return opened_.load();
  }

  bool send_text(const std::string& text) {
    websocketpp::lib::error_code ec;
    endpoint_.send(hdl_, text, websocketpp::frame::opcode::text, ec);
    return !ec;
  }

  std::optional<Message> next(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, timeout, [&] { return !queue_.empty() || phase_ == Phase::Closed; });
    if (queue_.empty()) return std::nullopt;
    Message m = std::move(queue_.front());
    queue_.pop_front();
    return m;
  }

  void close(std::uint16_t code, std::chrono::milliseconds timeout) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (phase_ != Phase::Open && phase_ != Phase::Connecting) return;
    }
    websocketpp::lib::error_code ec;
    endpoint_.close(hdl_, code, "", ec);
    wait_closed(timeout);
  }

  bool wait_closed(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, timeout, [&] { return phase_ == Phase::Closed; });
  }

  bool is_open() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return phase_ == Phase::Open;
  }
  int handshake_status() const { return handshake_status_; }
  int close_code() const { return close_code_; }

 private:
  void set_phase(Phase phase) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      phase_ = phase;
    }
    cv_.notify_all();
  }

  Endpoint endpoint_;
  connection_hdl hdl_;
  Handler handler_;
  std::thread thread_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Message> queue_;
  Phase phase_ = Phase::Idle;
  std::atomic<bool> opened_{false};
  std::atomic<int> handshake_status_{0};
  std::atomic<int> close_code_{0};
};

WsClient::WsClient() : impl_(std::make_unique<Impl>()) {}
WsClient::~WsClient() = default;

void WsClient::set_handler(Handler handler) { impl_->set_handler(std::move(handler)); }
bool WsClient::connect(const std::string& url, const std::string& origin,
                       std::chrono::milliseconds timeout) {
  return impl_->connect(url, origin, timeout);
}
bool WsClient::send_text(const std::string& text) { return impl_->send_text(text); }
std::optional<WsClient::Message> WsClient::next(std::chrono::milliseconds timeout) {
  return impl_->next(timeout);
}
void WsClient::close(std::uint16_t code, std::chrono::milliseconds timeout) {
  impl_->close(code, timeout);
}
bool WsClient::wait_closed(std::chrono::milliseconds timeout) {
  return impl_->wait_closed(timeout);
}
bool WsClient::is_open() const { return impl_->is_open(); }
int WsClient::handshake_status() const { return impl_->handshake_status(); }
int WsClient::close_code() const { return impl_->close_code(); }

}  // namespace plateau::server
