// The HTTP side of `plateau serve` on a real server on ephemeral ports: /healthz,
// /api/v1/config, /api/v1/openapi.json, /metrics in Prometheus text format, protocol error
// bodies for bad requests, and one log line per request with its id.
#include "server/server_harness.hpp"

#include "plateau/server/http_api.hpp"
#include "plateau/server/server.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <regex>
#include <set>
#include <stdexcept>
#include <string>

namespace {

using namespace plateau::test;
using nlohmann::json;

void check_error_body(const HttpResult& r, int status, const std::string& code,
                      const std::string& pointer) {
  INFO("status " << r.status << ", body " << r.body);
  CHECK(r.status == status);
  CHECK(r.header("Content-Type").find("application/json") == 0);
  const json doc = r.json();
  REQUIRE(doc.is_object());
  CHECK(doc.size() == 3);
  CHECK(doc.value("code", "") == code);
  CHECK(doc.contains("message"));
  CHECK(doc["message"].is_string());
  CHECK_FALSE(doc["message"].get<std::string>().empty());
  CHECK(doc.value("pointer", "?") == pointer);
}

}  // namespace

TEST_CASE("http: /healthz and /api/v1/config describe the running server") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.max_sessions = 7;
  config.max_queued_jobs = 11;
  config.max_vertices = 4321;
  TestServer server(config);

  const HttpResult health = http_get(server.http_port(), "/healthz");
  CHECK(health.status == 200);
  CHECK(health.json().value("status", "") == "ok");
  CHECK_FALSE(health.json().value("version", "").empty());

  const HttpResult r = http_get(server.http_port(), "/api/v1/config");
  REQUIRE(r.status == 200);
  const json c = r.json();
  CHECK(c["protocol"] == 1);
  CHECK(c["http_port"] == server.http_port());
  CHECK(c["ws_port"] == server.server().ws_port());
  // The client is told where to open its session: the host it used, the WebSocket port.
  CHECK(c["websocket_url"] == "ws://127.0.0.1:" + std::to_string(server.server().http_port()) + "/ws");
  CHECK(c["websocket_direct_url"] == "ws://127.0.0.1:" + std::to_string(server.server().ws_port()) + "/");
  CHECK(c["limits"]["max_sessions"] == 7);
  CHECK(c["limits"]["max_queued_jobs"] == 11);
  CHECK(c["limits"]["max_vertices"] == 4321);
  CHECK(c["limits"]["max_message_bytes"] == config.max_message_bytes);
  CHECK(c["limits"].contains("idle_timeout_seconds"));
  CHECK(c["limits"].contains("max_frame_rate"));
  CHECK(c["version"] == health.json()["version"]);
  CHECK(c["result_formats"] == json({"glb", "obj", "off", "ply", "stl"}));
}

TEST_CASE("http: /api/v1/openapi.json is valid JSON that lists every REST path") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  const HttpResult r = http_get(server.http_port(), "/api/v1/openapi.json");
  REQUIRE(r.status == 200);
  const json doc = r.json();
  CHECK(doc["openapi"].get<std::string>().rfind("3.", 0) == 0);
  REQUIRE(doc["paths"].is_object());
  for (const char* path : {"/healthz", "/metrics", "/api/v1/config", "/api/v1/openapi.json",
                           "/api/v1/jobs", "/api/v1/jobs/{id}", "/api/v1/jobs/{id}/result"}) {
    CAPTURE(path);
    CHECK(doc["paths"].contains(path));
  }
  CHECK(doc["paths"]["/api/v1/jobs"].contains("post"));
  CHECK(doc["paths"]["/api/v1/jobs"].contains("get"));
  CHECK(doc["paths"]["/api/v1/jobs/{id}"].contains("delete"));
  // Every schema is a component: the protocol's schemas are flattened (no $id, $schema or $defs
  // left) and every $ref points into #/components/schemas from the document root, as client
  // generators resolve them. tests/web/openapi_test.mjs runs the npm validators on it.
  REQUIRE(doc["components"]["schemas"].is_object());
  for (const char* name : {"Problem", "ProblemCircle", "Report", "Job", "JobTime", "JobView",
                           "ServerMessage", "ServerMessageErrorBody", "ClientMessage", "Error"}) {
    CAPTURE(name);
    CHECK(doc["components"]["schemas"].contains(name));
  }
  int refs = 0;
  std::function<void(const json&, const std::string&)> check_node = [&](const json& node,
                                                                         const std::string& at) {
    if (node.is_object()) {
      for (const auto& [key, value] : node.items()) {
        CAPTURE(at);
        CHECK(key != "$id");
        CHECK(key != "$defs");
        CHECK(key != "$schema");
        if (key == "$ref" && value.is_string()) {
          const std::string reference = value.get<std::string>();
          CAPTURE(reference);
          REQUIRE(reference.rfind("#/components/schemas/", 0) == 0);
          CHECK(doc.contains(json::json_pointer(reference.substr(1))));
          ++refs;
        }
        check_node(value, at + "/" + key);
      }
    } else if (node.is_array()) {
      for (const json& v : node) check_node(v, at + "/[]");
    }
  };
  check_node(doc, "");
  CHECK(refs > 50);
}

TEST_CASE("http: /metrics is Prometheus text with sessions, jobs by state, frames and rate") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  const HttpResult r = http_get(server.http_port(), "/metrics");
  REQUIRE(r.status == 200);
  CHECK(r.header("Content-Type").find("text/plain; version=0.0.4") == 0);
  const std::map<std::string, double> m = parse_prometheus(r.body);
  for (const char* name :
       {"plateau_sessions", "plateau_sessions_max", "plateau_frames_sent_total",
        "plateau_solver_iterations_per_second", "plateau_solver_iterations_total",
        "plateau_http_requests_total", "plateau_jobs{state=\"queued\"}",
        "plateau_jobs{state=\"running\"}", "plateau_jobs{state=\"done\"}",
        "plateau_jobs{state=\"failed\"}", "plateau_jobs{state=\"cancelled\"}"}) {
    CAPTURE(name);
    CHECK(m.count(name) == 1);
  }
  CHECK(m.at("plateau_sessions") == 0);
  CHECK(m.at("plateau_sessions_max") == 12);
  // The counter counts requests: this one is at least the second.
  http_get(server.http_port(), "/healthz");
  CHECK(metric(server.http_port(), "plateau_http_requests_total") >= 3);
}

TEST_CASE("http: unknown routes, wrong methods and oversized bodies get protocol errors") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.max_message_bytes = 4096;
  TestServer server(config);
  const int port = server.http_port();

  check_error_body(http_get(port, "/nope"), 404, "not_found", "");
  check_error_body(http_get(port, "/api/v1/jobs/0123456789abcdef"), 404, "not_found", "");
  check_error_body(http_get(port, "/api/v1/jobs/0123456789abcdef/result"), 404, "not_found", "");
  check_error_body(http_request(port, "DELETE", "/api/v1/jobs/unknown"), 404, "not_found", "");
  const HttpResult put = http_request(port, "PUT", "/api/v1/jobs", "{}");
  check_error_body(put, 405, "method_not_allowed", "");
  CHECK(put.header("Allow") == "GET, POST");
  check_error_body(http_request(port, "POST", "/healthz", "{}"), 405, "method_not_allowed", "");
  check_error_body(http_get(port, "/api/v1/jobs?limit=0"), 400, "invalid_input", "");
  check_error_body(http_get(port, "/api/v1/jobs?state=sleeping"), 400, "invalid_input", "");

  // A body over --max-message-bytes is refused before parsing, with the protocol's body.
  json big = catenoid_problem();
  big["boundaries"][0]["type"] = "polyline";
  big["boundaries"][0].erase("center");
  big["boundaries"][0].erase("normal");
  big["boundaries"][0].erase("radius");
  big["boundaries"][0]["points"] = json::array();
  for (int i = 0; i < 400; ++i) big["boundaries"][0]["points"].push_back({i, 0.5 * i, 0.25});
  REQUIRE(big.dump().size() > 4096);
  const HttpResult too_big = http_request(port, "POST", "/api/v1/jobs", big.dump());
  check_error_body(too_big, 413, "too_large", "");

  // The server is unharmed.
  CHECK(http_get(port, "/healthz").status == 200);
}

TEST_CASE("http: bad problem JSON gives 400 with the JSON pointer of the offending value") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  const int port = server.http_port();
  struct Case {
    std::string body;
    std::string pointer;
  };
  json bad_vertices = catenoid_problem();
  bad_vertices["vertices"] = "many";
  json bad_radius = catenoid_problem();
  bad_radius["boundaries"][1]["radius"] = -1;
  json unknown = catenoid_problem();
  unknown["colour"] = "red";
  json bad_control = catenoid_problem();
  bad_control["control"] = {{"t", "high"}};
  json envelope = {{"problem", bad_vertices}, {"format", "obj"}};
  json bad_format = {{"problem", catenoid_problem()}, {"format", "dwg"}};
  json extra = {{"problem", catenoid_problem()}, {"priority", 1}};
  const std::vector<Case> cases = {
      {bad_vertices.dump(), "/vertices"},
      {bad_radius.dump(), "/boundaries/1/radius"},
      {unknown.dump(), "/colour"},
      {bad_control.dump(), "/control/t"},
      {envelope.dump(), "/problem/vertices"},
      {bad_format.dump(), "/format"},
      {extra.dump(), "/priority"},
      {"[1, 2]", ""},
      {"{\"vertices\": 200,", ""},
      {"", ""},
      {"{\"vertices\": 1, \"vertices\": 2}", "/vertices"},
      // Bytes that are not UTF-8, quoted by the parser's message, still give a 400 body.
      {"{\"vertices\": \xff\xfe}", ""},
      {"{\"\xc3\": 1}", ""},
  };
  for (const Case& c : cases) {
    CAPTURE(c.body.substr(0, 200));
    const HttpResult r = http_request(port, "POST", "/api/v1/jobs", c.body);
    INFO("body: " << r.body);
    CHECK(r.status == 400);
    const json doc = r.json();
    CHECK(doc.value("code", "") == "invalid_input");
    CHECK(doc.value("pointer", "?") == c.pointer);
    CHECK_FALSE(doc.value("message", "").empty());
  }
  // Over the vertex limit: 413 naming the field.
  json huge = catenoid_problem(1000000);
  const HttpResult r = http_request(port, "POST", "/api/v1/jobs", huge.dump());
  check_error_body(r, 413, "too_large", "/vertices");
  // Nothing was queued by any of these.
  const HttpResult list = http_get(port, "/api/v1/jobs");
  REQUIRE(list.status == 200);
  CHECK(list.json()["jobs"].empty());
}

TEST_CASE("http: every request is logged once with its request id, method, path and status") {
  LogCapture log;  // outlives the server: its threads log until they are joined
  TempDir dir;
  {
    TestServer server(test_config(dir.path()));
    const HttpResult a = http_get(server.http_port(), "/healthz");
    const HttpResult b = http_get(server.http_port(), "/nope");
    REQUIRE(a.status == 200);
    const std::string id_a = a.header("X-Request-Id");
    const std::string id_b = b.header("X-Request-Id");
    REQUIRE_FALSE(id_a.empty());
    REQUIRE_FALSE(id_b.empty());
    CHECK(id_a != id_b);
    // The logger runs after the response is written: wait for the line, bounded.
    CHECK(wait_until([&] { return log.lines_with({"http " + id_a + " "}).size() == 1; }, 10s));
    CHECK(wait_until([&] { return log.lines_with({"http " + id_b + " "}).size() == 1; }, 10s));
    CHECK(log.lines_with({"http " + id_a + " ", "GET /healthz 200"}).size() == 1);
    CHECK(log.lines_with({"http " + id_b + " ", "GET /nope 404"}).size() == 1);
  }
}

TEST_CASE("http: a port in use or an unusable data directory fails start cleanly") {
  TempDir dir;
  const int threads = process_threads();
  {
    TestServer first(test_config(dir.path() / "a"));
    plateau::server::ServerConfig taken = test_config(dir.path() / "b");
    taken.port = first.http_port();
    plateau::server::Server second(taken);
    const std::string port = std::to_string(first.http_port());
    CHECK_THROWS_WITH_AS(second.start(), doctest::Contains(port.c_str()), std::runtime_error);
    plateau::server::ServerConfig ws_taken = test_config(dir.path() / "c");
    ws_taken.ws_port = first.server().ws_port();
    plateau::server::Server third(ws_taken);
    CHECK_THROWS_AS(third.start(), std::runtime_error);
    // The first is unharmed.
    CHECK(http_get(first.http_port(), "/healthz").status == 200);
  }
  {
    std::ofstream(dir.path() / "file") << "not a directory";
    plateau::server::Server bad(test_config(dir.path() / "file"));
    CHECK_THROWS(bad.start());
  }
  // Nothing kept running.
  CHECK(process_threads() == threads);
}

TEST_CASE("http: seeded random requests get a status and a JSON body, never a 5xx") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.max_queued_jobs = 4;
  config.max_vertices = 400;  // whatever a corrupted problem asks for stays small
  TestServer server(config);
  const int port = server.http_port();
  const std::vector<std::string> paths = {"/api/v1/jobs",
                                          "/api/v1/jobs/",
                                          "/api/v1/jobs/x",
                                          "/api/v1/jobs/x/result",
                                          "/api/v1/jobs?limit=5&offset=1",
                                          "/api/v1/jobs?state=done",
                                          "/metrics",
                                          "/healthz",
                                          "/api/v1/config",
                                          "/api/v1/schemas/problem.schema.json",
                                          "/api/v1/schemas/../x",
                                          "/api/v1/jobs/%ff%fe",
                                          "/api/v1/jobs/x/result?format=%c3",
                                          "/%00"};
  const std::vector<std::string> methods = {"GET", "POST", "PUT", "DELETE"};
  const std::string valid = catenoid_problem(150).dump();
  std::mt19937 random(777);
  for (int i = 0; i < 150; ++i) {
    const std::string method = methods[random() % methods.size()];
    const std::string path = paths[random() % paths.size()];
    std::string body = valid;
    for (int k = 0; k < 3; ++k) {
      const std::size_t at = random() % body.size();
      if (random() % 2) {
        body[at] = static_cast<char>(random() % 256);
      } else {
        body.erase(at, 1 + random() % 10);
      }
    }
    CAPTURE(method);
    CAPTURE(path);
    CAPTURE(body.substr(0, 200));
    const HttpResult r = http_request(port, method, path, body);
    REQUIRE(r.status >= 200);
    CHECK(r.status < 500);
    if (r.status >= 400) {
      const json doc = r.json();
      CHECK(doc.contains("code"));
      CHECK(doc.contains("pointer"));
    }
  }
  CHECK(http_get(port, "/healthz").status == 200);
}
