// The CLI and the REST jobs on problems whose control leaves no stable film: a closed surface
// under t = 0 shrinks away (stop reason no_film), a closed bubble under pressure control runs
// away (diverged). Both are the problem's own limit: CLI exit 3 (not 1, "internal failure"),
// and a job that ends failed with the message.
#include "server/server_harness.hpp"

#include "support/temp_dir.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>

#include <cstdlib>
#include <string>

namespace {

using namespace plateau::test;
using nlohmann::json;

struct Run {
  int code = -1;
  std::string err;
};

Run run_plateau(const TempDir& dir, const std::string& args) {
  const std::string command = "cd '" + dir.path().string() + "' && '" PLATEAU_BINARY "' " + args +
                              " >stdout.txt 2>stderr.txt";
  const int status = std::system(command.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read_file(dir / "stderr.txt")};
}

// No boundary: the automatic initial surface is a sphere; t = 0 shrinks it to nothing.
const json kClosedAtZeroT = {{"vertices", 200}, {"control", {{"t", 0}}}, {"max_iterations", 100000}};

// A cap on the unit ring under p = 3: no cap on it has a pressure above 2 (the hemisphere), so
// the film inflates without bound. (A closed bubble under pressure is refused before the run.)
const json kRunaway = {
    {"boundaries",
     json::array({{{"type", "circle"}, {"center", {0, 0, 0}}, {"normal", {0, 0, 1}}, {"radius", 1}}})},
    {"initial", {{"type", "disk"}}},
    {"vertices", 300},
    {"control", {{"pressure", 3}}},
    {"max_iterations", 200000}};

json wait_finished(int port, const std::string& id) {
  json last;
  const bool done = wait_until(
      [&] {
        const HttpResult r = http_get(port, "/api/v1/jobs/" + id);
        if (r.status != 200) return false;
        last = r.json();
        const std::string s = last.value("state", "");
        return s == "done" || s == "failed" || s == "cancelled";
      },
      kWait, 50ms);
  INFO("last: " << last.dump());
  REQUIRE(done);
  return last;
}

}  // namespace

TEST_CASE("no film: the CLI exits 3 with a no_film message for a closed surface under t = 0") {
  TempDir dir;
  dir.write("closed.json", kClosedAtZeroT.dump());
  const Run run = run_plateau(dir, "solve closed.json -o out.obj --report report.json --quiet");
  INFO(run.err);
  CHECK(run.code == 3);
  CHECK(run.err.find("no_film") != std::string::npos);
  CHECK(run.err.find("no film: ") != std::string::npos);
  const json report = json::parse(read_file(dir / "report.json"));
  CHECK(report["stop_reason"] == "no_film");
  CHECK(report["converged"] == false);
}

TEST_CASE("no film: the CLI exits 3, not 1, when the user's pressure control diverges") {
  TempDir dir;
  dir.write("runaway.json", kRunaway.dump());
  const Run run = run_plateau(dir, "solve runaway.json -o out.obj --quiet");
  INFO(run.err);
  CHECK(run.code == 3);
  CHECK(run.err.find("diverged") != std::string::npos);
}

TEST_CASE("no film: a REST job for a closed surface under t = 0 ends failed with the message") {
  TempDir dir;
  TestServer server(test_config(dir / "data"));
  const int port = server.http_port();
  const HttpResult r = http_request(port, "POST", "/api/v1/jobs", kClosedAtZeroT.dump());
  INFO(r.body);
  REQUIRE(r.status == 202);
  const json job = wait_finished(port, r.json().value("id", ""));
  CHECK(job["state"] == "failed");
  REQUIRE(job["error"].is_object());
  CHECK(job["error"]["code"] == "limit");
  CHECK(job["error"]["message"].get<std::string>().find("no film") != std::string::npos);
  CHECK(job["report"]["stop_reason"] == "no_film");
}
