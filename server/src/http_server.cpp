#include "http_server.hpp"

#include "socket_io.hpp"
#include "ws_tunnel.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <httplib.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <vector>

namespace plateau::server {
namespace {

using Clock = std::chrono::steady_clock;

// Requests served on one keep-alive connection before the server closes it.
constexpr int kMaxRequestsPerConnection = 100;
// The request target alone (httplib's own limit is the same).
constexpr std::size_t kMaxTargetBytes = 8192;
// One chunk-size line ("1a2b;ext=...\r\n").
constexpr std::size_t kMaxChunkLineBytes = 1024;
// A refused request's connection is read and discarded this long after the error response, so
// the client sees the response instead of a reset.
constexpr auto kDrainTime = std::chrono::seconds(1);
// Bytes read from one connection per readiness event, so one fast sender cannot starve others.
constexpr std::size_t kReadPerEvent = 256 * 1024;
// A response write that makes no progress for this long gives up on the client.
constexpr int kWriteStallMs = 10000;
// Response bytes the poll thread may hold for clients that read slowly; beyond, the worker
// writes the rest itself (blocking), so slow readers then cost threads instead of memory.
constexpr std::size_t kMaxPendingOutput = std::size_t{256} << 20;
constexpr int kPollMs = 100;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string trim(const std::string& s) {
  const std::size_t b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  const std::size_t e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

HttpRequest to_request(const httplib::Request& req) {
  HttpRequest r;
  r.method = req.method;
  r.path = req.path;
  r.query.insert(req.params.begin(), req.params.end());
  for (const auto& [name, value] : req.headers) r.headers.emplace(lower(name), value);
  r.body = req.body;
  return r;
}

void write_response(const HttpResponse& from, httplib::Response& to) {
  to.status = from.status;
  for (const auto& [name, value] : from.headers) to.set_header(name, value);
  if (!from.content_type.empty()) {
    to.set_content(from.body, from.content_type.c_str());
  } else {
    to.body = from.body;
  }
}

std::string header(const httplib::Response& res, const char* name) {
  return res.has_header(name) ? res.get_header_value(name) : std::string();
}

const char* reason_phrase(int status) {
  switch (status) {
    case 400: return "bad request";
    case 403: return "forbidden";
    case 404: return "not found";
    case 405: return "method not allowed";
    case 408: return "request timeout";
    case 413: return "the body is larger than this server accepts (--max-message-bytes)";
    case 414: return "the URI is too long";
    case 416: return "range not satisfiable";
    case 431: return "request headers too large";
    case 501: return "not implemented";
    case 503: return "service unavailable";
    default: return "request failed";
  }
}

const char* status_text(int status) {
  switch (status) {
    case 400: return "Bad Request";
    case 408: return "Request Timeout";
    case 413: return "Payload Too Large";
    case 414: return "URI Too Long";
    case 417: return "Expectation Failed";
    case 431: return "Request Header Fields Too Large";
    case 501: return "Not Implemented";
    case 503: return "Service Unavailable";
    case 505: return "HTTP Version Not Supported";
    default: return "Error";
  }
}

const char* error_code_of(int status) {
  switch (status) {
    case 408: return "timeout";
    case 413:
    case 431:
    case 414: return "too_large";
    case 503: return "limit";
    default: return "invalid_input";
  }
}

std::string peer_of(int fd) {
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  if (::getpeername(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) return "?";
  char host[NI_MAXHOST] = {}, port[NI_MAXSERV] = {};
  if (::getnameinfo(reinterpret_cast<sockaddr*>(&addr), len, host, sizeof host, port, sizeof port,
                    NI_NUMERICHOST | NI_NUMERICSERV) != 0) {
    return "?";
  }
  return std::string(host) + ":" + port;
}

void ip_and_port(int fd, bool peer, std::string& ip, int& port) {
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  const int rc = peer ? ::getpeername(fd, reinterpret_cast<sockaddr*>(&addr), &len)
                      : ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  if (rc != 0) return;
  char host[NI_MAXHOST] = {}, serv[NI_MAXSERV] = {};
  if (::getnameinfo(reinterpret_cast<sockaddr*>(&addr), len, host, sizeof host, serv, sizeof serv,
                    NI_NUMERICHOST | NI_NUMERICSERV) == 0) {
    ip = host;
    port = std::atoi(serv);
  }
}

// Writes what the socket takes now; the bytes written, or -1 when the connection failed.
ssize_t send_now(int fd, const char* data, std::size_t size) {
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::send(fd, data + done, size - done, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
    return -1;
  }
  return static_cast<ssize_t>(done);
}

// httplib's request processing, callable on a request already read by the front.
class Routes : public httplib::Server {
 public:
  using httplib::Server::process_request;
};

// The stream httplib processes a request from: the checked request in memory (head, then
// body), and the response collected in memory.
class MemoryStream final : public httplib::Stream {
 public:
  MemoryStream(int fd, const std::string& head, const std::string& body)
      : fd_(fd), head_(head), body_(body) {}

  bool is_readable() const override { return pos_ < head_.size() + body_.size(); }
  bool is_writable() const override { return true; }

  ssize_t read(char* ptr, std::size_t size) override {
    std::size_t done = 0;
    while (done < size && pos_ < head_.size() + body_.size()) {
      const bool in_head = pos_ < head_.size();
      const std::string& part = in_head ? head_ : body_;
      const std::size_t offset = in_head ? pos_ : pos_ - head_.size();
      const std::size_t n = std::min(size - done, part.size() - offset);
      std::memcpy(ptr + done, part.data() + offset, n);
      done += n;
      pos_ += n;
    }
    return static_cast<ssize_t>(done);
  }

  // The response is collected whole (httplib holds its body in memory anyway) and written
  // by the worker or the poll thread afterwards.
  ssize_t write(const char* ptr, std::size_t size) override {
    out_.append(ptr, size);
    return static_cast<ssize_t>(size);
  }

  std::string take_output() { return std::move(out_); }

  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip_and_port(fd_, true, ip, port);
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip_and_port(fd_, false, ip, port);
  }
  // httplib (built without CPPHTTPLIB_USE_POLL) answers 500 to any request whose socket number
  // is at least FD_SETSIZE, since it would select() on it. It never selects on this stream's
  // socket (reads and writes are in memory), so a high descriptor is reported as 0: only that
  // comparison sees the number.
  socket_t socket() const override { return fd_ < FD_SETSIZE ? fd_ : 0; }

 private:
  int fd_;
  const std::string& head_;
  const std::string& body_;
  std::size_t pos_ = 0;
  std::string out_;
};

struct FrontError {
  int status;
  std::string message;
};

}  // namespace

// The front: the listening socket, the poll thread that reads requests and the worker threads
// that run them through httplib.
class HttpServer::Front {
 public:
  Front(const ServerConfig& config, Routes& routes, WsTunnels& tunnels)
      : config_(config), routes_(routes), tunnels_(tunnels) {}
  ~Front() { stop(); }

  int bind();
  void start();
  void stop();

 private:
  enum class State { Idle, Head, Body, Busy, Writing, Drain };
  enum class Chunk { Size, Data, DataEnd, Trailer };

  struct Conn {
    int fd = -1;
    std::string peer;
    State state = State::Idle;
    Clock::time_point deadline;
    std::string in;         // received, not yet consumed
    std::string head;       // the request line and kept headers, rebuilt
    std::string body;       // the decoded body
    bool chunked = false;
    std::size_t body_left = 0;  // Content-Length bytes still to come
    Chunk chunk = Chunk::Size;
    std::size_t chunk_left = 0;
    std::size_t trailer_bytes = 0;
    bool expect_continue = false;
    bool needs_length = false;
    bool close_after = false;  // the client asked to close after this request
    int served = 0;
    bool keep = false;  // set by the worker: reuse the connection
    std::string out;    // response bytes the client has not taken yet (Writing)
    std::size_t out_pos = 0;
  };

  void run();
  void accept_all();
  void on_readable(Conn& c);
  // Consumes c.in as far as it goes; false when the connection was closed or refused.
  bool advance(Conn& c);
  std::optional<FrontError> parse_head(Conn& c, std::size_t end);
  std::optional<FrontError> consume_body(Conn& c);
  void refuse(Conn& c, const FrontError& e);
  void dispatch(Conn& c);
  void close_conn(int fd);
  void on_writable(Conn& c);
  void finish_writing(Conn& c);
  void sweep(Clock::time_point now);
  void take_returned();
  void worker_main();
  void serve(Conn& c);
  void wake();
  // Hands the connection to a WebSocket tunnel (its request is an Upgrade on /ws).
  void tunnel(Conn& c);

  const ServerConfig& config_;
  Routes& routes_;
  WsTunnels& tunnels_;
  int listen_fd_ = -1;
  int epoll_fd_ = -1;
  int wake_fd_ = -1;
  std::thread thread_;
  std::vector<std::thread> workers_;
  std::atomic<bool> stopping_{false};
  std::map<int, std::unique_ptr<Conn>> conns_;  // the poll thread's only
  bool accept_paused_ = false;                  // out of descriptors: accept again later
  Clock::time_point last_fd_warning_;

  std::mutex mutex_;
  std::condition_variable work_cv_;
  std::deque<Conn*> work_;      // complete requests for the workers
  std::vector<Conn*> returned_;  // served requests back to the poll thread
  bool workers_stop_ = false;
  std::atomic<std::size_t> pending_output_{0};  // the sum of every Writing connection's out
};

int HttpServer::Front::bind() {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* list = nullptr;
  const std::string port = std::to_string(config_.port);
  const std::string host = config_.host;
  if (::getaddrinfo(host.empty() ? nullptr : host.c_str(), port.c_str(), &hints, &list) != 0) {
    throw std::runtime_error("cannot listen on " + host + ":" + port + " (unknown address)");
  }
  std::string why = "no address";
  for (const addrinfo* a = list; a && listen_fd_ < 0; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC,
                            a->ai_protocol);
    if (fd < 0) continue;
    // SO_REUSEADDR (quick restarts) but not SO_REUSEPORT, with which a second server would
    // bind the same port and silently share its connections.
    int yes = 1;
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    if (::bind(fd, a->ai_addr, a->ai_addrlen) == 0 &&
        ::listen(fd, std::max(128, config_.listen_backlog)) == 0) {
      listen_fd_ = fd;
    } else {
      why = std::strerror(errno);
      ::close(fd);
    }
  }
  ::freeaddrinfo(list);
  if (listen_fd_ < 0) {
    throw std::runtime_error("cannot listen on " + host + ":" + port + " (" + why + ")");
  }
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  return addr.ss_family == AF_INET6
             ? ntohs(reinterpret_cast<sockaddr_in6*>(&addr)->sin6_port)
             : ntohs(reinterpret_cast<sockaddr_in*>(&addr)->sin_port);
}

void HttpServer::Front::start() {
  epoll_fd_ = ::epoll_create1(EPOLL_CLOEXEC);
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (epoll_fd_ < 0 || wake_fd_ < 0) throw std::runtime_error("http: epoll setup failed");
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.fd = listen_fd_;
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, listen_fd_, &ev);
  ev.data.fd = wake_fd_;
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, wake_fd_, &ev);
  const int threads = std::max(2, config_.http_threads);
  for (int i = 0; i < threads; ++i) workers_.emplace_back([this] { worker_main(); });
  thread_ = std::thread([this] { run(); });
}

void HttpServer::Front::stop() {
  if (stopping_.exchange(true)) return;
  wake();
  if (thread_.joinable()) thread_.join();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    workers_stop_ = true;
  }
  work_cv_.notify_all();
  for (std::thread& t : workers_) t.join();
  workers_.clear();
  // Requests served while the poll thread was ending come back here; nothing else is left.
  returned_.clear();
  for (auto& [fd, c] : conns_) ::close(fd);
  conns_.clear();
  if (listen_fd_ >= 0) ::close(listen_fd_);
  if (epoll_fd_ >= 0) ::close(epoll_fd_);
  if (wake_fd_ >= 0) ::close(wake_fd_);
  listen_fd_ = epoll_fd_ = wake_fd_ = -1;
}

void HttpServer::Front::wake() {
  if (wake_fd_ < 0) return;
  const std::uint64_t one = 1;
  [[maybe_unused]] const ssize_t n = ::write(wake_fd_, &one, sizeof one);
}

void HttpServer::Front::run() {
  std::vector<epoll_event> events(128);
  Clock::time_point next_sweep = Clock::now();
  while (!stopping_.load()) {
    const int n = ::epoll_wait(epoll_fd_, events.data(), static_cast<int>(events.size()), kPollMs);
    for (int i = 0; i < n; ++i) {
      const int fd = events[i].data.fd;
      if (fd == listen_fd_) {
        accept_all();
      } else if (fd == wake_fd_) {
        std::uint64_t count = 0;
        [[maybe_unused]] const ssize_t r = ::read(wake_fd_, &count, sizeof count);
        take_returned();
      } else {
        const auto it = conns_.find(fd);
        if (it == conns_.end() || it->second->state == State::Busy) continue;
        if (it->second->state == State::Writing) {
          on_writable(*it->second);
        } else {
          on_readable(*it->second);
        }
      }
    }
    const Clock::time_point now = Clock::now();
    if (now >= next_sweep) {
      sweep(now);
      next_sweep = now + std::chrono::milliseconds(kPollMs);
      if (accept_paused_) {
        accept_paused_ = false;
        epoll_event ev{};
        ev.events = EPOLLIN;
        ev.data.fd = listen_fd_;
        ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, listen_fd_, &ev);
      }
    }
  }
  // Stop accepting; requests in flight finish on the workers (stop() joins them).
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, listen_fd_, nullptr);
  std::vector<int> idle;
  for (auto& [fd, c] : conns_) {
    if (c->state != State::Busy) idle.push_back(fd);
  }
  for (int fd : idle) close_conn(fd);
}

void HttpServer::Front::accept_all() {
  for (;;) {
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno == EINTR || errno == ECONNABORTED) continue;
      if (errno == EMFILE || errno == ENFILE) {
        // The listening socket stays readable: without a pause this would spin.
        const Clock::time_point now = Clock::now();
        if (now - last_fd_warning_ > std::chrono::seconds(10)) {
          spdlog::warn("http: out of file descriptors; new connections wait in the backlog");
          last_fd_warning_ = now;
        }
        ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, listen_fd_, nullptr);
        accept_paused_ = true;
      }
      return;
    }
    int yes = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
    auto c = std::make_unique<Conn>();
    c->fd = fd;
    c->peer = peer_of(fd);
    c->deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                     std::chrono::duration<double>(config_.header_timeout_seconds));
    Conn& conn = *c;
    conns_[fd] = std::move(c);
    if (static_cast<int>(conns_.size()) > std::max(1, config_.max_connections)) {
      refuse(conn, {503, "the server has " + std::to_string(config_.max_connections) +
                             " connections open (--max-connections); try again later"});
      continue;
    }
    epoll_event ev{};
    ev.events = EPOLLIN | EPOLLRDHUP;
    ev.data.fd = fd;
    ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, fd, &ev);
  }
}

void HttpServer::Front::on_readable(Conn& c) {
  char buf[65536];
  std::size_t got = 0;
  bool eof = false;
  while (got < kReadPerEvent) {
    const ssize_t n = ::recv(c.fd, buf, sizeof buf, 0);
    if (n > 0) {
      got += static_cast<std::size_t>(n);
      if (c.state != State::Drain) c.in.append(buf, static_cast<std::size_t>(n));
      // Head bytes are bounded here; body bytes are consumed (and bounded) by advance().
      if (c.state == State::Body || c.in.size() > config_.max_header_bytes + sizeof buf) break;
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
    eof = true;  // orderly close or a reset
    break;
  }
  if (c.state == State::Drain) {
    if (eof) close_conn(c.fd);
    return;
  }
  const int fd = c.fd;
  if (!advance(c)) return;
  if (eof && conns_.count(fd) && conns_[fd]->state != State::Busy) close_conn(fd);
}

bool HttpServer::Front::advance(Conn& c) {
  const auto after = [](double seconds) {
    return Clock::now() +
           std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  };
  if (c.state == State::Idle) {
    // Empty lines before a request line are ignored (RFC 9112 section 2.2).
    const std::size_t start = c.in.find_first_not_of("\r\n");
    if (start == std::string::npos) {
      c.in.clear();
      return true;
    }
    c.in.erase(0, start);
    c.state = State::Head;
    c.deadline = after(config_.header_timeout_seconds);
  }
  if (c.state == State::Head) {
    const std::size_t end = c.in.find("\r\n\r\n");
    if (end == std::string::npos || end + 4 > config_.max_header_bytes) {
      const std::size_t line = c.in.find("\r\n");
      if ((line == std::string::npos ? c.in.size() : line) > kMaxTargetBytes + 32) {
        refuse(c, {414, "the request line is longer than " + std::to_string(kMaxTargetBytes) +
                             " bytes"});
        return false;
      }
      if (c.in.size() > config_.max_header_bytes) {
        refuse(c, {431, "the request head is larger than " +
                            std::to_string(config_.max_header_bytes) + " bytes"});
        return false;
      }
      return true;
    }
    if (tunnels_.enabled() && is_ws_upgrade(c.in.substr(0, end + 2))) {
      // Host and Origin are checked by the WebSocket listener's own validation.
      tunnel(c);
      return false;
    }
    if (std::optional<FrontError> e = parse_head(c, end)) {
      refuse(c, *e);
      return false;
    }
    c.in.erase(0, end + 4);
    c.state = State::Body;
    c.deadline = after(config_.body_timeout_seconds);
  }
  if (c.state == State::Body) {
    if (std::optional<FrontError> e = consume_body(c)) {
      refuse(c, *e);
      return false;
    }
    const bool complete = c.chunked ? false : c.body_left == 0;
    if (!complete && c.expect_continue) {
      c.expect_continue = false;
      static const char kContinue[] = "HTTP/1.1 100 Continue\r\n\r\n";
      [[maybe_unused]] const ssize_t n =
          ::send(c.fd, kContinue, sizeof kContinue - 1, MSG_NOSIGNAL);
    }
    if (complete) dispatch(c);
  }
  return true;
}

std::optional<FrontError> HttpServer::Front::parse_head(Conn& c, std::size_t end) {
  std::vector<std::string> lines;
  for (std::size_t pos = 0; pos <= end;) {
    const std::size_t eol = c.in.find("\r\n", pos);
    lines.push_back(c.in.substr(pos, eol - pos));
    pos = eol + 2;
  }
  const std::string& request_line = lines[0];
  const std::size_t sp1 = request_line.find(' ');
  const std::size_t sp2 = sp1 == std::string::npos ? sp1 : request_line.find(' ', sp1 + 1);
  if (sp2 == std::string::npos || request_line.find(' ', sp2 + 1) != std::string::npos ||
      sp1 == 0 || sp2 == sp1 + 1) {
    return FrontError{400, "the request line is not 'METHOD TARGET HTTP/1.x'"};
  }
  const std::string version = request_line.substr(sp2 + 1);
  if (version != "HTTP/1.1" && version != "HTTP/1.0") {
    return FrontError{version.rfind("HTTP/", 0) == 0 ? 505 : 400,
                      "only HTTP/1.0 and HTTP/1.1 are served"};
  }
  if (sp2 - sp1 - 1 > kMaxTargetBytes) {
    return FrontError{414, "the request target is longer than " +
                               std::to_string(kMaxTargetBytes) + " bytes"};
  }
  if (static_cast<int>(lines.size()) - 1 > config_.max_headers) {
    return FrontError{431, "the request has " + std::to_string(lines.size() - 1) +
                               " header fields; at most " + std::to_string(config_.max_headers) +
                               " are accepted"};
  }
  std::string head = request_line + "\r\n";
  std::optional<std::string> length;
  std::string transfer_encoding;
  std::string connection;
  int ranges = 0;
  bool multi_range = false;
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const std::string& line = lines[i];
    if (line.empty()) continue;
    if (line.size() > CPPHTTPLIB_HEADER_MAX_LENGTH) {
      return FrontError{431, "header line " + std::to_string(i) + " is longer than " +
                                 std::to_string(CPPHTTPLIB_HEADER_MAX_LENGTH) + " bytes"};
    }
    if (line[0] == ' ' || line[0] == '\t') {
      return FrontError{400, "header line " + std::to_string(i) +
                                 ": folded header lines are not accepted"};
    }
    const std::size_t colon = line.find(':');
    if (colon == std::string::npos || colon == 0) {
      return FrontError{400, "header line " + std::to_string(i) + ": expected 'Name: value'"};
    }
    const std::string name = lower(line.substr(0, colon));
    for (unsigned char ch : name) {
      if (ch <= ' ' || ch >= 127 || std::strchr("\"(),/:;<=>?@[\\]{}", ch)) {
        return FrontError{400, "header line " + std::to_string(i) +
                                   ": the field name is not a token"};
      }
    }
    const std::string value = trim(line.substr(colon + 1));
    if (name == "content-length") {
      // "n" or a list of the same n (RFC 9110 section 8.6); anything else is refused, since two
      // parsers reading different lengths is how requests are smuggled.
      std::size_t from = 0;
      for (;;) {
        const std::size_t comma = value.find(',', from);
        const std::string one = trim(value.substr(from, comma - from));
        if (one.empty() || one.size() > 18 ||
            one.find_first_not_of("0123456789") != std::string::npos) {
          return FrontError{400, "Content-Length: expected a decimal byte count, got '" +
                                     value + "'"};
        }
        if (length && *length != one) {
          return FrontError{400, "conflicting Content-Length values " + *length + " and " + one};
        }
        length = one;
        if (comma == std::string::npos) break;
        from = comma + 1;
      }
      continue;
    }
    if (name == "transfer-encoding") {
      transfer_encoding += (transfer_encoding.empty() ? "" : ",") + lower(value);
      continue;
    }
    if (name == "expect") {
      if (lower(value) != "100-continue") {
        return FrontError{417, "Expect: only 100-continue is supported"};
      }
      c.expect_continue = version == "HTTP/1.1";
      continue;
    }
    if (name == "connection") connection += "," + lower(value);
    if (name == "range") {
      ++ranges;
      if (value.find(',') != std::string::npos) multi_range = true;
      if (multi_range || ranges > 1) continue;
    }
    if (name == "keep-alive" || name == "upgrade" || name == "te" || name == "trailer") continue;
    head += line + "\r\n";
  }
  if (multi_range || ranges > 1) {
    // httplib would assemble every range in memory (a multipart body many times the file):
    // the whole representation is sent once instead, as RFC 9110 section 14.2 allows.
    std::string kept;
    std::size_t pos = 0;
    for (;;) {
      const std::size_t eol = head.find("\r\n", pos);
      if (eol == std::string::npos) break;
      const std::string line = head.substr(pos, eol - pos);
      if (lower(line.substr(0, 6)) != "range:") kept += line + "\r\n";
      pos = eol + 2;
    }
    head = kept;
    spdlog::info("http: {} asked for several ranges; the whole body is sent once", c.peer);
  }
  c.chunked = false;
  c.body_left = 0;
  if (!transfer_encoding.empty()) {
    if (length) {
      return FrontError{400, "a request may not carry both Content-Length and Transfer-Encoding"};
    }
    if (version != "HTTP/1.1") {
      return FrontError{400, "Transfer-Encoding needs HTTP/1.1"};
    }
    if (transfer_encoding != "chunked") {
      return FrontError{501, "Transfer-Encoding: only chunked is supported, got '" +
                                 transfer_encoding + "'"};
    }
    c.chunked = true;
    c.chunk = Chunk::Size;
    c.chunk_left = 0;
    c.trailer_bytes = 0;
  } else if (length) {
    const unsigned long long n = std::stoull(*length);
    if (n > config_.max_message_bytes) {
      return FrontError{413, "the body has " + *length + " bytes; this server accepts at most " +
                                 std::to_string(config_.max_message_bytes) +
                                 " (--max-message-bytes)"};
    }
    c.body_left = static_cast<std::size_t>(n);
    c.body.reserve(c.body_left);
  }
  c.head = std::move(head);
  c.close_after = connection.find("close") != std::string::npos ||
                  (version == "HTTP/1.0" && connection.find("keep-alive") == std::string::npos);
  const std::string method = request_line.substr(0, sp1);
  c.needs_length = c.chunked || length || method == "POST" || method == "PUT" ||
                   method == "PATCH" || method == "DELETE";
  return std::nullopt;
}

std::optional<FrontError> HttpServer::Front::consume_body(Conn& c) {
  const std::size_t limit = config_.max_message_bytes;
  const FrontError too_large{413, "the body is larger than " + std::to_string(limit) +
                                      " bytes (--max-message-bytes)"};
  if (!c.chunked) {
    const std::size_t n = std::min(c.body_left, c.in.size());
    c.body.append(c.in, 0, n);
    c.in.erase(0, n);
    c.body_left -= n;
    return std::nullopt;
  }
  std::size_t pos = 0;
  std::optional<FrontError> error;
  bool done = false;
  while (!done && !error && pos < c.in.size()) {
    switch (c.chunk) {
      case Chunk::Size: {
        const std::size_t eol = c.in.find("\r\n", pos);
        if (eol == std::string::npos) {
          if (c.in.size() - pos > kMaxChunkLineBytes) {
            error = FrontError{400, "a chunk-size line is longer than 1024 bytes"};
          }
          goto out;
        }
        const std::string line = c.in.substr(pos, eol - pos);
        const std::string digits = trim(line.substr(0, line.find(';')));
        if (digits.empty() || digits.size() > 15 ||
            digits.find_first_not_of("0123456789abcdefABCDEF") != std::string::npos) {
          error = FrontError{400, "a chunk size is not a hexadecimal number: '" +
                                      line.substr(0, 40) + "'"};
          break;
        }
        c.chunk_left = static_cast<std::size_t>(std::stoull(digits, nullptr, 16));
        pos = eol + 2;
        if (c.chunk_left > limit || c.body.size() + c.chunk_left > limit) {
          error = too_large;
          break;
        }
        c.chunk = c.chunk_left == 0 ? Chunk::Trailer : Chunk::Data;
        break;
      }
      case Chunk::Data: {
        const std::size_t n = std::min(c.chunk_left, c.in.size() - pos);
        c.body.append(c.in, pos, n);
        pos += n;
        c.chunk_left -= n;
        if (c.chunk_left == 0) c.chunk = Chunk::DataEnd;
        break;
      }
      case Chunk::DataEnd: {
        if (c.in.size() - pos < 2) goto out;
        if (c.in.compare(pos, 2, "\r\n") != 0) {
          error = FrontError{400, "a chunk's data is not followed by CRLF"};
          break;
        }
        pos += 2;
        c.chunk = Chunk::Size;
        break;
      }
      case Chunk::Trailer: {
        const std::size_t eol = c.in.find("\r\n", pos);
        if (eol == std::string::npos) {
          if (c.trailer_bytes + (c.in.size() - pos) > config_.max_header_bytes) {
            error = FrontError{431, "the chunked body's trailer is too large"};
          }
          goto out;
        }
        c.trailer_bytes += eol - pos + 2;
        if (c.trailer_bytes > config_.max_header_bytes) {
          error = FrontError{431, "the chunked body's trailer is too large"};
          break;
        }
        const bool last = eol == pos;
        pos = eol + 2;
        if (last) done = true;  // trailer fields are read and dropped
        break;
      }
    }
  }
out:
  c.in.erase(0, pos);
  if (error) return error;
  if (done) {
    // httplib sees a plain body with its length.
    c.chunked = false;
    c.body_left = 0;
  }
  return std::nullopt;
}

void HttpServer::Front::refuse(Conn& c, const FrontError& e) {
  spdlog::info("http: {} refused with {}: {}", c.peer, e.status, e.message);
  const HttpResponse body = error_response(e.status, {error_code_of(e.status), e.message, ""});
  std::string out = "HTTP/1.1 " + std::to_string(e.status) + " " + status_text(e.status) +
                    "\r\nContent-Type: application/json\r\nContent-Length: " +
                    std::to_string(body.body.size()) + "\r\nConnection: close\r\n\r\n" +
                    body.body;
  // Small enough for the socket buffer of a fresh connection; a client that does not read it
  // loses it.
  [[maybe_unused]] const ssize_t n = ::send(c.fd, out.data(), out.size(), MSG_NOSIGNAL);
  ::shutdown(c.fd, SHUT_WR);
  c.state = State::Drain;
  c.in = std::string();
  c.head = std::string();
  c.body = std::string();
  c.deadline = Clock::now() + kDrainTime;
  epoll_event ev{};
  ev.events = EPOLLIN | EPOLLRDHUP;
  ev.data.fd = c.fd;
  if (::epoll_ctl(epoll_fd_, EPOLL_CTL_MOD, c.fd, &ev) != 0) {
    ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, c.fd, &ev);
  }
}

void HttpServer::Front::dispatch(Conn& c) {
  // httplib reads the body by this length (a chunked body arrives here decoded).
  if (c.needs_length) c.head += "Content-Length: " + std::to_string(c.body.size()) + "\r\n";
  c.head += "\r\n";
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, c.fd, nullptr);
  c.state = State::Busy;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    work_.push_back(&c);
  }
  work_cv_.notify_one();
}

void HttpServer::Front::tunnel(Conn& c) {
  const int fd = c.fd;
  std::string received = std::move(c.in);
  const std::string peer = c.peer;
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, fd, nullptr);
  conns_.erase(fd);  // the descriptor stays open: the tunnel owns it now
  tunnels_.open(fd, std::move(received), peer);
}

void HttpServer::Front::close_conn(int fd) {
  const auto it = conns_.find(fd);
  if (it != conns_.end() && it->second->state == State::Writing) {
    pending_output_.fetch_sub(it->second->out.size());
  }
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_DEL, fd, nullptr);
  ::close(fd);
  conns_.erase(fd);
}

void HttpServer::Front::on_writable(Conn& c) {
  const ssize_t n = send_now(c.fd, c.out.data() + c.out_pos, c.out.size() - c.out_pos);
  if (n < 0) {
    close_conn(c.fd);
    return;
  }
  if (n > 0) {
    c.out_pos += static_cast<std::size_t>(n);
    c.deadline = Clock::now() + std::chrono::milliseconds(kWriteStallMs);
  }
  if (c.out_pos == c.out.size()) finish_writing(c);
}

void HttpServer::Front::finish_writing(Conn& c) {
  pending_output_.fetch_sub(c.out.size());
  c.out = std::string();
  c.out_pos = 0;
  if (!c.keep || stopping_.load()) {
    c.state = State::Idle;
    close_conn(c.fd);
    return;
  }
  c.state = State::Idle;
  c.deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                  std::chrono::duration<double>(config_.keep_alive_seconds));
  epoll_event ev{};
  ev.events = EPOLLIN | EPOLLRDHUP;
  ev.data.fd = c.fd;
  ::epoll_ctl(epoll_fd_, EPOLL_CTL_MOD, c.fd, &ev);
  // A pipelined request may already be waiting in the buffer.
  if (!c.in.empty()) advance(c);
}

void HttpServer::Front::sweep(Clock::time_point now) {
  std::vector<int> expired;
  for (auto& [fd, c] : conns_) {
    if (c->state != State::Busy && now >= c->deadline) expired.push_back(fd);
  }
  for (int fd : expired) {
    Conn& c = *conns_[fd];
    if (c.state == State::Head) {
      refuse(c, {408, "the request head did not arrive within " +
                          std::to_string(static_cast<int>(config_.header_timeout_seconds)) +
                          " s (--header-timeout)"});
    } else if (c.state == State::Body) {
      refuse(c, {408, "the request body did not arrive within " +
                          std::to_string(static_cast<int>(config_.body_timeout_seconds)) +
                          " s (--body-timeout)"});
    } else {
      close_conn(fd);  // idle keep-alive, or a refused connection drained
    }
  }
}

void HttpServer::Front::take_returned() {
  std::vector<Conn*> back;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    back.swap(returned_);
  }
  for (Conn* c : back) {
    if (!c->out.empty()) {
      // The client did not take the whole response at once: the rest goes out from here as
      // it reads, with no thread waiting for it.
      c->state = State::Writing;
      c->deadline = Clock::now() + std::chrono::milliseconds(kWriteStallMs);
      epoll_event ev{};
      ev.events = EPOLLOUT;  // not EPOLLRDHUP: a half-closed reader would make it spin
      ev.data.fd = c->fd;
      ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, c->fd, &ev);
      continue;
    }
    if (!c->keep || stopping_.load()) {
      close_conn(c->fd);
      continue;
    }
    c->state = State::Idle;
    c->deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                     std::chrono::duration<double>(config_.keep_alive_seconds));
    epoll_event ev{};
    ev.events = EPOLLIN | EPOLLRDHUP;
    ev.data.fd = c->fd;
    ::epoll_ctl(epoll_fd_, EPOLL_CTL_ADD, c->fd, &ev);
    // A pipelined request may already be waiting in the buffer.
    if (!c->in.empty()) advance(*c);
  }
}

void HttpServer::Front::worker_main() {
  for (;;) {
    Conn* c = nullptr;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      work_cv_.wait(lock, [&] { return workers_stop_ || !work_.empty(); });
      if (work_.empty()) return;  // stopping, and nothing left to serve
      c = work_.front();
      work_.pop_front();
    }
    serve(*c);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      returned_.push_back(c);
    }
    wake();
  }
}

void HttpServer::Front::serve(Conn& c) {
  bool connection_closed = false;
  const bool close_connection =
      stopping_.load() || c.close_after || c.served + 1 >= kMaxRequestsPerConnection;
  MemoryStream stream(c.fd, c.head, c.body);
  bool ok = false;
  try {
    ok = routes_.process_request(stream, close_connection, connection_closed, nullptr);
  } catch (const std::exception& e) {
    spdlog::error("http: {} request failed: {}", c.peer, e.what());
  }
  ++c.served;
  c.head = std::string();
  c.body = std::string();
  c.keep = ok && !connection_closed && !close_connection;
  std::string out = stream.take_output();
  const ssize_t sent = send_now(c.fd, out.data(), out.size());
  if (sent < 0) {
    c.keep = false;
    return;
  }
  const std::size_t rest = out.size() - static_cast<std::size_t>(sent);
  if (rest == 0) return;
  if (pending_output_.fetch_add(rest) + rest <= kMaxPendingOutput) {
    out.erase(0, static_cast<std::size_t>(sent));
    c.out = std::move(out);
    c.out_pos = 0;
    return;
  }
  // Over the budget: this worker waits for the client itself.
  pending_output_.fetch_sub(rest);
  if (!send_all(c.fd, out.data() + sent, rest, kWriteStallMs)) c.keep = false;
}

HttpServer::HttpServer(const ServerConfig& config, const Api& api)
    : config_(config), api_(api) {
  auto routes = std::make_unique<Routes>();
  Routes& svr = *routes;
  svr.set_payload_max_length(config_.max_message_bytes);
  svr.set_keep_alive_max_count(kMaxRequestsPerConnection);
  svr.set_keep_alive_timeout(static_cast<time_t>(std::max(1.0, config_.keep_alive_seconds)));

  if (!config_.web_dir.empty()) {
    std::error_code ec;
    if (std::filesystem::is_directory(config_.web_dir, ec)) {
      svr.set_mount_point("/", config_.web_dir.string());
    } else {
      spdlog::warn("http: web directory {} does not exist; serving the API index at /",
                   config_.web_dir.string());
    }
  }
  // httplib compresses every "text/..." response on the fly, with brotli when the browser
  // accepts it: three.js (1.5 MB) then takes seconds per request. "application/javascript" with
  // a charset is outside httplib's compressible list, so scripts go out as they are (a valid
  // module MIME type), and the rarely changing npm files are cached by the browser.
  svr.set_file_extension_and_mimetype_mapping("mjs", "application/javascript; charset=utf-8");
  svr.set_file_extension_and_mimetype_mapping("js", "application/javascript; charset=utf-8");
  svr.set_file_request_handler([](const httplib::Request& req, httplib::Response& res) {
    const bool vendored = req.path.rfind("/node_modules/", 0) == 0;
    res.set_header("Cache-Control", vendored ? "public, max-age=86400" : "no-cache");
  });
  svr.set_file_extension_and_mimetype_mapping("wasm", "application/wasm");
  svr.set_file_extension_and_mimetype_mapping("glb", "model/gltf-binary");
  svr.set_file_extension_and_mimetype_mapping("map", "application/json");

  svr.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    res.set_header("X-Request-Id", "h" + std::to_string(next_request_.fetch_add(1)));
    if (!policy_) return httplib::Server::HandlerResponse::Unhandled;
    // A foreign name for a loopback address is DNS rebinding: a page on evil.example whose
    // name now points at 127.0.0.1.
    const std::string host = req.get_header_value("Host");
    if (!policy_->host_allowed(host)) {
      spdlog::warn("http: refused {} {} for Host '{}'", req.method, req.path, host);
      const HttpResponse body = error_response(
          403, {"forbidden_host",
                "this server does not answer to the host name '" + host +
                    "' (name it with --public-url or --allow-origin)",
                ""});
      write_response(body, res);
      return httplib::Server::HandlerResponse::Handled;
    }
    // Pages elsewhere may not change anything here (browsers send Origin on such requests).
    const bool safe = req.method == "GET" || req.method == "HEAD" || req.method == "OPTIONS";
    const std::string origin = req.get_header_value("Origin");
    if (!safe && !policy_->origin_allowed(origin)) {
      spdlog::warn("http: refused {} {} from Origin '{}'", req.method, req.path, origin);
      write_response(error_response(403, {"forbidden_origin",
                                          "pages from '" + origin + "' may not use this API",
                                          ""}),
                     res);
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  const auto dispatch = [this](const httplib::Request& req, httplib::Response& res) {
    const auto start = std::chrono::steady_clock::now();
    write_response(api_.handle(to_request(req)), res);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
            .count();
    char timing[48];
    std::snprintf(timing, sizeof timing, "app;dur=%.2f", ms);
    res.set_header("Server-Timing", timing);
  };
  const httplib::Server::Handler handler = dispatch;
  svr.Get(".*", handler);
  svr.Post(".*", handler);
  svr.Put(".*", handler);
  svr.Patch(".*", handler);
  svr.Delete(".*", handler);
  svr.Options(".*", handler);
  // Failures httplib detects itself (413 over the body limit, 400 on a broken request line)
  // arrive without a body: give them the protocol's error body too.
  svr.set_error_handler(httplib::Server::HandlerWithResponse(
      [](const httplib::Request&, httplib::Response& res) {
    if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
    const std::string code = res.status == 413 ? "too_large"
                             : res.status == 404 ? "not_found"
                                                 : "invalid_input";
    const HttpResponse body = error_response(res.status, {code, reason_phrase(res.status), ""});
    res.set_content(body.body, body.content_type.c_str());
    return httplib::Server::HandlerResponse::Handled;
  }));
  svr.set_exception_handler([](const httplib::Request&, httplib::Response& res,
                               std::exception_ptr) {
    const HttpResponse body = error_response(500, {"internal", "internal error", ""});
    res.status = 500;
    res.set_content(body.body, body.content_type.c_str());
  });
  svr.set_logger([](const httplib::Request& req, const httplib::Response& res) {
    const std::string timing = header(res, "Server-Timing");
    spdlog::info("http {} {} {} {} {} B{}{}", header(res, "X-Request-Id"), req.method, req.path,
                 res.status, res.body.size(), timing.empty() ? "" : " ", timing);
  });
  routes_ = std::move(routes);
  tunnels_ = std::make_unique<WsTunnels>();
  front_ = std::make_unique<Front>(config_, svr, *tunnels_);
}

HttpServer::~HttpServer() {
  stop();
  close_tunnels();
}

void HttpServer::set_ws_target(const std::string& host, int port) {
  tunnels_->set_target(host, port);
}

void HttpServer::close_tunnels() {
  if (tunnels_) tunnels_->close_all();
}

int HttpServer::open_tunnels() const { return tunnels_ ? tunnels_->open_count() : 0; }

int HttpServer::bind() { return front_->bind(); }

void HttpServer::start() { front_->start(); }

void HttpServer::stop() {
  if (front_) front_->stop();
}

}  // namespace plateau::server
