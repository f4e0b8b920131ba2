// Boundary processes (paper Figure 12) through everything that runs a problem: the
// CLI, a REST job and a live session. The process is examples/catenoid_process.json: rings of
// radius R = cosh(0.6) = 1.1854652182 at z = +-0.4 pulled apart to +-0.6 in 3 steps, each step
// warm-started from the last; every solve must land on the catenoid spanning its rings.
#include "server/server_harness.hpp"

#include "plateau/engine/io.hpp"
#include "plateau/protocol/frame.hpp"
#include "plateau/protocol/job_json.hpp"
#include "plateau/protocol/messages.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

namespace {

using namespace plateau::test;
using nlohmann::json;
namespace engine = plateau::engine;
namespace protocol = plateau::protocol;
namespace fs = std::filesystem;

constexpr double kRingRadius = 1.1854652182;  // cosh(0.6)

json process_problem() {
  return json::parse(read_file(fs::path(PLATEAU_SOURCE_DIR) / "examples" / "catenoid_process.json"));
}

// Half the ring distance after step k of 3: 0.4, 0.4667, 0.5333, 0.6.
double half_height(int step) { return 0.4 + 0.2 * step / 3.0; }

// Area of the stable catenoid r = c cosh(z / c) through rings of radius R at z = +-h: c is the
// larger root of c cosh(h / c) = R (bisection between the fold and R, where the function
// increases), and the area is pi c (2h + c sinh(2h / c)) (docs/METHOD.md section 8; c = 1, h = 0.6
// gives pi (1.2 + sinh 1.2) = 8.512024).
double catenoid_area(double h, double R) {
  // f(c) = c cosh(h / c) - R has its minimum at c = h / 1.19967864 (x tanh x = 1).
  double lo = h / 1.19967864, hi = R;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (mid * std::cosh(h / mid) < R ? lo : hi) = mid;
  }
  const double c = 0.5 * (lo + hi);
  return M_PI * c * (2.0 * h + c * std::sinh(2.0 * h / c));
}

double z_extent(const engine::Mesh& m, bool top) {
  double z = top ? -1e300 : 1e300;
  for (int v = 0; v < m.num_vertices(); ++v) {
    z = top ? std::max(z, m.point(v).z()) : std::min(z, m.point(v).z());
  }
  return z;
}

struct Run {
  int code = -1;
  std::string err;
};

Run run_plateau(const TempDir& dir, const std::string& args) {
  const std::string command = "cd '" + dir.path().string() + "' && '" PLATEAU_BINARY "' " + args +
                              " >stdout.txt 2>stderr.txt";
  const int status = std::system(command.c_str());
  Run run;
  run.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  run.err = read_file(dir / "stderr.txt");
  return run;
}

// The report's process block: 3 steps done, one status per solve, each on its catenoid. The
// discrete films (1000 vertices) sit within 0.3 % of the smooth area at every step (measured:
// 5.84101 / 6.76255 / 7.65613 / 8.51405 against 5.84074 / 6.76113 / 7.65393 / 8.51202, at most
// 0.03 % off).
void check_process_report(const json& report) {
  INFO("report: " << report.dump().substr(0, 1500));
  REQUIRE(report.contains("process"));
  const json& process = report["process"];
  CHECK(process["steps"] == 3);
  CHECK(process["steps_done"] == 3);
  REQUIRE(process["per_step"].size() == 4);
  for (int k = 0; k <= 3; ++k) {
    CAPTURE(k);
    const json& s = process["per_step"][k];
    CHECK(s["step"] == k);
    CHECK(s["iteration"].get<int>() > 0);
    CHECK(s["orientable"] == true);
    CHECK(s["components"] == 1);
    CHECK(s["area"].get<double>() ==
          doctest::Approx(catenoid_area(half_height(k), kRingRadius)).epsilon(0.003));
  }
  // The areas grow as the rings move apart (3.98 -> 8.51 over the steps, analytically).
  CHECK(process["per_step"][3]["area"].get<double>() > process["per_step"][0]["area"].get<double>());
  CHECK(report["converged"] == true);
  CHECK(report["orientable"] == true);
  CHECK(report["area"].get<double>() == doctest::Approx(8.512024).epsilon(0.003));
  // Every event carries its step.
  for (const json& e : report["events"]) {
    CHECK(e.contains("step"));
    CHECK(e["step"].get<int>() <= 3);
  }
}

}  // namespace

TEST_CASE("process: the analytic catenoid areas the process tests use") {
  // c = 1 at h = 0.6 by construction of R = cosh(0.6).
  CHECK(catenoid_area(0.6, kRingRadius) == doctest::Approx(M_PI * (1.2 + std::sinh(1.2))).epsilon(1e-9));
  // Closer rings: a smaller area, a little below the cylinder through the rings (2 pi R 2h =
  // 5.9588 at h = 0.4: the neck pulls in only slightly when the rings are close).
  CHECK(catenoid_area(0.4, kRingRadius) < catenoid_area(0.5, kRingRadius));
  CHECK(catenoid_area(0.4, kRingRadius) < 2 * M_PI * kRingRadius * 0.8);
  CHECK(catenoid_area(0.4, kRingRadius) > 0.95 * 2 * M_PI * kRingRadius * 0.8);
}

TEST_CASE("process: plateau solve runs every step and reports each") {
  TempDir dir("plateau-process");
  dir.write("p.json", process_problem().dump());
  const Run run = run_plateau(dir, "solve p.json -o out.obj --report r.json");
  INFO("stderr: " << run.err);
  REQUIRE(run.code == 0);
  // The progress line names the step; the summary the steps done.
  CHECK(run.err.find("step 3/3") != std::string::npos);
  CHECK(run.err.find("process: 3 of 3 steps") != std::string::npos);
  const json report = json::parse(read_file(dir / "r.json"));
  check_process_report(report);
  // The mesh spans the final rings.
  const engine::Mesh mesh = engine::read_mesh_file((dir / "out.obj").string());
  CHECK(z_extent(mesh, true) == doctest::Approx(0.6).epsilon(1e-9));
  CHECK(z_extent(mesh, false) == doctest::Approx(-0.6).epsilon(1e-9));
}

TEST_CASE("process: a bad process is refused before any work, at its pointer") {
  TempDir dir("plateau-process");
  json p = process_problem();
  p["process"]["to"][1]["normal"] = {0, 0, -1};
  dir.write("p.json", p.dump());
  const Run run = run_plateau(dir, "solve p.json -o out.obj");
  CHECK(run.code == 2);
  CHECK(run.err.find("/process/to/1/normal") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "out.obj"));
}

TEST_CASE("process: a REST job runs the process, its status names the step") {
  LogCapture log;
  TempDir dir;
  TestServer server(test_config(dir.path()));
  const int port = server.http_port();
  const HttpResult submitted = http_request(port, "POST", "/api/v1/jobs", process_problem().dump());
  INFO("body: " << submitted.body);
  REQUIRE(submitted.status == 202);
  const std::string id = submitted.json()["id"];
  json last;
  std::vector<int> steps_seen;
  double last_progress = 0.0;
  const bool finished = wait_until(
      [&] {
        const HttpResult r = http_get(port, "/api/v1/jobs/" + id);
        if (r.status != 200) return false;
        last = r.json();
        CHECK_NOTHROW(protocol::parse_job_record(last));
        if (last["state"] == "running" && last["status"].is_object()) {
          // A process job's live status carries its step; progress never goes back.
          CHECK(last["status"].contains("step"));
          if (last["status"].contains("step")) steps_seen.push_back(last["status"]["step"]);
          CHECK(last["progress"].get<double>() >= last_progress);
          last_progress = last["progress"];
        }
        const std::string state = last["state"];
        return state == "done" || state == "failed" || state == "cancelled";
      },
      kWait, std::chrono::milliseconds(20));
  INFO("last record: " << last.dump().substr(0, 800));
  REQUIRE(finished);
  REQUIRE(last["state"] == "done");
  CHECK(last["progress"] == 1.0);
  check_process_report(last["report"]);
  CHECK(std::is_sorted(steps_seen.begin(), steps_seen.end()));
  for (int s : steps_seen) CHECK((s >= 0 && s <= 3));
}

TEST_CASE("process: a session streams the steps, refuses boundary changes meanwhile, then "
          "continues at the boundaries reached") {
  LogCapture log;
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.frame_rate = 240;
  TestServer server(config);
  SessionClient c(server.ws_url());
  json problem = process_problem();
  problem["polish"] = false;  // interactive
  c.start(problem, {{"max_frame_rate", 240}});
  // Paused at once (the pause is handled after the first iteration): a boundary change while
  // the process holds the boundaries is a bad_state; so is a control change.
  c.send({{"protocol", 1}, {"type", "pause"}});
  c.send({{"protocol", 1}, {"type", "set_boundaries"}, {"boundaries", catenoid_rings(0.5, -0.5)}});
  const std::optional<WsMessage> refused = c.wait_type("error");
  REQUIRE(refused);
  CHECK(refused->doc["code"] == "bad_state");
  CHECK(refused->doc["message"].get<std::string>().find("process") != std::string::npos);
  c.send({{"protocol", 1}, {"type", "set_control"}, {"control", {{"t", 0.1}}}});
  const std::optional<WsMessage> refused_control = c.wait_type("error");
  REQUIRE(refused_control);
  CHECK(refused_control->doc["code"] == "bad_state");
  c.send({{"protocol", 1}, {"type", "resume"}});

  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  CHECK(done->doc["reason"] == "converged");
  CHECK_NOTHROW(protocol::parse_server_message(done->bytes));
  const json& report = done->doc["report"];
  REQUIRE(report.contains("process"));
  CHECK(report["process"]["steps_done"] == 3);
  REQUIRE(report["process"]["per_step"].size() == 4);
  CHECK(report["area"].get<double>() == doctest::Approx(8.512024).epsilon(0.003));
  // The session's iteration counter runs on over the steps: the report counts them all.
  int total = 0;
  for (const json& s : report["process"]["per_step"]) total += s["iteration"].get<int>();
  CHECK(report["iterations"] == total);

  // One process_step event per solve, in order; status messages carry the step, never going
  // back, and their iteration never decreases.
  std::vector<int> event_steps;
  for (const json& e : c.texts("event")) {
    if (e["kind"] == protocol::kEventProcessStep) {
      event_steps.push_back(e["data"]["step"]);
      CHECK(e["data"]["steps"] == 3);
    }
  }
  CHECK(event_steps == std::vector<int>{0, 1, 2, 3});
  int last_step = -1, last_iteration = -1;
  for (const json& s : c.texts("status")) {
    CHECK_NOTHROW(protocol::parse_server_message_json(s));
    REQUIRE(s.contains("step"));
    CHECK(s["step"].get<int>() >= last_step);
    CHECK(s["iteration"].get<int>() >= last_iteration);
    last_step = s["step"];
    last_iteration = s["iteration"];
  }
  CHECK(last_step == 3);
  // Frames carry the step in their extras too.
  const std::vector<std::string> frames = c.frames();
  REQUIRE_FALSE(frames.empty());
  CHECK(protocol::decode_frame_glb(frames.back()).extras["step"] == 3);

  // The process has run: the session holds the film on the final rings, and takes a control
  // change like any other film (an ordinary run from there, without a step).
  const std::size_t before = c.received().size();
  c.send({{"protocol", 1}, {"type", "set_control"}, {"control", {{"t", 0}}}});
  const std::optional<WsMessage> again = c.wait_type("done");
  REQUIRE(again);
  CHECK(again->doc["reason"] == "converged");
  CHECK_FALSE(again->doc["report"].contains("process"));
  for (const json& s : c.texts("status", before)) CHECK_FALSE(s.contains("step"));
  c.send({{"protocol", 1}, {"type", "export"}, {"format", "obj"}});
  const std::optional<WsMessage> exported = c.wait_type("export_result");
  REQUIRE(exported);
  const engine::Mesh mesh = engine::read_mesh_string(exported->doc["data"].get<std::string>(),
                                                     engine::MeshFormat::Obj, "export");
  CHECK(z_extent(mesh, true) == doctest::Approx(0.6).epsilon(1e-9));
  CHECK(z_extent(mesh, false) == doctest::Approx(-0.6).epsilon(1e-9));
}
