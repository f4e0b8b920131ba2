#include "ws_tunnel.hpp"

#include "socket_io.hpp"

#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>

namespace plateau::server {
namespace {

// Kernel buffers on both legs of a tunnel: small, so a client that reads slowly fills them
// soon and the WebSocket listener sees its own queue grow; the session then skips frames
// (latest-frame mailbox) instead of bytes piling up in the kernel.
constexpr int kSocketBuffer = 64 * 1024;  // Linux doubles it for its bookkeeping
constexpr int kPollMs = 200;
constexpr int kGatewayStallMs = 2000;  // the 502 answer to a client that does not read
constexpr std::size_t kChunk = 32 * 1024;

std::string lower(std::string s) {
  for (char& ch : s) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return s;
}

std::string trim(const std::string& s) {
  const std::size_t a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  const std::size_t b = s.find_last_not_of(" \t");
  return s.substr(a, b - a + 1);
}

int connect_to(const std::string& host, int port) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* list = nullptr;
  if (::getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &list) != 0) return -1;
  int fd = -1;
  for (const addrinfo* a = list; a && fd < 0; a = a->ai_next) {
    fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    const int size = kSocketBuffer;
    ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &size, sizeof size);
    ::setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &size, sizeof size);
    if (::connect(fd, a->ai_addr, a->ai_addrlen) != 0) {
      ::close(fd);
      fd = -1;
    }
  }
  ::freeaddrinfo(list);
  if (fd >= 0) {
    int yes = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
  }
  return fd;
}

void set_nonblocking(int fd) {
  const int flags = ::fcntl(fd, F_GETFL, 0);
  if (flags >= 0) ::fcntl(fd, F_SETFL, flags | O_NONBLOCK);
}

// One direction of a tunnel: bytes read from `from`, not yet written to `to`.
struct Leg {
  int from;
  int to;
  std::string buffer;
  std::size_t pos = 0;
  bool eof = false;      // `from` ended
  bool shut = false;     // `to` was shut down for writing after the eof
  bool pending() const { return pos < buffer.size(); }
};

}  // namespace

bool is_ws_upgrade(const std::string& head) {
  const std::size_t eol = head.find("\r\n");
  const std::string line = head.substr(0, eol);
  if (line.rfind("GET ", 0) != 0) return false;
  const std::size_t sp = line.find(' ', 4);
  if (sp == std::string::npos) return false;
  const std::string target = line.substr(4, sp - 4);
  if (target != "/ws" && target.rfind("/ws?", 0) != 0 && target != "/ws/") return false;
  bool upgrade = false;
  for (std::size_t pos = eol == std::string::npos ? head.size() : eol + 2; pos < head.size();) {
    std::size_t end = head.find("\r\n", pos);
    if (end == std::string::npos) end = head.size();
    const std::string field = head.substr(pos, end - pos);
    pos = end + 2;
    const std::size_t colon = field.find(':');
    if (colon == std::string::npos) continue;
    if (lower(trim(field.substr(0, colon))) == "upgrade" &&
        lower(trim(field.substr(colon + 1))).find("websocket") != std::string::npos) {
      upgrade = true;
    }
  }
  return upgrade;
}

WsTunnels::~WsTunnels() { close_all(); }

void WsTunnels::set_target(const std::string& host, int port) {
  std::lock_guard<std::mutex> lock(mutex_);
  host_ = host == "0.0.0.0" || host.empty() ? "127.0.0.1" : host == "::" ? "::1" : host;
  port_.store(port);
}

int WsTunnels::open_count() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(std::count_if(tunnels_.begin(), tunnels_.end(),
                                        [](const auto& t) { return !t->done.load(); }));
}

void WsTunnels::reap_locked() {
  for (auto it = tunnels_.begin(); it != tunnels_.end();) {
    if ((*it)->done.load()) {
      if ((*it)->thread.joinable()) (*it)->thread.join();
      it = tunnels_.erase(it);
    } else {
      ++it;
    }
  }
}

void WsTunnels::open(int fd, std::string received, const std::string& peer) {
  std::lock_guard<std::mutex> lock(mutex_);
  reap_locked();
  if (closing_.load()) {
    ::close(fd);
    return;
  }
  auto t = std::make_unique<Tunnel>();
  t->client = fd;
  Tunnel& ref = *t;
  tunnels_.push_back(std::move(t));
  ref.thread = std::thread([this, &ref, received = std::move(received), peer]() mutable {
    run(ref, std::move(received), std::move(peer));
  });
}

void WsTunnels::close_all() {
  closing_.store(true);
  std::list<std::unique_ptr<Tunnel>> all;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    all.swap(tunnels_);
  }
  for (auto& t : all) {
    // Wakes the tunnel's poll; it closes both sockets itself.
    ::shutdown(t->client, SHUT_RDWR);
    const int up = t->upstream.load();
    if (up >= 0) ::shutdown(up, SHUT_RDWR);
  }
  for (auto& t : all) {
    if (t->thread.joinable()) t->thread.join();
  }
}

void WsTunnels::run(Tunnel& t, std::string received, std::string peer) {
  std::string host;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    host = host_;
  }
  const int client = t.client;
  {
    const int size = kSocketBuffer;
    ::setsockopt(client, SOL_SOCKET, SO_SNDBUF, &size, sizeof size);
  }
  const int upstream = closing_.load() ? -1 : connect_to(host, port_.load());
  if (upstream < 0) {
    spdlog::warn("http: /ws from {}: the WebSocket listener at {}:{} is not reachable", peer, host,
                 port_.load());
    static const char kBadGateway[] =
        "HTTP/1.1 502 Bad Gateway\r\nContent-Type: application/json\r\nContent-Length: 84\r\n"
        "Connection: close\r\n\r\n"
        "{\"code\":\"unavailable\",\"message\":\"the WebSocket listener is not reachable\",\"pointer\":\"\"}";
    send_all(client, kBadGateway, sizeof kBadGateway - 1, kGatewayStallMs);
    ::close(client);
    t.done.store(true);
    return;
  }
  t.upstream.store(upstream);
  spdlog::debug("http: /ws from {} tunnelled to {}:{}", peer, host, port_.load());
  set_nonblocking(client);
  set_nonblocking(upstream);
  Leg up{client, upstream, std::move(received)};
  Leg down{upstream, client, {}};
  bool failed = closing_.load();
  while (!failed) {
    // A leg reads only when its buffer is empty: a slow reader holds its writer back.
    pollfd p[2] = {{client, 0, 0}, {upstream, 0, 0}};
    if (up.pending()) p[1].events |= POLLOUT; else if (!up.eof) p[0].events |= POLLIN;
    if (down.pending()) p[0].events |= POLLOUT; else if (!down.eof) p[1].events |= POLLIN;
    if (p[0].events == 0 && p[1].events == 0) break;  // both ended and drained
    const int n = ::poll(p, 2, kPollMs);
    if (n < 0 && errno != EINTR) break;
    if (closing_.load()) break;
    if (n <= 0) continue;
    for (Leg* leg : {&up, &down}) {
      const pollfd& in = leg->from == client ? p[0] : p[1];
      const pollfd& out = leg->to == client ? p[0] : p[1];
      if (leg->pending() && (out.revents & (POLLOUT | POLLERR | POLLHUP))) {
        const ssize_t w = ::send(leg->to, leg->buffer.data() + leg->pos,
                                 leg->buffer.size() - leg->pos, MSG_NOSIGNAL);
        if (w > 0) {
          leg->pos += static_cast<std::size_t>(w);
          if (!leg->pending()) {
            leg->buffer.clear();
            leg->pos = 0;
          }
        } else if (w < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
          failed = true;
        }
      } else if (!leg->pending() && !leg->eof && (in.revents & (POLLIN | POLLERR | POLLHUP))) {
        leg->buffer.resize(kChunk);
        const ssize_t r = ::recv(leg->from, leg->buffer.data(), kChunk, 0);
        if (r > 0) {
          leg->buffer.resize(static_cast<std::size_t>(r));
        } else {
          leg->buffer.clear();
          if (r == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
            leg->eof = true;
          }
        }
      }
      if (leg->eof && !leg->pending() && !leg->shut) {
        ::shutdown(leg->to, SHUT_WR);
        leg->shut = true;
      }
    }
    // Once one side is gone entirely, the other has nothing more to say to it.
    if (up.eof && down.eof && !up.pending() && !down.pending()) break;
  }
  ::close(upstream);
  ::close(client);
  t.done.store(true);
}

}  // namespace plateau::server
