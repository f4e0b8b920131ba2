// One public origin: a WebSocket on /ws of the HTTP port reaches the session listener (a real
// WebSocket client through the HTTP port), with the same Origin and Host checks; the config
// names it; a client that stops reading through it gets fewer frames, not a growing queue;
// stopping the server closes tunnelled sessions with 1001.
#include "server/server_harness.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <string>
#include <thread>

namespace {

using namespace plateau::test;
using nlohmann::json;

std::string ws_path_url(int http_port) {
  return "ws://127.0.0.1:" + std::to_string(http_port) + "/ws";
}

}  // namespace

TEST_CASE("/ws on the HTTP port: a session runs through it, with the Origin check") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  const int port = server.http_port();

  const json config = http_get(port, "/api/v1/config").json();
  CHECK(config["websocket_url"] == ws_path_url(port));
  CHECK(config["websocket_path"] == "/ws");

  SessionClient client(ws_path_url(port), "http://127.0.0.1:" + std::to_string(port));
  REQUIRE(client.connected());
  client.start(catenoid_problem(200));
  const std::optional<WsMessage> done = client.wait_type("done");
  REQUIRE(done);
  const std::vector<std::string> frames = client.frames();
  REQUIRE_FALSE(frames.empty());
  CHECK(check_frame(frames.back()) > 0);
  CHECK(metric(port, "plateau_sessions_opened_total") == 1);

  // A page of another origin is refused on /ws as on the WebSocket port.
  plateau::server::WsClient foreign;
  CHECK_FALSE(foreign.connect(ws_path_url(port), "http://evil.example"));
  CHECK(foreign.handshake_status() == 403);
  // /ws without an Upgrade is an ordinary request: no such resource.
  CHECK(http_get(port, "/ws").status == 404);
  // The WebSocket port itself keeps working.
  SessionClient direct(server.ws_url());
  CHECK(direct.connected());
}

TEST_CASE("/ws: --public-url gives the WebSocket URL and is allowed as Origin") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.public_url = "https://plateau.example/studio/";
  TestServer server(config);
  const json c = http_get(server.http_port(), "/api/v1/config").json();
  CHECK(c["websocket_url"] == "wss://plateau.example/studio/ws");
  SessionClient client(ws_path_url(server.http_port()), "https://plateau.example");
  CHECK(client.connected());
  plateau::server::WsClient other;
  CHECK_FALSE(other.connect(ws_path_url(server.http_port()), "https://other.example"));
  CHECK(other.handshake_status() == 403);
}

TEST_CASE("/ws: a client that stops reading skips frames, and the stream recovers") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.frame_rate = 60;
  TestServer server(config);
  const int port = server.http_port();
  // A client whose kernel takes at most ~64 KB while it does not read (a browser on a slow
  // link looks like this to the server: the TCP window closes).
  RawWs raw(port, 32 * 1024);
  REQUIRE(raw.handshake("", "/ws") == 101);
  json problem = catenoid_problem(1000);
  problem["tolerance"] = 1e-300;
  problem["max_iterations"] = 1000000;
  // Plain frames (about 40 KB each): a few fill the socket buffers between here and the engine.
  REQUIRE(raw.send_text(json{{"protocol", 1},
                             {"type", "start"},
                             {"problem", problem},
                             {"options", {{"frame_format", "glb"}}}}
                            .dump()));
  int frames = 0;
  while (frames < 3) {
    const RawWs::Frame f = raw.read_frame();
    REQUIRE(f.opcode >= 0);
    if (f.opcode == 0x2) ++frames;
  }
  const double skipped = metric(port, "plateau_frames_skipped_total");
  const double sent = metric(port, "plateau_frames_sent_total");
  std::this_thread::sleep_for(std::chrono::seconds(2));  // not reading
  const double skipped_after = metric(port, "plateau_frames_skipped_total");
  const double sent_after = metric(port, "plateau_frames_sent_total");
  CAPTURE(skipped_after - skipped);
  CAPTURE(sent_after - sent);
  // The engine went on, and once the socket buffers were full (the server's 128 KiB send
  // buffer, the tunnel's, the client's: about 17 of these frames were measured) its frames replaced each
  // other in the mailbox instead of queueing.
  CHECK(skipped_after >= skipped + 5);
  CHECK(sent_after - sent <= 30);
  // Reading again, frames flow again.
  int more = 0;
  const auto deadline = Clock::now() + kWait;
  while (more < 5 && Clock::now() < deadline) {
    const RawWs::Frame f = raw.read_frame();
    if (f.opcode < 0) break;
    if (f.opcode == 0x2) ++more;
  }
  CHECK(more == 5);
}

TEST_CASE("/ws: stopping the server closes tunnelled sessions with 1001") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  SessionClient client(ws_path_url(server.http_port()));
  REQUIRE(client.connected());
  // The server has its session (its open handler ran) before it is stopped.
  REQUIRE(wait_until([&] { return metric(server.http_port(), "plateau_sessions") == 1; }));
  server.stop();
  CHECK(client.ws().wait_closed(10s));
  CHECK(client.ws().close_code() == 1001);
}
