// The job store's claims under a lease (the SQLite store; the PostgreSQL one is exercised
// against a real server in tests/deploy), its versioned migration of an older file,
// `plateau serve --store` errors that name the store and the setting, and the drain that
// SIGTERM starts (sessions told going_away, /healthz 503, jobs finished or released).
#include "server/server_harness.hpp"

#include "plateau/server/job_store.hpp"

#include <doctest/doctest.h>
#include <sqlite3.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>

namespace {

using namespace plateau::test;
namespace fs = std::filesystem;
namespace server = plateau::server;
namespace protocol = plateau::protocol;

server::StoredJob queued_job(const std::string& id) {
  server::StoredJob job;
  job.id = id;
  job.state = protocol::JobState::Queued;
  job.problem = "{\"vertices\": 100}";
  job.created_ms = job.updated_ms = 1000;
  return job;
}

int serve_exit(const TempDir& dir, const std::string& args, std::string& err) {
  const std::string command = "'" PLATEAU_BINARY "' serve --port 0 --ws-port 0 --data '" +
                              (dir / "data").string() + "' " + args + " >'" +
                              (dir / "out.txt").string() + "' 2>'" + (dir / "err.txt").string() +
                              "'";
  const int status = std::system(command.c_str());
  err = read_file(dir / "err.txt");
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

TEST_CASE("job store: claims in submission order under a lease, and only the holder records the end") {
  TempDir dir;
  server::SqliteJobStore store(dir / "jobs.sqlite");
  store.insert(queued_job("a"));
  store.insert(queued_job("b"));

  const auto first = store.claim("replica-1", 60000);
  REQUIRE(first);
  CHECK(first->id == "a");
  CHECK(first->state == protocol::JobState::Running);
  CHECK(first->owner == "replica-1");
  CHECK(first->attempts == 1);
  CHECK(first->problem == "{\"vertices\": 100}");
  const auto second = store.claim("replica-2", 60000);
  REQUIRE(second);
  CHECK(second->id == "b");
  CHECK_FALSE(store.claim("replica-3", 60000));  // both held, leases live

  // Renewing and finishing need the lease.
  CHECK(store.renew("a", "replica-1", 60000, 0.5));
  CHECK(store.find("a")->progress == doctest::Approx(0.5));
  CHECK_FALSE(store.renew("a", "replica-2", 60000, 0.9));
  server::StoredJob done = *store.find("a");
  done.state = protocol::JobState::Done;
  done.progress = 1.0;
  done.result = "a.obj";
  CHECK_FALSE(store.finish(done, "replica-2", ""));
  CHECK(store.find("a")->state == protocol::JobState::Running);
  CHECK(store.finish(done, "replica-1", ""));
  CHECK(store.find("a")->state == protocol::JobState::Done);
  CHECK_FALSE(store.renew("a", "replica-1", 60000, 1.0));  // finished: no lease any more

  // A released job is claimable again at once.
  CHECK(store.release("b", "replica-2"));
  CHECK(store.find("b")->state == protocol::JobState::Queued);
  const auto again = store.claim("replica-3", 1);
  REQUIRE(again);
  CHECK(again->id == "b");
  CHECK(again->attempts == 2);

  // An expired lease (1 ms) is taken over; the old holder can neither renew nor finish.
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const auto taken = store.claim("replica-4", 60000);
  REQUIRE(taken);
  CHECK(taken->id == "b");
  CHECK(taken->attempts == 3);
  CHECK(taken->owner == "replica-4");
  server::StoredJob late = *taken;
  late.state = protocol::JobState::Done;
  CHECK_FALSE(store.renew("b", "replica-3", 60000, 0.1));
  CHECK_FALSE(store.finish(late, "replica-3", ""));
  CHECK(store.finish(late, "replica-4", ""));

  // A cancelled row is no longer its holder's.
  store.insert(queued_job("c"));
  const auto c = store.claim("replica-1", 60000);
  REQUIRE(c);
  CHECK(store.cancel("c", 2000));
  CHECK_FALSE(store.renew("c", "replica-1", 60000, 0.2));
  CHECK_FALSE(store.cancel("a", 2000));  // done: a cancel comes too late
  CHECK(store.find("a")->state == protocol::JobState::Done);
  CHECK(store.count_by_state()["cancelled"] == 1);
  CHECK(store.count_by_state()["done"] == 2);

  // A restart of the one process that owns the file requeues what was running.
  store.insert(queued_job("d"));
  REQUIRE(store.claim("replica-1", 60000));
  CHECK(store.recover_unfinished() == 1);
  CHECK(store.find("d")->state == protocol::JobState::Queued);
}

TEST_CASE("job store: a version-1 SQLite file is migrated to leases and keeps its jobs") {
  TempDir dir;
  const fs::path path = dir / "jobs.sqlite";
  {
    // The schema of version 1, as an older server left it.
    sqlite3* db = nullptr;
    REQUIRE(sqlite3_open(path.string().c_str(), &db) == SQLITE_OK);
    const char* v1 =
        "CREATE TABLE jobs (seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT NOT NULL UNIQUE, "
        "state TEXT NOT NULL, problem TEXT NOT NULL, format TEXT NOT NULL, created_ms INTEGER "
        "NOT NULL, updated_ms INTEGER NOT NULL, progress REAL NOT NULL DEFAULT 0, report TEXT, "
        "error TEXT, result TEXT); CREATE INDEX jobs_by_state ON jobs(state, seq); "
        "INSERT INTO jobs (id, state, problem, format, created_ms, updated_ms) VALUES "
        "('old', 'queued', '{}', 'obj', 1, 1); PRAGMA user_version = 1;";
    REQUIRE(sqlite3_exec(db, v1, nullptr, nullptr, nullptr) == SQLITE_OK);
    sqlite3_close(db);
  }
  server::SqliteJobStore store(path);
  const auto old = store.find("old");
  REQUIRE(old);
  CHECK(old->attempts == 0);
  CHECK(old->owner.empty());
  const auto claimed = store.claim("replica-1", 60000);
  REQUIRE(claimed);
  CHECK(claimed->id == "old");
  CHECK(claimed->attempts == 1);
}

TEST_CASE("job store: plateau serve --store names the store and the setting when it is unusable") {
  TempDir dir;
  std::string err;
  // Nothing listens on port 1: the DSN is unreachable; the password never reaches the log.
  CHECK(serve_exit(dir,
                   "--store postgresql://plateau:s3cret@127.0.0.1:1/plateau "
                   "--store-connect-attempts 2",
                   err) == 1);
  INFO(err);
  CHECK(err.find("job store postgresql://plateau:***@127.0.0.1:1/plateau (--store)") !=
        std::string::npos);
  CHECK(err.find("cannot connect after 2 attempt(s)") != std::string::npos);
  CHECK(err.find("connection attempt 1 of 2 failed") != std::string::npos);  // the retry
  CHECK(err.find("s3cret") == std::string::npos);

  CHECK(serve_exit(dir, "--store mysql://u@h/db", err) == 2);
  CHECK(err.find("--store: expected postgresql://USER@HOST:PORT/DB or sqlite:PATH, got "
                 "'mysql://u@h/db'") != std::string::npos);
  CHECK(serve_exit(dir, "--job-lease 0", err) == 2);
  CHECK(err.find("--job-lease: expected a number in") != std::string::npos);
}

namespace {

using nlohmann::json;

std::string submit_job(int port, const json& problem) {
  const HttpResult r = http_request(port, "POST", "/api/v1/jobs", problem.dump());
  REQUIRE(r.status == 202);
  return r.json()["id"].get<std::string>();
}

std::string job_state(int port, const std::string& id) {
  const HttpResult r = http_get(port, "/api/v1/jobs/" + id);
  return r.status == 200 ? r.json()["state"].get<std::string>() : std::string();
}

}  // namespace

TEST_CASE("drain: SIGTERM's drain tells sessions going_away, answers 503, and releases a job that outlasts it") {
  LogCapture log;
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.workers = 1;
  TestServer server(config);
  const int port = server.http_port();

  SessionClient client(server.ws_url());
  REQUIRE(client.connected());
  client.start(catenoid_problem(300));
  REQUIRE(client.wait_type("status"));
  json slow = catenoid_problem(4000, 7);
  slow["tolerance"] = 1e-12;
  slow["time_limit"] = 60;
  const std::string id = submit_job(port, slow);
  REQUIRE(wait_until([&] { return job_state(port, id) == "running"; }));

  int left = -1;
  std::thread drain([&] { left = server.server().drain(1.0); });
  const auto away = client.wait_for(
      [](const WsMessage& m) { return m.type() == "event" && m.doc["kind"] == "going_away"; },
      std::chrono::seconds(20));
  REQUIRE(away);
  CHECK(away->doc["message"].get<std::string>().find("shutting down") != std::string::npos);
  CHECK(away->doc["data"]["reconnect"] == true);
  CHECK(client.ws().wait_closed(std::chrono::seconds(20)));
  CHECK(client.ws().close_code() == 1001);
  const HttpResult health = http_get(port, "/healthz");
  CHECK(health.status == 503);
  CHECK(health.json()["status"] == "draining");
  // A new session is refused while draining, saying why.
  SessionClient late(server.ws_url());
  const auto refused = late.wait_type("error", std::chrono::seconds(20));
  REQUIRE(refused);
  CHECK(refused->doc["message"].get<std::string>().find("shutting down") != std::string::npos);
  drain.join();
  CHECK(left == 1);  // the 60 s job outlasted the 1 s drain
  server.stop();
  CHECK(log.lines_with({"job " + id + ": interrupted by shutdown; its lease is released"}).size() ==
        1);
  plateau::server::SqliteJobStore store(dir.path() / "jobs.sqlite");
  CHECK(store.find(id)->state == protocol::JobState::Queued);
}

TEST_CASE("drain: a running job that finishes within the grace period is recorded done") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.workers = 1;
  TestServer server(config);
  const int port = server.http_port();
  const std::string id = submit_job(port, catenoid_problem(300, 2));
  REQUIRE(wait_until([&] { return job_state(port, id) != "queued"; }));
  CHECK(server.server().drain(60.0) == 0);
  CHECK(job_state(port, id) == "done");  // HTTP still answers during and after the drain
  // No new claims: a job submitted now waits in the store for another replica or a restart.
  const std::string later = submit_job(port, catenoid_problem(150, 3));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  CHECK(job_state(port, later) == "queued");
}
