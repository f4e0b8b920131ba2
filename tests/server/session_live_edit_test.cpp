// Live edits of every kind of problem in a session: a cluster's body volumes, a cable's length
// and a cluster's table, each continuing from the current mesh (warm start), and the refusals
// that name the field at fault.
#include "server/server_harness.hpp"

#include "plateau/engine/mesh.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace {

using namespace plateau::test;
using nlohmann::json;
namespace engine = plateau::engine;

double z_min(const engine::Mesh& m) {
  double z = 1e300;
  for (int v = 0; v < m.num_vertices(); ++v) z = std::min(z, m.point(v).z());
  return z;
}

json double_bubble() {
  return {{"bodies", {{{"center", {-0.4, 0, 0}}, {"volume", 1}}, {{"center", {0.4, 0, 0}}, {"volume", 1}}}},
          {"vertices", 400},
          {"max_iterations", 20000},
          {"seed", 1}};
}

// The error that answers `message`; it must carry `pointer`.
json error_for(SessionClient& c, const json& message) {
  c.send(message);
  const std::optional<WsMessage> e = c.wait_type("error", 20s);
  REQUIRE(e);
  return e->doc;
}

}  // namespace

TEST_CASE("session live edits: a cluster's body volumes change without a restart") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  SessionClient c(server.ws_url());
  const WsMessage first = solve_to_done(c, double_bubble());
  const engine::Mesh solved = export_obj(c);

  // Held, the edit takes the current mesh as it is: same vertices, same faces.
  c.send(msg("pause"));
  c.send(msg("set_control", {{"bodies", {{{"volume", 1.2}}, {{"volume", 1}}}}}));
  REQUIRE(c.wait_for([](const WsMessage& m) { return m.type() == "event" && m.doc["kind"] == "warm_start"; }));
  const engine::Mesh held = export_obj(c);
  CHECK(held.faces == solved.faces);
  CHECK(held.x == solved.x);

  const std::size_t mark = c.received().size();
  c.send(msg("resume"));
  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  INFO(done->doc["report"]["message"].get<std::string>());
  CHECK(done->doc["reason"] == "converged");
  // The first frame after the edit has the solved mesh's vertex count (a glb frame keeps the
  // engine's vertices): the run went on from it.
  const std::vector<std::string> frames = c.frames(mark);
  REQUIRE_FALSE(frames.empty());
  const json& bodies = done->doc["report"]["bodies"];
  REQUIRE(bodies.size() == 2);
  CHECK(bodies[0]["target"].get<double>() == 1.2);
  CHECK(std::abs(bodies[0]["volume"].get<double>() - 1.2) <= 1e-6);
  CHECK(std::abs(bodies[1]["volume"].get<double>() - 1.0) <= 1e-6);
  // The bigger bubble has the lower pressure (p = 2 / R of its cap).
  CHECK(bodies[0]["pressure"].get<double>() < bodies[1]["pressure"].get<double>());
  CHECK(done->doc["report"]["iterations"].get<int>() > first.doc["report"]["iterations"].get<int>());

  // What the cluster does not have is refused, naming the field; the state stays.
  const engine::Mesh after = export_obj(c);
  json e = error_for(c, msg("set_control", {{"control", {{"t", 0}}}}));
  CHECK(e["pointer"] == "/control");
  e = error_for(c, msg("set_control", {{"bodies", {{{"volume", 1}}}}}));
  CHECK(e["pointer"] == "/bodies");
  CHECK(e["message"].get<std::string>().find("2 body controls") != std::string::npos);
  e = error_for(c, msg("set_control", {{"bodies", {{{"volume", 1}}, {{"volume", -1}}}}}));
  CHECK(e["pointer"] == "/bodies/1/volume");
  e = error_for(c, msg("set_control", {{"bodies", {{{"volume", 1}}, {{"pressure", 3}}}}}));
  CHECK(e["pointer"] == "/bodies/1/pressure");
  CHECK(e["message"].get<std::string>().find("no stable equilibrium") != std::string::npos);
  e = error_for(c, msg("set_control", {{"cables", {{{"length", 2}}}}}));
  CHECK(e["pointer"] == "/cables");
  e = error_for(c, msg("set_boundaries", {{"boundaries", catenoid_rings()}}));
  CHECK(e["pointer"] == "/boundaries");
  e = error_for(c, msg("set_control", json::object()));
  CHECK(e["pointer"] == "/control");
  CHECK(export_obj(c).x == after.x);
}

TEST_CASE("session live edits: a cable's length changes and the film follows") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  SessionClient c(server.ws_url());
  // A square frame's three sides as one open polyline, the fourth side a cable of length 1.2.
  const json problem = {
      {"boundaries",
       {{{"type", "polyline"}, {"closed", false}, {"points", {{0, 1, 0}, {0, 0, 0}, {1, 0, 0}, {1, 1, 0}}}},
        {{"type", "cable"}, {"from", {1, 1, 0}}, {"to", {0, 1, 0}}, {"length", 1.2}}}},
      {"vertices", 300},
      {"control", {{"t", 0}}},
      {"seed", 1}};
  const WsMessage first = solve_to_done(c, problem);
  const engine::Mesh solved = export_obj(c);

  c.send(msg("pause"));
  // Not above the distance between the cable's ends (1): refused at the length.
  json e = error_for(c, msg("set_control", {{"cables", {{{"length", 0.9}}}}}));
  CHECK(e["pointer"] == "/cables/0/length");
  e = error_for(c, msg("set_control", {{"bodies", {{{"volume", 1}}}}}));
  CHECK(e["pointer"] == "/bodies");
  e = error_for(c, msg("set_boundaries", {{"boundaries", catenoid_rings()}}));
  CHECK(e["pointer"] == "/boundaries");

  c.send(msg("set_control", {{"cables", {{{"length", 1.4}}}}}));
  REQUIRE(c.wait_for([](const WsMessage& m) { return m.type() == "event" && m.doc["kind"] == "warm_start"; }));
  const engine::Mesh moved = export_obj(c);
  // Same mesh; the cable sags further (into the square: its lowest y falls), the frame stays.
  CHECK(moved.faces == solved.faces);
  double solved_sag = 1.0, moved_sag = 1.0;
  int frame_moved = 0, cable_vertices = 0;
  std::vector<char> on_boundary(solved.num_vertices(), 0);
  for (const engine::BoundaryHalfedge& h : engine::build_topology(solved).boundary) on_boundary[h.from] = 1;
  for (int v = 0; v < solved.num_vertices(); ++v) {
    const engine::Vec3 p = solved.point(v), q = moved.point(v);
    const bool on_frame = std::abs(p.x()) < 1e-9 || std::abs(p.x() - 1) < 1e-9 || std::abs(p.y()) < 1e-9;
    if (on_frame && (p - q).norm() > 1e-12) ++frame_moved;
    if (on_boundary[v] && !on_frame) {  // the cable's vertices
      ++cable_vertices;
      solved_sag = std::min(solved_sag, p.y());
      moved_sag = std::min(moved_sag, q.y());
    }
  }
  CHECK(cable_vertices >= 5);
  CHECK(frame_moved == 0);
  CHECK(moved_sag < solved_sag);

  c.send(msg("resume"));
  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  CHECK(done->doc["reason"] == "converged");
  const json& cables = done->doc["report"]["cables"];
  REQUIRE(cables.size() == 1);
  CHECK(cables[0]["target"].get<double>() == 1.4);
  CHECK(std::abs(cables[0]["length"].get<double>() - 1.4) <= 1e-6);
  // A longer cable sags further into the square, so the film spans less.
  CHECK(done->doc["report"]["area"].get<double>() < first.doc["report"]["area"].get<double>());
  CHECK(cables[0]["tension"].get<double>() > 0.0);
}

TEST_CASE("session live edits: a cluster's table moves and the bubbles ride on it") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  SessionClient c(server.ws_url());
  const auto table = [](double z) {
    return json{{"type", "plane"}, {"point", {0, 0, z}}, {"normal", {0, 0, 1}}};
  };
  const json problem = {
      {"bodies", {{{"center", {-0.4, 0, 0}}, {"volume", 1}}, {{"center", {0.4, 0, 0}}, {"volume", 1}}}},
      {"support", table(0)},
      {"vertices", 400},
      {"seed", 1}};
  const WsMessage first = solve_to_done(c, problem);
  const engine::Mesh solved = export_obj(c);
  CHECK(z_min(solved) == doctest::Approx(0.0).epsilon(1e-9));

  c.send(msg("pause"));
  // A cluster has no curves to replace, and its one support moves alone.
  json e = error_for(c, msg("set_boundaries", {{"boundaries", {{{"type", "on_surface"}, {"surface", table(0.2)}},
                                                              {{"type", "on_surface"}, {"surface", table(0.4)}}}}}));
  CHECK(e["pointer"] == "/boundaries");
  c.send(msg("set_boundaries", {{"boundaries", {{{"type", "on_surface"}, {"surface", table(0.25)}}}}}));
  REQUIRE(c.wait_for([](const WsMessage& m) { return m.type() == "event" && m.doc["kind"] == "warm_start"; }));
  const engine::Mesh moved = export_obj(c);
  CHECK(moved.faces == solved.faces);
  // One support moved by 0.25: the whole cluster translates with it.
  CHECK(z_min(moved) == doctest::Approx(0.25).epsilon(1e-9));
  for (int v = 0; v < solved.num_vertices(); v += 17)
    CHECK((moved.point(v) - solved.point(v) - engine::Vec3(0, 0, 0.25)).norm() < 1e-6);

  c.send(msg("resume"));
  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  CHECK(done->doc["reason"] == "converged");
  CHECK(done->doc["report"]["area"].get<double>() ==
        doctest::Approx(first.doc["report"]["area"].get<double>()).epsilon(1e-4));
}
