// The HTTP front (server/src/http_server.cpp) in-process with short limits: keep-alive and
// pipelining still work through it, and each deadline and cap answers as documented.
#include "server/server_harness.hpp"

#include <doctest/doctest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <thread>
#include <vector>

namespace {

using namespace plateau::test;

class Conn {
 public:
  explicit Conn(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  }
  ~Conn() { ::close(fd_); }
  void send(const std::string& bytes) {
    REQUIRE(::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) ==
            static_cast<ssize_t>(bytes.size()));
  }
  // Everything that arrives until `count` responses are complete (by Content-Length), the
  // connection closes or `timeout` passes; `closed` tells whether it closed.
  std::vector<std::string> read(int count, std::chrono::milliseconds timeout = 10s) {
    std::vector<std::string> out;
    const Clock::time_point deadline = Clock::now() + timeout;
    while (static_cast<int>(out.size()) < count && Clock::now() < deadline) {
      const std::size_t end = in_.find("\r\n\r\n");
      if (end != std::string::npos) {
        const std::size_t cl = in_.find("Content-Length: ");
        const std::size_t length =
            cl != std::string::npos && cl < end ? std::stoul(in_.substr(cl + 16)) : 0;
        if (in_.size() >= end + 4 + length) {
          out.push_back(in_.substr(0, end + 4 + length));
          in_.erase(0, end + 4 + length);
          continue;
        }
      }
      if (!fill(deadline)) break;
    }
    return out;
  }
  // True when the server closes the connection within `timeout`.
  bool closes_within(std::chrono::milliseconds timeout) {
    const Clock::time_point deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      if (!fill(deadline)) return closed_;
    }
    return false;
  }
  const std::string& pending() const { return in_; }

 private:
  bool fill(Clock::time_point deadline) {
    pollfd p{fd_, POLLIN, 0};
    const int wait = static_cast<int>(std::max<long>(
        1, std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count()));
    if (::poll(&p, 1, wait) <= 0) return false;
    char buf[8192];
    const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
    if (n <= 0) {
      closed_ = true;
      return false;
    }
    in_.append(buf, static_cast<std::size_t>(n));
    return true;
  }
  int fd_ = -1;
  std::string in_;
  bool closed_ = false;
};

const std::string kHealth = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";

int status_of(const std::string& response) {
  return response.size() > 12 ? std::stoi(response.substr(9, 3)) : 0;
}

}  // namespace

TEST_CASE("http front: keep-alive, pipelining and HTTP/1.0 work through the front") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  Conn c(server.http_port());
  // Three requests one after the other on one connection, then two pipelined in one write.
  for (int i = 0; i < 3; ++i) {
    c.send(kHealth);
    const std::vector<std::string> r = c.read(1);
    REQUIRE(r.size() == 1);
    CHECK(status_of(r[0]) == 200);
  }
  c.send(kHealth + "GET /api/v1/config HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  const std::vector<std::string> both = c.read(2);
  REQUIRE(both.size() == 2);
  CHECK(status_of(both[0]) == 200);
  CHECK(both[1].find("websocket_url") != std::string::npos);
  CHECK(c.closes_within(5s));
  // HTTP/1.0 without keep-alive closes after its response.
  Conn old(server.http_port());
  old.send("GET /healthz HTTP/1.0\r\n\r\n");
  CHECK(status_of(old.read(1).at(0)) == 200);
  CHECK(old.closes_within(5s));
}

TEST_CASE("http front: each deadline answers as documented") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.header_timeout_seconds = 0.5;
  config.body_timeout_seconds = 0.5;
  config.keep_alive_seconds = 0.5;
  TestServer server(config);
  SUBCASE("an incomplete head gets 408") {
    Conn c(server.http_port());
    c.send("GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n");
    const std::vector<std::string> r = c.read(1, 5s);
    REQUIRE(r.size() == 1);
    CHECK(status_of(r[0]) == 408);
    CHECK(r[0].find("--header-timeout") != std::string::npos);
  }
  SUBCASE("an incomplete body gets 408") {
    Conn c(server.http_port());
    c.send("POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 100\r\n\r\n{");
    const std::vector<std::string> r = c.read(1, 5s);
    REQUIRE(r.size() == 1);
    CHECK(status_of(r[0]) == 408);
    CHECK(r[0].find("--body-timeout") != std::string::npos);
  }
  SUBCASE("an idle keep-alive connection is closed") {
    Conn c(server.http_port());
    c.send(kHealth);
    REQUIRE(c.read(1).size() == 1);
    const Clock::time_point t0 = Clock::now();
    CHECK(c.closes_within(5s));
    CHECK(Clock::now() - t0 >= 300ms);
  }
}

TEST_CASE("http front: connections over --max-connections get 503") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.max_connections = 4;
  TestServer server(config);
  std::vector<std::unique_ptr<Conn>> held;
  for (int i = 0; i < 4; ++i) held.push_back(std::make_unique<Conn>(server.http_port()));
  // Let the front accept them.
  held[0]->send(kHealth);
  REQUIRE(held[0]->read(1).size() == 1);
  Conn extra(server.http_port());
  extra.send(kHealth);
  const std::vector<std::string> r = extra.read(1, 5s);
  REQUIRE(r.size() == 1);
  CHECK(status_of(r[0]) == 503);
  held.clear();
  // Once they are gone there is room again.
  CHECK(wait_until([&] {
    Conn c(server.http_port());
    c.send(kHealth);
    const std::vector<std::string> ok = c.read(1, 2s);
    return ok.size() == 1 && status_of(ok[0]) == 200;
  }));
}

TEST_CASE("http front: clients that do not read their responses hold no worker") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.http_threads = 2;
  config.web_dir = dir / "web";
  std::filesystem::create_directories(config.web_dir);
  write_file(config.web_dir / "big.bin", std::string(std::size_t{8} << 20, 'x'));
  TestServer server(config);
  // Six clients ask for 8 MiB each and never read: far more than the socket buffers hold.
  std::vector<std::unique_ptr<Conn>> stalled;
  for (int i = 0; i < 6; ++i) {
    stalled.push_back(std::make_unique<Conn>(server.http_port()));
    stalled.back()->send("GET /big.bin HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
  }
  std::this_thread::sleep_for(500ms);
  for (int i = 0; i < 5; ++i) {
    const Clock::time_point t0 = Clock::now();
    Conn c(server.http_port());
    c.send(kHealth);
    const std::vector<std::string> r = c.read(1, 5s);
    const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - t0);
    CAPTURE(ms.count());
    REQUIRE(r.size() == 1);
    CHECK(status_of(r[0]) == 200);
    CHECK(ms < 2s);
  }
  // A stalled client that starts reading gets its whole response.
  const std::vector<std::string> big = stalled[0]->read(1, 20s);
  REQUIRE(big.size() == 1);
  CHECK(big[0].size() > (std::size_t{8} << 20));
}
