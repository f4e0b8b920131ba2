// The Origin/Host allow-list (server/src/origin.cpp) and its options: built from the
// configuration only, shared by the Host check and the Origin checks.
#include "plateau/server/cli.hpp"
#include "plateau/server/origin.hpp"
#include "server/server_harness.hpp"

#include <doctest/doctest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <sstream>

namespace {

using plateau::server::normalize_origin;
using plateau::server::OriginPolicy;
using plateau::server::ServerConfig;
using namespace plateau::test;

ServerConfig bound(const std::string& host) {
  ServerConfig c;
  c.host = host;
  return c;
}

// The status of one request with exactly this Host header, to 127.0.0.1:port.
int status_with_host(int port, const std::string& host) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  const std::string request =
      "GET /healthz HTTP/1.1\r\nHost: " + host + "\r\nConnection: close\r\n\r\n";
  REQUIRE(::send(fd, request.data(), request.size(), MSG_NOSIGNAL) ==
          static_cast<ssize_t>(request.size()));
  std::string in;
  char buf[4096];
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 10000) <= 0) break;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    in.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return in.size() > 12 ? std::stoi(in.substr(9, 3)) : 0;
}

}  // namespace

TEST_CASE("origin policy: origins are normalized with their default ports") {
  CHECK(normalize_origin("http://Example.ORG") == "http://example.org:80");
  CHECK(normalize_origin("https://example.org") == "https://example.org:443");
  CHECK(normalize_origin("https://example.org:8443") == "https://example.org:8443");
  CHECK(normalize_origin("http://[::1]:8080") == "http://[::1]:8080");
  for (const char* bad : {"null", "file:///x", "ftp://example.org", "http://", "http://a/b",
                          "http://a:0", "http://a:99999", "http://a:8x", "http://u@a"}) {
    CAPTURE(bad);
    CHECK(normalize_origin(bad).empty());
  }
}

TEST_CASE("origin policy: the default list is this server and localhost, never the Host") {
  const OriginPolicy p(bound("127.0.0.1"), 8080);
  CHECK(p.origin_allowed(""));
  CHECK(p.origin_allowed("http://127.0.0.1:8080"));
  CHECK(p.origin_allowed("http://localhost:5173"));  // local development servers
  CHECK(p.origin_allowed("http://app.localhost:3000"));
  CHECK_FALSE(p.origin_allowed("http://evil.example:8080"));
  CHECK_FALSE(p.origin_allowed("http://127.0.0.1.evil.example:8080"));
  CHECK_FALSE(p.origin_allowed("null"));
  // Host: loopback names and the bind address pass, anything else is DNS rebinding.
  CHECK(p.checks_host());
  CHECK(p.host_allowed(""));
  CHECK(p.host_allowed("127.0.0.1:8080"));
  CHECK(p.host_allowed("LOCALHOST"));
  CHECK(p.host_allowed("[::1]:8080"));
  CHECK_FALSE(p.host_allowed("evil.example:8080"));
  CHECK_FALSE(p.host_allowed("127.0.0.1.evil.example"));
}

TEST_CASE("origin policy: --public-url and --allow-origin feed Origin and Host alike") {
  ServerConfig c = bound("127.0.0.1");
  c.public_url = "https://plateau.example/app/";
  c.allow_origins = {"http://lab.example:9000"};
  const OriginPolicy p(c, 8080);
  CHECK(p.origin_allowed("https://plateau.example"));
  CHECK(p.origin_allowed("https://plateau.example:443"));
  CHECK_FALSE(p.origin_allowed("http://plateau.example"));  // another scheme, another port
  CHECK(p.origin_allowed("http://lab.example:9000"));
  CHECK_FALSE(p.origin_allowed("http://lab.example:9001"));
  CHECK(p.host_allowed("plateau.example"));
  CHECK(p.host_allowed("lab.example:9000"));
  CHECK_FALSE(p.host_allowed("evil.example"));

  // Bound to every address, Host is not checked (the machine has many names); Origin still is.
  const OriginPolicy open(bound("0.0.0.0"), 8080);
  CHECK_FALSE(open.checks_host());
  CHECK(open.host_allowed("anything.example"));
  CHECK_FALSE(open.origin_allowed("http://evil.example:8080"));
  CHECK(open.origin_allowed("http://127.0.0.1:8080"));

  ServerConfig any = bound("127.0.0.1");
  any.allow_origins = {"*"};
  const OriginPolicy star(any, 8080);
  CHECK(star.origin_allowed("https://anywhere.example"));
  CHECK(star.host_allowed("anywhere.example"));
}

TEST_CASE("origin policy: a proxy named by --public-url passes the Host check of a live server") {
  TempDir dir;
  ServerConfig config = test_config(dir.path());
  config.public_url = "https://plateau.example";
  TestServer server(config);
  CHECK(status_with_host(server.http_port(), "plateau.example") == 200);
  CHECK(status_with_host(server.http_port(), "127.0.0.1:" + std::to_string(server.http_port())) ==
        200);
  CHECK(status_with_host(server.http_port(), "evil.example") == 403);
  // The WebSocket handshake applies the same list.
  SessionClient ok(server.ws_url(), "https://plateau.example");
  CHECK(ok.connected());
  plateau::server::WsClient refused;
  CHECK_FALSE(refused.connect(server.ws_url(), "https://evil.example", 10s));
  CHECK(refused.handshake_status() == 403);
}

TEST_CASE("origin policy: serve refuses a malformed --public-url or --allow-origin") {
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"--public-url", "plateau.example"},
        {"--public-url", "ftp://plateau.example/"},
        {"--allow-origin", "https://plateau.example/app"},
        {"--listen-backlog", "5"},
        {"--max-headers", "0"}}) {
    CAPTURE(args[0] + " " + args[1]);
    std::ostringstream out, err;
    CHECK(plateau::server::run_serve(args, out, err) == plateau::server::kExitBadInput);
    CHECK(err.str().find(args[0]) != std::string::npos);
  }
}
