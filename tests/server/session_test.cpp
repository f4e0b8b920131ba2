// Live WebSocket sessions against a real server on ephemeral ports: frames that decode,
// set_control and set_boundaries mid-run, pause/step/stop/export, disconnects that free the
// session, eight concurrent sessions, the Origin check, the session cap, the idle timeout,
// oversized and malformed messages, and no thread left behind.
#include "server/server_harness.hpp"

#include "plateau/engine/io.hpp"
#include "plateau/protocol/frame.hpp"
#include "plateau/protocol/messages.hpp"
#include "plateau/server/metrics.hpp"
#include "plateau/server/session.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace {

using namespace plateau::test;
using nlohmann::json;
namespace engine = plateau::engine;
namespace protocol = plateau::protocol;

// Reads until `n` binary frames arrived since received()[from] (true) or a done / the bound came
// first (false).
bool wait_frames(SessionClient& c, std::size_t n, std::size_t from = 0,
                 std::chrono::milliseconds timeout = kWait) {
  const auto deadline = Clock::now() + timeout;
  while (c.frames(from).size() < n) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) return false;
    const std::optional<WsMessage> m = c.next(left);
    if (!m) return false;
    if (m->type() == "done") return c.frames(from).size() >= n;
  }
  return true;
}

// The error message that answers `text` (sent on its own), which must name `pointer`.
json expect_error(SessionClient& c, const std::string& text) {
  REQUIRE(c.ws().send_text(text));
  const std::optional<WsMessage> e = c.wait_type("error", 20s);
  INFO("sent: " << text.substr(0, 300));
  REQUIRE(e);
  return e->doc;
}

double z_max(const engine::Mesh& m) {
  double z = -1e300;
  for (int v = 0; v < m.num_vertices(); ++v) z = std::max(z, m.point(v).z());
  return z;
}

}  // namespace

TEST_CASE("session: start streams status messages and at least 10 frames that decode, then done") {
  LogCapture log;
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.frame_rate = 240;
  TestServer server(config);

  // 500 vertices take some 600 iterations: at 240 frames/s a loaded or an idle 2-core machine
  // alike streams dozens of frames before the film converges.
  SessionClient c(server.ws_url());
  json problem = catenoid_problem(500);
  c.start(problem, {{"max_frame_rate", 240}});
  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  CHECK(done->doc["reason"] == "converged");
  CHECK(done->doc["report"]["converged"] == true);

  // started first, then (status, frame) pairs, then the converged event before done.
  const std::vector<json> started = c.texts("event");
  REQUIRE_FALSE(started.empty());
  CHECK(started.front()["kind"] == "started");
  CHECK(c.texts("event").back()["kind"] == "converged");
  const std::vector<std::string> frames = c.frames();
  CHECK(frames.size() >= 10);
  int last_iteration = -1;
  int frames_checked = 0;
  const std::vector<WsMessage>& all = c.received();
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (!all[i].binary) continue;
    // Every frame follows the status message that describes it.
    REQUIRE(i > 0);
    REQUIRE(all[i - 1].type() == "status");
    const json& status = all[i - 1].doc;
    CHECK_NOTHROW(protocol::parse_server_message(all[i - 1].bytes));
    const protocol::DecodedFrame f = protocol::decode_frame_glb(all[i].bytes);
    CHECK(f.draco);
    CHECK(check_frame(all[i].bytes) == status["vertices"].get<int>());
    CHECK(f.extras["iteration"] == status["iteration"]);
    CHECK(f.extras.contains("posted_us"));
    CHECK(status["iteration"].get<int>() >= last_iteration);
    last_iteration = status["iteration"];
    ++frames_checked;
  }
  CHECK(frames_checked == static_cast<int>(frames.size()));
  // The last status before done says the surface converged.
  const std::vector<json> statuses = c.texts("status");
  REQUIRE_FALSE(statuses.empty());
  CHECK(statuses.back()["state"] == "converged");
  CHECK(statuses.back()["converged"] == true);
  CHECK(metric(server.http_port(), "plateau_frames_sent_total") >= frames.size());

  // Session events are logged with the session's id.
  CHECK(log.lines_with({"session s1: open"}).size() == 1);
  CHECK(log.lines_with({"session s1: start, "}).size() == 1);
  CHECK(log.lines_with({"session s1: done (converged)"}).size() == 1);
}

TEST_CASE("session: set_control of t mid-run changes the volume in the following statuses") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  const json problem = catenoid_problem(300);

  // The film at t = 0, solved to the end: the volume the change is measured against (the tube
  // it starts from holds more, pi 1.1855^2 1.2 = 5.30, so mid-run volumes fall towards it).
  double v0 = 0.0;
  {
    SessionClient reference(server.ws_url());
    reference.start(problem);
    const std::optional<WsMessage> done = reference.wait_type("done");
    REQUIRE(done);
    REQUIRE(done->doc["reason"] == "converged");
    v0 = done->doc["report"]["volume"];
  }

  // The same film again, held between iterations (pause right behind start) and advanced ten
  // iterations at a time until it has nearly settled at t = 0: the change then comes mid-run
  // however fast this machine solves.
  SessionClient c(server.ws_url());
  c.start(problem, {{"max_frame_rate", 60}});
  c.send(msg("pause"));
  std::optional<WsMessage> settled;
  for (int round = 0; round < 1000; ++round) {
    c.send(msg("step", {{"count", 10}}));
    const std::optional<WsMessage> held = c.wait_for([](const WsMessage& m) {
      return m.type() == "done" || (m.type() == "status" && m.doc["state"] == "paused" &&
                                    m.doc["iteration"].get<int>() > 0);
    });
    REQUIRE(held);
    REQUIRE(held->type() == "status");  // the run has not ended: the change comes mid-run
    if (held->doc["volume"].get<double>() < 1.03 * v0) {
      settled = held;
      break;
    }
  }
  REQUIRE(settled);
  CHECK(settled->doc["t"] == 0.0);

  // Positive t inflates the tube (its normals point away from the axis): the volume grows.
  const double t = 0.5;
  c.send(msg("set_control", {{"control", {{"t", t}}}}));
  const std::size_t mark = c.received().size();
  c.send(msg("resume"));
  const std::optional<WsMessage> first =
      c.wait_for([&](const WsMessage& m) { return m.type() == "status" && m.doc["t"] == t; });
  REQUIRE(first);
  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  CHECK(done->doc["reason"] == "converged");
  std::vector<double> volumes;
  for (const json& s : c.texts("status", mark)) {
    if (s["t"] == t) {
      volumes.push_back(s["volume"]);
    } else {
      CHECK(s["t"] == 0.0);  // statuses already on their way when the change arrived
    }
  }
  REQUIRE(volumes.size() >= 2);
  CAPTURE(v0);
  CAPTURE(volumes.front());
  CAPTURE(volumes.back());
  // The statuses after the change follow the new control: the film inflates well past the
  // t = 0 volume (about +13 % at t = 0.5 for this film) and the report agrees.
  CHECK(volumes.back() > 1.05 * v0);
  CHECK(volumes.back() > settled->doc["volume"].get<double>() + 0.2);
  CHECK(done->doc["report"]["t"] == t);
  CHECK(done->doc["report"]["volume"].get<double>() == doctest::Approx(volumes.back()));
}

TEST_CASE("session: set_boundaries moving a ring warm-starts from the current mesh") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  SessionClient c(server.ws_url());
  const WsMessage first = solve_to_done(c, catenoid_problem(250));
  const int iterations = first.doc["report"]["iterations"];
  const engine::Mesh solved = export_obj(c);

  // Hold the solver (pause), move the top ring up by 0.1, and look at the surface it will start
  // from before a single iteration runs.
  const double dz = 0.1;
  c.send(msg("pause"));
  c.send(msg("set_boundaries", {{"boundaries", catenoid_rings(0.6 + dz, -0.6)}}));
  const std::optional<WsMessage> warm = c.wait_for(
      [](const WsMessage& m) { return m.type() == "event" && m.doc["kind"] == "warm_start"; });
  REQUIRE(warm);
  const engine::Mesh moved = export_obj(c);

  // The same mesh (vertices and faces), moved: top-ring vertices by dz, bottom ones not at all,
  // the interior by at most dz, following the ring.
  REQUIRE(moved.num_vertices() == solved.num_vertices());
  REQUIRE(moved.num_faces() == solved.num_faces());
  CHECK(moved.faces == solved.faces);
  int top = 0, bottom = 0;
  double interior_shift = 0.0;
  int interior = 0;
  for (int v = 0; v < solved.num_vertices(); ++v) {
    const engine::Vec3 d = moved.point(v) - solved.point(v);
    CHECK(d.norm() <= dz + 1e-9);
    if (std::abs(solved.point(v).z() - 0.6) < 1e-6) {
      ++top;
      CHECK(d.z() == doctest::Approx(dz).epsilon(1e-6));
    } else if (std::abs(solved.point(v).z() + 0.6) < 1e-6) {
      ++bottom;
      CHECK(d.norm() < 1e-9);
    } else {
      interior_shift += d.z();
      ++interior;
    }
  }
  CHECK(top >= 10);
  CHECK(bottom >= 10);
  REQUIRE(interior > 0);
  CHECK(interior_shift / interior > 0.2 * dz);
  CHECK(interior_shift / interior < dz);

  // A warm start needs the same number of curves: anything else is refused at /boundaries and
  // the held surface stays as it was.
  c.send(msg("set_boundaries", {{"boundaries", json::array({catenoid_rings()[0]})}}));
  const std::optional<WsMessage> refused = c.wait_type("error");
  REQUIRE(refused);
  CHECK(refused->doc["code"] == "invalid_input");
  CHECK(refused->doc["pointer"] == "/boundaries");
  CHECK(export_obj(c).x == moved.x);

  // Resumed, the run continues from that surface: the iteration counter goes on, the vertex
  // count stays, and it converges to the film spanning the moved ring.
  const std::size_t mark = c.received().size();
  c.send(msg("resume"));
  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  CHECK(done->doc["reason"] == "converged");
  const std::vector<json> statuses = c.texts("status", mark);
  REQUIRE_FALSE(statuses.empty());
  for (const json& s : statuses) CHECK(s["iteration"].get<int>() >= iterations);
  CHECK(done->doc["report"]["iterations"].get<int>() > iterations);
  const engine::Mesh final_mesh = export_obj(c);
  CHECK(z_max(final_mesh) == doctest::Approx(0.6 + dz).epsilon(1e-6));
  // The glb frames kept the engine's vertex order and count (plain frames, no Draco).
  const std::vector<std::string> frames = c.frames(mark);
  REQUIRE_FALSE(frames.empty());
  const protocol::DecodedFrame last = protocol::decode_frame_glb(frames.back());
  CHECK_FALSE(last.draco);
  CHECK(static_cast<int>(last.positions.size()) == 3 * final_mesh.num_vertices());
}

TEST_CASE("session: set_boundaries pushing a plate closer warm-starts a liquid bridge") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  SessionClient c(server.ws_url());
  const auto plate = [](double z, double nz) {
    return json{{"type", "plane"}, {"point", {0, 0, z}}, {"normal", {0, 0, nz}}};
  };
  const json problem = {{"boundaries", {{{"type", "on_surface"}, {"surface", plate(-0.5, 1)}},
                                        {{"type", "on_surface"}, {"surface", plate(0.5, -1)}}}},
                        {"control", {{"volume", 2}}},
                        {"vertices", 300}};
  solve_to_done(c, problem);
  const engine::Mesh solved = export_obj(c);

  // Hold the solver, push the top plate down by 0.1: the contact line on it moves with it, the
  // bottom one stays, the mesh is the same.
  c.send(msg("pause"));
  c.send(msg("set_boundaries", {{"boundaries", {{{"type", "on_surface"}, {"surface", plate(-0.5, 1)}},
                                                {{"type", "on_surface"}, {"surface", plate(0.4, -1)}}}}}));
  REQUIRE(c.wait_for([](const WsMessage& m) { return m.type() == "event" && m.doc["kind"] == "warm_start"; }));
  const engine::Mesh moved = export_obj(c);
  REQUIRE(moved.num_vertices() == solved.num_vertices());
  CHECK(moved.faces == solved.faces);
  CHECK(z_max(moved) == doctest::Approx(0.4).epsilon(1e-12));
  // Supports move all together or not at all.
  c.send(msg("set_boundaries", {{"boundaries", {{{"type", "on_surface"}, {"surface", plate(0.4, -1)}}}}}));
  const std::optional<WsMessage> refused = c.wait_type("error");
  REQUIRE(refused);
  CHECK(refused->doc["pointer"] == "/boundaries");

  // Resumed, it converges to the cylinder of volume 2 in the gap 0.9: r = sqrt(2 / (0.9 pi)),
  // area 2 pi r h.
  c.send(msg("resume"));
  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  CHECK(done->doc["reason"] == "converged");
  const double r = std::sqrt(2.0 / (0.9 * 3.14159265358979323846));
  CHECK(done->doc["report"]["area"].get<double>() == doctest::Approx(2.0 * 3.14159265358979323846 * r * 0.9).epsilon(5e-3));
  CHECK(done->doc["report"]["volume"].get<double>() == doctest::Approx(2.0).epsilon(1e-9));
  REQUIRE(done->doc["report"]["contacts"].size() == 2);
  CHECK(z_max(export_obj(c)) == doctest::Approx(0.4).epsilon(1e-12));
}

TEST_CASE("session: pause, step, resume, stop, export and set_vertices do what they say") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  SessionClient c(server.ws_url());

  // Before start, every command but start is refused at /type.
  for (const json& m :
       {msg("pause"), msg("resume"), msg("step"), msg("stop"), msg("export", {{"format", "obj"}}),
        msg("set_control", {{"control", {{"t", 1}}}}), msg("set_vertices", {{"vertices", 100}}),
        msg("set_boundaries", {{"boundaries", catenoid_rings()}})}) {
    CAPTURE(m.dump());
    const json e = expect_error(c, m.dump());
    CHECK(e["code"] == "bad_state");
    CHECK(e["pointer"] == "/type");
  }

  json problem = catenoid_problem(300);
  problem["tolerance"] = 1e-10;
  c.start(problem);
  REQUIRE(wait_frames(c, 1));
  c.send(msg("pause"));
  const std::optional<WsMessage> paused = c.wait_for(
      [](const WsMessage& m) { return m.type() == "status" && m.doc["state"] == "paused"; });
  REQUIRE(paused);
  const int at = paused->doc["iteration"];

  c.send(msg("step", {{"count", 3}}));
  const std::optional<WsMessage> stepped = c.wait_for([&](const WsMessage& m) {
    return m.type() == "status" && m.doc["state"] == "paused" && m.doc["iteration"] != at;
  });
  REQUIRE(stepped);
  CHECK(stepped->doc["iteration"] == at + 3);

  // Exports of the paused surface, in two encodings.
  const engine::Mesh obj = export_obj(c);
  CHECK(obj.num_vertices() == stepped->doc["vertices"]);
  c.send(msg("export", {{"format", "glb"}}));
  const std::optional<WsMessage> glb = c.wait_type("export_result");
  REQUIRE(glb);
  CHECK(glb->doc["encoding"] == "base64");
  CHECK(check_frame(protocol::base64_decode(glb->doc["data"])) == obj.num_vertices());

  // A new vertex count rebuilds the surface and says so.
  c.send(msg("set_vertices", {{"vertices", 150}}));
  const std::optional<WsMessage> count_change = c.wait_for([](const WsMessage& m) {
    return m.type() == "event" && m.doc["kind"] == "vertex_count_change";
  });
  REQUIRE(count_change);
  const int n = count_change->doc["data"]["vertices"];
  CHECK(n > 100);
  CHECK(n < 200);

  c.send(msg("resume"));
  const std::optional<WsMessage> resumed = c.wait_for(
      [&](const WsMessage& m) { return m.type() == "status" && m.doc["state"] == "running"; });
  REQUIRE(resumed);
  // The rebuilt surface is solving (density control may adjust its count a little).
  CHECK(resumed->doc["vertices"].get<int>() > 100);
  CHECK(resumed->doc["vertices"].get<int>() < 200);
  c.send(msg("stop"));
  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  // Stopped by the client, or converged in the same iteration the stop arrived.
  CHECK((done->doc["reason"] == "cancelled" || done->doc["reason"] == "converged"));
  CHECK(done->doc["report"]["vertices"].get<int>() > 100);
  CHECK(done->doc["report"]["vertices"].get<int>() < 200);
  // Nothing runs after stop; a second stop is a state error, not a crash.
  const json e = expect_error(c, msg("stop").dump());
  CHECK(e["code"] == "bad_state");
}

TEST_CASE("session: ping gets pong with its token, before start, while running and after done") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  SessionClient c(server.ws_url());
  const auto pong_for = [&](const std::string& token) {
    c.send(msg("ping", {{"token", token}}));
    const std::optional<WsMessage> pong = c.wait_type("pong");
    return pong ? pong->doc.value("token", std::string("(none)")) : std::string("(no pong)");
  };
  CHECK(pong_for("before") == "before");
  json problem = catenoid_problem(300);
  problem["tolerance"] = 1e-10;  // runs until stopped
  c.start(problem);
  REQUIRE(wait_frames(c, 1));
  CHECK(pong_for("running") == "running");
  CHECK(c.texts("done").empty());
  c.send(msg("stop"));
  REQUIRE(c.wait_type("done"));
  CHECK(pong_for("after") == "after");
  c.send(msg("ping"));
  const std::optional<WsMessage> bare = c.wait_type("pong");
  REQUIRE(bare);
  CHECK(bare->doc["token"] == "");
}

TEST_CASE("session: a client that vanishes mid-stream frees its session (metrics show it gone)") {
  LogCapture log;
  TempDir dir;
  TestServer server(test_config(dir.path()));
  const int port = server.http_port();
  {
    RawWs raw(server.server().ws_port());
    REQUIRE(raw.handshake() == 101);
    json problem = catenoid_problem(3000);
    problem["tolerance"] = 1e-12;
    REQUIRE(raw.send_text(msg("start", {{"problem", problem}}).dump()));
    int binary = 0;
    const auto deadline = Clock::now() + kWait;
    while (binary < 2 && Clock::now() < deadline) {
      const RawWs::Frame f = raw.read_frame(kWait);
      REQUIRE(f.opcode >= 0);
      if (f.opcode == 0x2) ++binary;
    }
    REQUIRE(binary == 2);
    CHECK(metric(port, "plateau_sessions") == 1);
    raw.drop();  // no close handshake: a crashed tab or a pulled cable
  }
  CHECK(wait_until([&] { return metric(port, "plateau_sessions") == 0; }));
  CHECK(metric(port, "plateau_sessions_stopping") == 0);
  CHECK(metric(port, "plateau_sessions_opened_total") == 1);
  CHECK(wait_until([&] { return log.lines_with({"session s1: freed"}).size() == 1; }, 10s));

  // A polite close frees a running session too.
  {
    SessionClient c(server.ws_url());
    json problem = catenoid_problem(3000);
    problem["tolerance"] = 1e-12;
    c.start(problem);
    REQUIRE(wait_frames(c, 2));
    CHECK(metric(port, "plateau_sessions") == 1);
    c.ws().close(1000);
  }
  CHECK(wait_until([&] { return metric(port, "plateau_sessions") == 0; }));
  CHECK(metric(port, "plateau_sessions_opened_total") == 2);
}

TEST_CASE("session: eight sessions at once all converge, each getting frames") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  std::vector<std::unique_ptr<SessionClient>> clients;
  for (int i = 0; i < 8; ++i) clients.push_back(std::make_unique<SessionClient>(server.ws_url()));
  // The server opens a session once its handshake reply is written: wait for all eight.
  CHECK(wait_until([&] { return metric(server.http_port(), "plateau_sessions") == 8; }));
  for (int i = 0; i < 8; ++i) {
    json problem = catenoid_problem(150 + 10 * i, 100 + i);
    // Different shapes too: a few inflate.
    problem["control"] = {{"t", i % 2 == 0 ? 0.0 : 0.2}};
    clients[i]->start(problem);
  }
  for (int i = 0; i < 8; ++i) {
    CAPTURE(i);
    const std::optional<WsMessage> done = clients[i]->wait_type("done");
    REQUIRE(done);
    CHECK(done->doc["reason"] == "converged");
    const std::vector<std::string> frames = clients[i]->frames();
    CHECK(frames.size() >= 1);
    for (const std::string& f : frames) check_frame(f);
    // done's report describes the surface of the last frame.
    const protocol::DecodedFrame last = protocol::decode_frame_glb(frames.back());
    CHECK(static_cast<int>(last.positions.size()) ==
          3 * done->doc["report"]["vertices"].get<int>());
    CHECK(static_cast<int>(last.indices.size()) == 3 * done->doc["report"]["faces"].get<int>());
    CHECK(done->doc["report"]["area"].get<double>() ==
          doctest::Approx(clients[i]->texts("status").back()["area"].get<double>()));
  }
  CHECK(metric(server.http_port(), "plateau_sessions") == 8);
  clients.clear();
  CHECK(wait_until([&] { return metric(server.http_port(), "plateau_sessions") == 0; }));
}

TEST_CASE("session: the Origin check refuses foreign pages and admits local and listed ones") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.allow_origins = {"https://plateau.example"};
  TestServer server(config);
  const std::string own = "http://127.0.0.1:" + std::to_string(server.http_port());
  for (const char* origin : {"https://evil.example", "null", "http://127.0.0.1.evil.example"}) {
    CAPTURE(origin);
    plateau::server::WsClient ws;
    CHECK_FALSE(ws.connect(server.ws_url(), origin, 10s));
    CHECK(ws.handshake_status() == 403);
  }
  for (const std::string& origin :
       {own, std::string("http://localhost:5173"), std::string("https://plateau.example")}) {
    CAPTURE(origin);
    SessionClient c(server.ws_url(), origin);
    CHECK(c.connected());
  }
  CHECK(metric(server.http_port(), "plateau_sessions_rejected_total") == 3);
  // The refused handshake carries a protocol error body.
  RawWs raw(server.server().ws_port());
  CHECK(raw.handshake("https://evil.example") == 403);
}

TEST_CASE("session: over the session cap a client hears why and is closed") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.max_sessions = 1;
  TestServer server(config);
  SessionClient first(server.ws_url());
  REQUIRE(wait_until([&] { return metric(server.http_port(), "plateau_sessions") == 1; }));
  plateau::server::WsClient second;
  REQUIRE(second.connect(server.ws_url(), "", 10s));
  const std::optional<plateau::server::WsClient::Message> m = second.next(20s);
  REQUIRE(m);
  const json e = json::parse(m->data);
  CHECK(e["type"] == "error");
  CHECK(e["code"] == "limit");
  REQUIRE(second.wait_closed(20s));
  CHECK(second.close_code() == 1013);
  // The first session is unharmed and works.
  first.start(catenoid_problem(150));
  const std::optional<WsMessage> done = first.wait_type("done");
  REQUIRE(done);
  CHECK(done->doc["reason"] == "converged");
}

TEST_CASE("session: a silent idle session is closed after the idle timeout") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.idle_timeout_seconds = 0.5;
  TestServer server(config);
  plateau::server::WsClient ws;
  REQUIRE(ws.connect(server.ws_url(), "", 10s));
  REQUIRE(ws.wait_closed(20s));
  CHECK(ws.close_code() == 1001);
  CHECK(wait_until([&] { return metric(server.http_port(), "plateau_sessions") == 0; }));
  CHECK(metric(server.http_port(), "plateau_sessions_idle_closed_total") == 1);
}

TEST_CASE("session: an oversized message closes that connection with 1009, others carry on") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.max_message_bytes = 64 * 1024;
  TestServer server(config);
  SessionClient other(server.ws_url());
  plateau::server::WsClient ws;
  REQUIRE(ws.connect(server.ws_url(), "", 10s));
  json problem = catenoid_problem(150);
  problem["initial"] = {{"type", "mesh"}, {"format", "obj"}, {"data", std::string(100000, '#')}};
  REQUIRE(ws.send_text(msg("start", {{"problem", problem}}).dump()));
  REQUIRE(ws.wait_closed(20s));
  CHECK(ws.close_code() == 1009);
  CHECK(wait_until([&] { return metric(server.http_port(), "plateau_sessions") == 1; }));
  other.start(catenoid_problem(150));
  const std::optional<WsMessage> done = other.wait_type("done");
  REQUIRE(done);
  CHECK(done->doc["reason"] == "converged");
}

TEST_CASE("session: malformed messages get protocol errors with pointers and never crash") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  SessionClient c(server.ws_url());
  struct Case {
    std::string text;
    std::string code;
    std::string pointer;
  };
  json bad_vertices = catenoid_problem();
  bad_vertices["vertices"] = -3;
  json too_many = catenoid_problem(1000000);
  const std::vector<Case> cases = {
      {"not json", "invalid_input", ""},
      {"", "invalid_input", ""},
      {"[]", "invalid_input", ""},
      {"{\"type\": \"start\"}", "invalid_input", "/protocol"},
      {R"({"protocol": 2, "type": "start"})", "invalid_input", "/protocol"},
      {R"({"protocol": 1, "type": "fly"})", "invalid_input", "/type"},
      {R"({"protocol": 1, "type": 5})", "invalid_input", "/type"},
      {R"({"protocol": 1, "type": "pause", "now": true})", "invalid_input", "/now"},
      {R"({"protocol": 1, "type": "start"})", "invalid_input", "/problem"},
      {msg("start", {{"problem", bad_vertices}}).dump(), "invalid_input", "/problem/vertices"},
      {msg("start", {{"problem", too_many}}).dump(), "too_large", "/problem/vertices"},
      {msg("start", {{"problem", catenoid_problem()}, {"options", {{"max_frame_rate", 0}}}}).dump(),
       "invalid_input", "/options/max_frame_rate"},
      {msg("start", {{"problem", catenoid_problem()}, {"options", {{"frame_format", "png"}}}})
           .dump(),
       "invalid_input", "/options/frame_format"},
      {msg("set_control", {{"control", {{"t", "x"}}}}).dump(), "invalid_input", "/control/t"},
      {msg("set_control", {{"control", {{"volume", -1}}}}).dump(), "invalid_input",
       "/control/volume"},
      {msg("step", {{"count", 0}}).dump(), "invalid_input", "/count"},
      {msg("export", {{"format", "dwg"}}).dump(), "invalid_input", "/format"},
      {msg("set_vertices", {{"vertices", "lots"}}).dump(), "invalid_input", "/vertices"},
      {msg("set_boundaries", {{"boundaries", {{{"type", "circle"}}}}}).dump(), "invalid_input",
       "/boundaries/0/center"},
      {R"({"protocol": 1, "type": "pause", "type": "stop"})", "invalid_input", "/type"},
      {std::string(100000, '[') + std::string(100000, ']'), "invalid_input", ""},
      {"{\"protocol\": 1e999, \"type\": \"pause\"}", "invalid_input", ""},
      {std::string("{\"protocol\": 1, \"type\": \"pa") + '\0' + "use\"}", "invalid_input", ""},
      // The parser stops inside a two-byte character: its error quotes half of it, which must
      // not turn the answer itself into an exception.
      {"{\"protocol\": 1, \"type\": \xc3\xa9}", "invalid_input", ""},
      {"{\"protocol\": 1, \"type\": \"\xc3\xa9\"}", "invalid_input", "/type"},
  };
  for (const Case& k : cases) {
    CAPTURE(k.text.substr(0, 120));
    const json e = expect_error(c, k.text);
    INFO("answer: " << e.dump());
    CHECK(e["code"] == k.code);
    CHECK(e["pointer"] == k.pointer);
    CHECK_FALSE(e["message"].get<std::string>().empty());
  }

  // A binary message is not part of the client protocol.
  // (WsClient sends text only; the raw client below sends binary.)
  RawWs raw(server.server().ws_port());
  REQUIRE(raw.handshake() == 101);
  REQUIRE(raw.send_frame(0x2, "\x01\x02\x03"));
  const RawWs::Frame reply = raw.read_frame(20s);
  REQUIRE(reply.opcode == 0x1);
  CHECK(json::parse(reply.payload)["code"] == "invalid_input");

  // Seeded random corruptions of valid messages: each gets an answer, none hurts the server.
  const std::vector<std::string> valid = {
      msg("start", {{"problem", catenoid_problem(150)}}).dump(),
      msg("set_control", {{"control", {{"t", 0.1}}}}).dump(),
      msg("step", {{"count", 2}}).dump(),
      msg("export", {{"format", "obj"}}).dump(),
  };
  std::mt19937 random(12345);
  int sent = 0;
  for (int i = 0; i < 200; ++i) {
    std::string text = valid[random() % valid.size()];
    const int edits = 1 + static_cast<int>(random() % 4);
    for (int k = 0; k < edits && !text.empty(); ++k) {
      const std::size_t at = random() % text.size();
      switch (random() % 3) {
        case 0:
          text[at] = static_cast<char>(32 + random() % 95);
          break;
        case 1:
          text.erase(at, 1 + random() % 8);
          break;
        default:
          text.insert(at, 1, "{}[]\",:0-e."[random() % 11]);
          break;
      }
    }
    CAPTURE(text.substr(0, 160));
    REQUIRE(c.ws().send_text(text));
    ++sent;
    if (sent % 8 == 0) {
      // Keep the inbox below its cap: wait for the session to catch up.
      c.send(msg("stop", {{"bogus", 1}}));
      REQUIRE(c.wait_for(
          [](const WsMessage& m) { return m.type() == "error" && m.doc["pointer"] == "/bogus"; }));
    }
  }
  // Every error among the answers carries code, message and pointer.
  for (const json& e : c.texts("error")) {
    CHECK(e.contains("code"));
    CHECK(e.contains("message"));
    CHECK(e.contains("pointer"));
  }
  // The server and this session still work.
  CHECK(http_get(server.http_port(), "/healthz").status == 200);
  c.start(catenoid_problem(150));
  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  CHECK(done->doc["reason"] == "converged");
}

TEST_CASE("session: broken WebSocket framing closes that connection and nothing else") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  const int ws_port = server.server().ws_port();
  {
    RawWs raw(ws_port);  // garbage instead of a handshake
    REQUIRE(raw.send_raw("GARBAGE\r\n\r\n"));
    CHECK(raw.handshake() != 101);
  }
  {
    RawWs raw(ws_port);  // a client frame without a mask (RFC 6455 5.1: protocol error)
    REQUIRE(raw.handshake() == 101);
    REQUIRE(raw.send_frame(0x1, msg("pause").dump(), true, false));
    CHECK(raw.read_until_closed(20s) == 1002);
  }
  {
    RawWs raw(ws_port);  // text that is not UTF-8
    REQUIRE(raw.handshake() == 101);
    REQUIRE(raw.send_frame(0x1, "\xff\xfe\xfd"));
    CHECK(raw.read_until_closed(20s) == 1007);
  }
  {
    RawWs raw(ws_port);  // a reserved opcode
    REQUIRE(raw.handshake() == 101);
    REQUIRE(raw.send_frame(0x3, "x"));
    CHECK(raw.read_until_closed(20s) == 1002);
  }
  {
    RawWs raw(ws_port);  // half a frame, then gone
    REQUIRE(raw.handshake() == 101);
    REQUIRE(raw.send_raw(std::string("\x81\xfe\x10\x00", 4)));
    raw.drop();
  }
  {
    RawWs raw(ws_port);  // a message in fragments is fine
    REQUIRE(raw.handshake() == 101);
    const std::string text = msg("pause").dump();
    REQUIRE(raw.send_frame(0x1, text.substr(0, 5), false));
    REQUIRE(raw.send_frame(0x0, text.substr(5), true));
    const RawWs::Frame reply = raw.read_frame(20s);
    REQUIRE(reply.opcode == 0x1);
    CHECK(json::parse(reply.payload)["code"] == "bad_state");  // pause before start
  }
  CHECK(wait_until([&] { return metric(server.http_port(), "plateau_sessions") == 0; }));
  SessionClient c(server.ws_url());
  c.start(catenoid_problem(150));
  REQUIRE(c.wait_type("done"));
}

TEST_CASE("session: stopping the server with sessions running joins every thread") {
  LogCapture log;
  const int before = process_threads();
  {
    TempDir dir;
    TestServer server(test_config(dir.path()));
    std::vector<std::unique_ptr<SessionClient>> clients;
    for (int i = 0; i < 3; ++i) {
      clients.push_back(std::make_unique<SessionClient>(server.ws_url()));
      json problem = catenoid_problem(2000, 10 + i);
      problem["tolerance"] = 1e-12;
      clients.back()->start(problem);
    }
    for (auto& c : clients) REQUIRE(wait_frames(*c, 1));
    CHECK(metric(server.http_port(), "plateau_sessions") == 3);
    server.stop();
    // The clients were told: the server closed them with 1001 (going away).
    for (auto& c : clients) {
      REQUIRE(c->ws().wait_closed(20s));
      CHECK(c->ws().close_code() == 1001);
    }
  }
  CHECK(process_threads() == before);
  CHECK(log.lines_with({"plateau: stopped"}).size() == 1);
}

namespace {

// A transport in memory whose send queue can be made to look stuck (a client that stopped
// reading), recording what the session sends and how it closes.
class StuckSink final : public plateau::server::SessionSink {
 public:
  bool send_text(const std::string& text) override {
    std::lock_guard<std::mutex> lock(mutex_);
    texts_.push_back(text);
    return true;
  }
  bool send_binary(const std::string&) override {
    ++binaries_;
    return true;
  }
  std::size_t pending_bytes() const override { return pending_.load(); }
  void close(std::uint16_t code, const std::string&) override { close_code_.store(code); }

  void jam() { pending_.store(std::size_t{1} << 40); }
  int close_code() const { return close_code_.load(); }
  int binaries() const { return binaries_.load(); }
  bool saw(const std::string& part) const {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const std::string& t : texts_) {
      if (t.find(part) != std::string::npos) return true;
    }
    return false;
  }

 private:
  mutable std::mutex mutex_;
  std::vector<std::string> texts_;
  std::atomic<int> binaries_{0};
  std::atomic<std::size_t> pending_{0};
  std::atomic<int> close_code_{0};
};

}  // namespace

TEST_CASE(
    "session: a client that stops reading skips frames, never stalls the solver, and is "
    "closed once its messages pile up") {
  plateau::server::Metrics metrics;
  plateau::server::SessionLimits limits;
  limits.max_outbox_bytes = 256 * 1024;
  limits.max_frame_rate = 240;
  auto sink = std::make_shared<StuckSink>();
  plateau::server::Session session("m1", sink, limits, metrics);
  json problem = catenoid_problem(300);
  problem["tolerance"] = 1e-13;
  REQUIRE(session.post(msg("start", {{"problem", problem}}).dump()));
  REQUIRE(wait_until([&] { return sink->binaries() >= 1 && sink->saw("\"started\""); }));

  sink->jam();  // from here on nothing leaves the transport
  const std::uint64_t iterations = metrics.solver_iterations.load();
  const std::uint64_t skipped = metrics.frames_skipped.load();
  // The solver goes on: its newer frames replace the one waiting in the mailbox.
  CHECK(wait_until([&] { return metrics.frames_skipped.load() >= skipped + 3; }));
  CHECK(metrics.solver_iterations.load() > iterations);
  // Exports pile up in the outbox (about 20 KB each) until the session gives up on the client.
  for (int i = 0; i < 200 && sink->close_code() == 0; ++i) {
    session.post(msg("export", {{"format", "obj"}}).dump());
    std::this_thread::sleep_for(5ms);
  }
  CHECK(wait_until([&] { return sink->close_code() != 0; }));
  CHECK(sink->close_code() == 1008);
  CHECK(session.stop_requested());
  session.join();
  // Every message the sink got was sent before the jam or fits the outbox bound.
  CHECK_FALSE(sink->saw("export_result"));
}
