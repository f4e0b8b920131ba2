// The one solve entry point (engine/solve.hpp): the CLI, a REST job and a live session run the
// same small process through engine::solve and write the same report, field for field (all on
// one OpenMP thread, so the runs are the same computation).
#include "server/server_harness.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include <cstdlib>
#include <set>
#include <string>

namespace {

using namespace plateau::test;
using nlohmann::json;

// The catenoid rings at z = +-0.5 pulled apart to +-0.6 in 2 steps, on 300 vertices.
json small_process() {
  json p = catenoid_problem(300);
  p["boundaries"] = catenoid_rings(0.5, -0.5);
  p["process"] = {{"to", catenoid_rings(0.6, -0.6)}, {"steps", 2}};
  return p;
}

// Fields that say where and when a run happened, not what it computed.
const std::set<std::string> kCircumstance = {"seconds", "version", "mesh_file"};

void check_same(const json& a, const json& b, const std::string& where) {
  CAPTURE(where);
  if (a.is_object()) {
    REQUIRE(b.is_object());
    std::set<std::string> ka, kb;
    for (auto it = a.begin(); it != a.end(); ++it)
      if (!kCircumstance.count(it.key())) ka.insert(it.key());
    for (auto it = b.begin(); it != b.end(); ++it)
      if (!kCircumstance.count(it.key())) kb.insert(it.key());
    CHECK(ka == kb);
    for (const std::string& k : ka)
      if (b.contains(k)) check_same(a[k], b[k], where + "/" + k);
    return;
  }
  if (a.is_array()) {
    REQUIRE(b.is_array());
    REQUIRE(a.size() == b.size());
    for (std::size_t i = 0; i < a.size(); ++i) check_same(a[i], b[i], where + "/" + std::to_string(i));
    return;
  }
  CHECK(a == b);
}

}  // namespace

TEST_CASE("one solve entry point: the CLI, a job and a session report a process field for field") {
  const json problem = small_process();

  // The CLI.
  TempDir dir("plateau-entry");
  dir.write("p.json", problem.dump());
  const std::string command = "cd '" + dir.path().string() + "' && OMP_NUM_THREADS=1 '" PLATEAU_BINARY
                              "' solve p.json -o out.obj --report r.json -q >stdout.txt 2>stderr.txt";
  const int status = std::system(command.c_str());
  INFO("stderr: " << read_file(dir / "stderr.txt"));
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);
  const json cli = json::parse(read_file(dir / "r.json"));

  TempDir data;
  TestServer server(test_config(data.path()));
  // A REST job.
  const int port = server.http_port();
  const HttpResult submitted = http_request(port, "POST", "/api/v1/jobs", problem.dump());
  REQUIRE(submitted.status == 202);
  const std::string id = submitted.json()["id"];
  json record;
  REQUIRE(wait_until(
      [&] {
        record = http_get(port, "/api/v1/jobs/" + id).json();
        return record["state"] != "queued" && record["state"] != "running";
      },
      std::chrono::minutes(5), std::chrono::milliseconds(100)));
  REQUIRE(record["state"] == "done");
  const json job = record["report"];

  // A session.
  SessionClient c(server.ws_url());
  c.start(problem);
  const std::optional<WsMessage> done = c.wait_type("done", std::chrono::minutes(5));
  REQUIRE(done);
  const json session = done->doc["report"];

  // The process ran its steps, and "iterations" is the global count in all three.
  REQUIRE(cli.contains("process"));
  CHECK(cli["process"]["steps_done"] == 2);
  int total = 0;
  for (const json& s : cli["process"]["per_step"]) total += s["iteration"].get<int>();
  CHECK(cli["iterations"] == total);
  check_same(cli, job, "cli vs job");
  check_same(cli, session, "cli vs session");
}
