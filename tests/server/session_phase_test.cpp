// The session's phases (session_phase.hpp): every cell of the transition table, legal and
// refused, then the transitions a live session takes, seen from a WebSocket client.
#include "server/server_harness.hpp"

#include "plateau/server/session_phase.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <map>
#include <string>
#include <utility>
#include <vector>

namespace {

using namespace plateau::test;
using namespace plateau::server;
using nlohmann::json;

const std::vector<Phase> kPhases = {Phase::Idle,  Phase::Solving, Phase::Paused, Phase::Held,
                                    Phase::Done,  Phase::Failed,  Phase::Closed};
const std::vector<Request> kRequests = {
    Request::Start, Request::SetControl, Request::SetBoundaries, Request::SetVertices,
    Request::Pause, Request::Resume,     Request::Step,          Request::Stop,
    Request::Export, Request::Ping};

struct Cell {
  Action action;
  Phase next;
};

// The table as docs/ARCHITECTURE.md ("Session phases") writes it; every cell not listed is a
// refusal that leaves the phase as it is.
std::map<std::pair<Phase, Request>, Cell> expected_table() {
  std::map<std::pair<Phase, Request>, Cell> t;
  for (Phase p : kPhases) t[{p, Request::Ping}] = {Action::Reply, p};
  t[{Phase::Idle, Request::Start}] = {Action::Replace, Phase::Solving};
  for (Phase p : {Phase::Solving, Phase::Paused, Phase::Held, Phase::Done, Phase::Failed}) {
    t[{p, Request::Start}] = {Action::Replace, Phase::Solving};
    const Phase after_set = p == Phase::Paused || p == Phase::Held ? Phase::Held : Phase::Solving;
    for (Request r : {Request::SetControl, Request::SetBoundaries, Request::SetVertices})
      t[{p, r}] = {Action::Replace, after_set};
    t[{p, Request::Export}] = {Action::Reply, p};
    const bool live = p == Phase::Solving || p == Phase::Paused;
    for (Request r : {Request::Resume, Request::Step})
      t[{p, r}] = {live ? Action::Continue : Action::Run, Phase::Solving};
    t[{p, Request::Pause}] = p == Phase::Solving ? Cell{Action::Park, Phase::Paused}
                             : p == Phase::Done || p == Phase::Failed ? Cell{Action::Keep, Phase::Held}
                                                                      : Cell{Action::Keep, p};
  }
  t[{Phase::Solving, Request::Stop}] = {Action::EndRun, Phase::Done};
  t[{Phase::Paused, Request::Stop}] = {Action::EndRun, Phase::Done};
  t[{Phase::Held, Request::Stop}] = {Action::EndHeld, Phase::Done};
  return t;
}

}  // namespace

TEST_CASE("session phases: every legal transition of the table") {
  const auto table = expected_table();
  for (const auto& [key, cell] : table) {
    const auto [phase, request] = key;
    CAPTURE(to_string(phase));
    CAPTURE(to_string(request));
    const Transition t = transition(phase, request);
    CHECK(t.action == cell.action);
    CHECK(t.next == cell.next);
    CHECK(t.refusal.empty());
  }
}

TEST_CASE("session phases: every refused transition names the message type and the phase") {
  const auto table = expected_table();
  int refused = 0;
  for (Phase phase : kPhases) {
    for (Request request : kRequests) {
      if (table.count({phase, request})) continue;
      CAPTURE(to_string(phase));
      CAPTURE(to_string(request));
      const Transition t = transition(phase, request);
      CHECK(t.action == Action::Refuse);
      CHECK(t.next == phase);
      const std::string head = std::string(to_string(request)) + " is refused in phase " + to_string(phase);
      CHECK(t.refusal.rfind(head, 0) == 0);
      ++refused;
    }
  }
  // Idle: all but start and ping (8); stop after the run ended (done, failed: 2); closed: all
  // but ping (9).
  CHECK(refused == 8 + 2 + 9);
  CHECK(transition(Phase::Idle, Request::Pause).refusal.find("send start first") != std::string::npos);
  CHECK(transition(Phase::Done, Request::Stop).refusal.find("nothing is running") != std::string::npos);
}

TEST_CASE("session phases: names round-trip through the message types") {
  for (Request r : kRequests) {
    const std::optional<Request> back = request_of(to_string(r));
    REQUIRE(back);
    CHECK(*back == r);
  }
  CHECK_FALSE(request_of("status"));
  std::vector<std::string> names;
  for (Phase p : kPhases) names.emplace_back(to_string(p));
  CHECK(names == std::vector<std::string>{"idle", "solving", "paused", "held", "done", "failed", "closed"});
}

// A live session through its phases: idle -> solving -> paused -> (set_control) held ->
// (stop) done, then resume (done -> solving), stop (solving -> done), a refused stop in done,
// pause kept in done, and a step from done that runs and parks again.
TEST_CASE("session phases: a live session takes the table's transitions") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  SessionClient c(server.ws_url());

  json problem = catenoid_problem(300);
  problem["tolerance"] = 1e-12;  // runs until stopped
  problem["max_iterations"] = 200000;
  c.start(problem);  // idle -> solving
  REQUIRE(c.wait_for([](const WsMessage& m) { return m.type() == "status" && m.doc["state"] == "running"; }));

  c.send(msg("pause"));  // solving -> paused (parked at an observer point)
  REQUIRE(c.wait_for([](const WsMessage& m) { return m.type() == "status" && m.doc["state"] == "paused"; }));

  // paused -> held: the change is applied once the parked run ended, and waits for resume.
  std::size_t from = c.received().size();
  c.send(msg("set_control", {{"control", {{"t", 0.05}}}}));
  REQUIRE(c.wait_for([](const WsMessage& m) { return m.type() == "status" && m.doc["state"] == "paused"; }));
  // The parked run ended without a done (the change replaced it).
  CHECK(c.texts("done", from).empty());

  // held -> done: the run that never started is reported as stopped.
  c.send(msg("stop"));
  const std::optional<WsMessage> held_done = c.wait_type("done");
  REQUIRE(held_done);
  CHECK(held_done->doc["reason"] == "cancelled");
  CHECK(held_done->doc["message"] == "stopped before the run resumed");

  // done: stop is refused, naming the message and the phase.
  c.send(msg("stop"));
  const std::optional<WsMessage> refused = c.wait_type("error");
  REQUIRE(refused);
  CHECK(refused->doc["code"] == "bad_state");
  CHECK(refused->doc["pointer"] == "/type");
  CHECK(refused->doc["message"].get<std::string>().rfind("stop is refused in phase done", 0) == 0);
  // done -> held (pause): a set_vertices then waits, shown in a paused frame, no run starts.
  from = c.received().size();
  c.send(msg("pause"));
  c.send(msg("set_vertices", {{"vertices", 150}}));
  const std::optional<WsMessage> held = c.wait_for(
      [](const WsMessage& m) { return m.type() == "status" && m.doc["state"] == "paused"; });
  REQUIRE(held);
  CHECK(held->doc["vertices"].get<int>() < 200);
  c.send(msg("ping", {{"token", "held"}}));
  REQUIRE(c.wait_type("pong"));
  CHECK(c.texts("error", from).empty());
  for (const json& s : c.texts("status", from)) CHECK(s["state"] == "paused");

  // held -> solving (resume) -> done (stop).
  c.send(msg("resume"));
  REQUIRE(c.wait_for([&](const WsMessage& m) { return m.type() == "status" && m.doc["state"] == "running"; }));
  c.send(msg("stop"));
  const std::optional<WsMessage> stopped = c.wait_type("done");
  REQUIRE(stopped);
  CHECK(stopped->doc["reason"] != "numerical_failure");

  // done -> solving for 2 iterations -> paused (the run parks itself), then paused -> done.
  from = c.received().size();
  c.send(msg("step", {{"count", 2}}));
  const std::optional<WsMessage> parked = c.wait_for(
      [](const WsMessage& m) { return m.type() == "status" && m.doc["state"] == "paused"; });
  REQUIRE(parked);
  c.send(msg("stop"));
  const std::optional<WsMessage> last = c.wait_type("done");
  REQUIRE(last);
  CHECK(last->doc["reason"] == "cancelled");
  CHECK(c.texts("error", from).empty());
}

// solving -> solving: a start or set_* mid-run ends the run at a safe point without a done,
// and the next run starts from the change (a second start's started event, then statuses).
TEST_CASE("session phases: a start mid-run replaces the run without a done") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  SessionClient c(server.ws_url());
  json problem = catenoid_problem(300);
  problem["tolerance"] = 1e-12;
  problem["max_iterations"] = 200000;
  c.start(problem);
  REQUIRE(c.wait_for([](const WsMessage& m) { return m.type() == "status" && m.doc["state"] == "running"; }));
  const std::size_t from = c.received().size();
  json second = catenoid_problem(200);
  c.start(second);
  const std::optional<WsMessage> started = c.wait_for([](const WsMessage& m) {
    return m.type() == "event" && m.doc["kind"] == "started";
  });
  REQUIRE(started);
  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  // One done: the second problem's (the first run ended for the start and sent none).
  CHECK(c.texts("done", from).size() == 1);
  CHECK(done->doc["report"]["vertices"].get<int>() < 260);
}
