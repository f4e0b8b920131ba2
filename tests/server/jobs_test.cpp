// REST batch jobs on a real server on ephemeral ports: a job's whole life (submit, poll
// to done, fetch the result in every format and decode it), cancel, a full queue answering 429
// with Retry-After, and a restart on the same data directory that keeps finished jobs and runs
// unfinished ones again.
#include "server/server_harness.hpp"

#include "plateau/engine/io.hpp"
#include "plateau/protocol/frame.hpp"
#include "plateau/protocol/job_json.hpp"
#include "plateau/server/job_store.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>

namespace {

using namespace plateau::test;
using nlohmann::json;
namespace engine = plateau::engine;
namespace protocol = plateau::protocol;

// A job that keeps a worker busy until it is cancelled or interrupted: 4000 vertices on one
// OpenMP thread take far longer than any test waits, and time_limit bounds it if nothing does.
json long_problem(double time_limit = 120) {
  json p = catenoid_problem(4000, 7);
  p["tolerance"] = 1e-12;
  p["time_limit"] = time_limit;
  return p;
}

std::string submit(int port, const json& body) {
  const HttpResult r = http_request(port, "POST", "/api/v1/jobs", body.dump());
  INFO("body: " << r.body);
  REQUIRE(r.status == 202);
  const json doc = r.json();
  const std::string id = doc.value("id", "");
  REQUIRE_FALSE(id.empty());
  CHECK(doc["url"] == "/api/v1/jobs/" + id);
  CHECK(r.header("Location") == "/api/v1/jobs/" + id);
  CHECK(doc["state"] == "queued");
  // The record is the protocol's: it reads back with the strict parser.
  CHECK_NOTHROW(protocol::parse_job_record(doc));
  return id;
}

json get_job(int port, const std::string& id) {
  const HttpResult r = http_get(port, "/api/v1/jobs/" + id);
  INFO("body: " << r.body);
  REQUIRE(r.status == 200);
  return r.json();
}

// Polls the job until its state is one of `states`; fails the test after the bound.
json wait_state(int port, const std::string& id, const std::vector<std::string>& states,
                std::chrono::milliseconds timeout = kWait) {
  json last;
  const bool reached = wait_until(
      [&] {
        last = get_job(port, id);
        const std::string s = last.value("state", "");
        return std::find(states.begin(), states.end(), s) != states.end();
      },
      timeout, 50ms);
  INFO("last record: " << last.dump().substr(0, 600));
  REQUIRE(reached);
  return last;
}

engine::Mesh fetch_mesh(int port, const std::string& id, const std::string& format) {
  const HttpResult r = http_get(port, "/api/v1/jobs/" + id + "/result?format=" + format);
  INFO("format " << format << ": " << r.body.substr(0, 200));
  REQUIRE(r.status == 200);
  CHECK(r.header("Content-Disposition").find(id + "." + format) != std::string::npos);
  return engine::read_mesh_string(r.body, engine::parse_mesh_format(format, "format"), format);
}

}  // namespace

TEST_CASE("jobs: a job's whole life: submit, poll to done, fetch every result format") {
  LogCapture log;
  TempDir dir;
  TestServer server(test_config(dir.path()));
  const int port = server.http_port();

  const std::string id = submit(port, {{"problem", catenoid_problem(200)}, {"format", "ply"}});
  const json done = wait_state(port, id, {"done", "failed", "cancelled"});
  REQUIRE(done["state"] == "done");
  CHECK(done["progress"] == 1.0);
  CHECK(done["error"].is_null());
  CHECK(done["status"].is_null());
  CHECK_NOTHROW(protocol::parse_job_record(done));
  const json& report = done["report"];
  REQUIRE(report.is_object());
  CHECK(report["converged"] == true);
  CHECK(report["iterations"].get<int>() > 0);
  CHECK(report["boundary_loops"] == 2);
  const int vertices = report["vertices"];
  const int faces = report["faces"];
  CHECK(vertices > 150);
  CHECK(vertices < 260);
  // Rings of radius cosh(0.6) = 1.1854652182 at z = +-0.6 span the catenoid r = cosh(z) of area
  // pi (1.2 + sinh(1.2)) = 8.5121; the 200-vertex film comes within a percent of it.
  CHECK(report["area"].get<double>() == doctest::Approx(8.5121).epsilon(0.01));

  // The default format is the one the envelope asked for.
  const HttpResult by_default = http_get(port, "/api/v1/jobs/" + id + "/result");
  REQUIRE(by_default.status == 200);
  CHECK(by_default.header("Content-Disposition").find(id + ".ply") != std::string::npos);

  // glb decodes with the protocol's frame decoder (plain, no Draco: a download).
  const HttpResult glb = http_get(port, "/api/v1/jobs/" + id + "/result?format=glb");
  REQUIRE(glb.status == 200);
  CHECK(glb.header("Content-Type") == "model/gltf-binary");
  const protocol::DecodedFrame frame = protocol::decode_frame_glb(glb.body);
  CHECK_FALSE(frame.draco);
  CHECK(static_cast<int>(frame.positions.size()) == 3 * vertices);
  CHECK(static_cast<int>(frame.indices.size()) == 3 * faces);

  // obj, off, ply, stl decode with the engine's readers, with the report's counts, and agree.
  const engine::Mesh obj = fetch_mesh(port, id, "obj");
  CHECK(obj.num_vertices() == vertices);
  CHECK(obj.num_faces() == faces);
  for (const char* format : {"off", "ply", "stl"}) {
    CAPTURE(format);
    const engine::Mesh m = fetch_mesh(port, id, format);
    CHECK(m.num_faces() == faces);
    CHECK(m.num_vertices() == vertices);
    double worst = 0.0;
    for (int f = 0; f < faces && m.num_vertices() == vertices; ++f) {
      for (int k = 0; k < 3; ++k) {
        worst = std::max(worst, (m.point(m.faces[f][k]) - obj.point(obj.faces[f][k])).norm());
      }
    }
    CHECK(worst < 1e-5);  // stl stores floats; the others are exact
  }
  // glb positions are the obj's (floats, same order).
  double worst = 0.0;
  for (int v = 0; v < vertices; ++v) {
    for (int k = 0; k < 3; ++k) {
      worst = std::max(worst, std::abs(frame.positions[3 * v + k] - obj.point(v)[k]));
    }
  }
  CHECK(worst < 1e-5);

  const HttpResult bad = http_get(port, "/api/v1/jobs/" + id + "/result?format=dwg");
  CHECK(bad.status == 400);
  CHECK(bad.json()["code"] == "invalid_input");

  // The list shows it; the metrics count it.
  const HttpResult list = http_get(port, "/api/v1/jobs?state=done");
  REQUIRE(list.status == 200);
  REQUIRE(list.json()["jobs"].size() == 1);
  CHECK(list.json()["jobs"][0]["id"] == id);
  CHECK(metric(port, "plateau_jobs{state=\"done\"}") == 1);
  CHECK(metric(port, "plateau_jobs_submitted_total") == 1);
  CHECK(metric(port, "plateau_solver_iterations_total") >= report["iterations"].get<double>());

  // One log line per job event, with its id.
  CHECK(log.lines_with({"job " + id + ": submitted"}).size() == 1);
  CHECK(log.lines_with({"job " + id + ": running"}).size() == 1);
  CHECK(log.lines_with({"job " + id + ": done"}).size() == 1);
  const std::string text = log.text();
  CHECK(text.find("job " + id + ": submitted") < text.find("job " + id + ": running"));
  CHECK(text.find("job " + id + ": running") < text.find("job " + id + ": done"));
}

TEST_CASE("jobs: a full queue answers 429 with Retry-After, cancel stops queued and running jobs") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.workers = 1;
  config.max_queued_jobs = 1;
  TestServer server(config);
  const int port = server.http_port();

  const std::string running = submit(port, long_problem());
  const json r1 = wait_state(port, running, {"running"});
  const std::string queued = submit(port, catenoid_problem(150));
  CHECK(get_job(port, queued)["state"] == "queued");

  // One running, one queued, the queue holds one: the next is refused.
  const HttpResult full = http_request(port, "POST", "/api/v1/jobs", catenoid_problem(150).dump());
  REQUIRE(full.status == 429);
  CHECK(full.json()["code"] == "limit");
  const std::string retry = full.header("Retry-After");
  REQUIRE_FALSE(retry.empty());
  CHECK(std::stoi(retry) >= 1);
  CHECK(metric(port, "plateau_jobs_rejected_total") == 1);

  // A running job reports live progress while it runs.
  const json live = wait_state(port, running, {"running"});
  wait_until([&] { return !get_job(port, running)["status"].is_null(); }, kWait, 50ms);
  const json with_status = get_job(port, running);
  REQUIRE(with_status["status"].is_object());
  CHECK(with_status["status"]["vertices"].get<int>() > 3000);

  // Cancel the queued one, then the running one.
  const HttpResult c1 = http_request(port, "DELETE", "/api/v1/jobs/" + queued);
  REQUIRE(c1.status == 200);
  CHECK(c1.json()["state"] == "cancelled");
  const HttpResult c2 = http_request(port, "DELETE", "/api/v1/jobs/" + running);
  REQUIRE(c2.status == 200);
  CHECK(c2.json()["state"] == "cancelled");
  // The worker lets go after its current iteration and the job stays cancelled.
  REQUIRE(wait_until([&] { return metric(port, "plateau_jobs{state=\"running\"}") == 0; }));
  CHECK(get_job(port, running)["state"] == "cancelled");
  CHECK(get_job(port, queued)["state"] == "cancelled");
  // Cancelling twice is harmless; a cancelled job has no result.
  CHECK(http_request(port, "DELETE", "/api/v1/jobs/" + running).status == 200);
  const HttpResult no_result = http_get(port, "/api/v1/jobs/" + running + "/result");
  CHECK(no_result.status == 409);
  CHECK(no_result.json()["code"] == "bad_state");

  // The worker is free again: a new job runs to done.
  const std::string next = submit(port, catenoid_problem(150));
  CHECK(wait_state(port, next, {"done", "failed", "cancelled"})["state"] == "done");
  // A finished job cannot be cancelled, only purged.
  const HttpResult late = http_request(port, "DELETE", "/api/v1/jobs/" + next);
  CHECK(late.status == 409);
  CHECK(late.json()["code"] == "bad_state");
  CHECK(http_request(port, "DELETE", "/api/v1/jobs/" + next + "?purge=true").status == 204);
  CHECK(http_get(port, "/api/v1/jobs/" + next).status == 404);
  CHECK(http_get(port, "/api/v1/jobs/" + next + "/result").status == 404);
  // A purged job's files are gone too.
  for (const auto& entry : std::filesystem::directory_iterator(dir.path() / "results")) {
    CHECK(entry.path().filename().string().rfind(next, 0) != 0);
  }

  const HttpResult list = http_get(port, "/api/v1/jobs");
  REQUIRE(list.status == 200);
  const json jobs = list.json()["jobs"];
  REQUIRE(jobs.size() == 2);
  CHECK(jobs[0]["id"] == queued);  // newest first
  CHECK(jobs[1]["id"] == running);
  CHECK(http_get(port, "/api/v1/jobs?state=cancelled&limit=1").json()["jobs"].size() == 1);
}

TEST_CASE("jobs: a restart keeps finished jobs and their results and runs unfinished ones again") {
  LogCapture log;
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.workers = 1;
  std::string finished, interrupted, waiting, obj_before;
  {
    TestServer first(config);
    const int port = first.http_port();
    finished = submit(port, catenoid_problem(150, 3));
    REQUIRE(wait_state(port, finished, {"done", "failed"})["state"] == "done");
    const HttpResult obj = http_get(port, "/api/v1/jobs/" + finished + "/result?format=obj");
    REQUIRE(obj.status == 200);
    obj_before = obj.body;
    // Long enough to be caught running at the stop, short enough to finish after the restart.
    interrupted = submit(port, long_problem(3.0));
    waiting = submit(port, catenoid_problem(150, 4));
    wait_state(port, interrupted, {"running"});
  }  // stopped: the running job is interrupted, the queued one never started

  {
    // The database as the stopped server left it.
    plateau::server::SqliteJobStore store(dir.path() / "jobs.sqlite");
    CHECK(store.find(finished)->state == protocol::JobState::Done);
    CHECK(store.find(interrupted)->state == protocol::JobState::Queued);  // its lease released
    CHECK(store.find(waiting)->state == protocol::JobState::Queued);
  }

  TestServer second(config);
  const int port = second.http_port();
  // The finished job is still there, with the same result.
  const json kept = get_job(port, finished);
  CHECK(kept["state"] == "done");
  CHECK(kept["report"].is_object());
  const HttpResult obj = http_get(port, "/api/v1/jobs/" + finished + "/result?format=obj");
  REQUIRE(obj.status == 200);
  CHECK(obj.body == obj_before);
  // The other two were queued again and run to the end in submission order.
  CHECK(log.lines_with({"2 unfinished job(s) queued again"}).size() == 1);
  const json again = get_job(port, interrupted);
  CHECK((again["state"] == "queued" || again["state"] == "running"));
  const json a = wait_state(port, interrupted, {"done", "failed", "cancelled"});
  CHECK(a["state"] == "done");
  CHECK(a["report"]["stop_reason"] == "time_limit");
  const json b = wait_state(port, waiting, {"done", "failed", "cancelled"});
  CHECK(b["state"] == "done");
  CHECK(b["report"]["converged"] == true);
  CHECK(http_get(port, "/api/v1/jobs/" + waiting + "/result?format=stl").status == 200);
  // The interrupted job ran twice: the log shows it started in both processes.
  CHECK(log.lines_with({"job " + interrupted + ": running"}).size() == 2);
  CHECK(log.lines_with({"job " + interrupted + ": interrupted by shutdown"}).size() == 1);
}

TEST_CASE("jobs: a problem the engine would reject is refused at submission, naming the field") {
  TempDir dir;
  TestServer server(test_config(dir.path()));
  const int port = server.http_port();
  // Well-formed JSON, but a tube needs two rings: refused before it takes a queue slot.
  json problem = catenoid_problem(150);
  problem["boundaries"].erase(1);
  const HttpResult r = http_request(port, "POST", "/api/v1/jobs", problem.dump());
  CHECK(r.status == 400);
  CHECK(r.json()["code"] == "invalid_input");
  CHECK(r.json()["pointer"] == "/boundaries");
  // Inside an envelope the pointer says where in the envelope.
  const HttpResult e =
      http_request(port, "POST", "/api/v1/jobs", json{{"problem", problem}}.dump());
  CHECK(e.status == 400);
  CHECK(e.json()["pointer"] == "/problem/boundaries");
  CHECK(http_get(port, "/api/v1/jobs").json()["jobs"].empty());
  // The worker is free for the next good one.
  const std::string next = submit(port, catenoid_problem(150));
  CHECK(wait_state(port, next, {"done", "failed", "cancelled"})["state"] == "done");
}
