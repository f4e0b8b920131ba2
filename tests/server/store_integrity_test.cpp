// The job store at start: a damaged SQLite file (overwritten pages, a file that is not a
// database) is refused with a message that says so and what to do, and `plateau serve` exits 1
// with it; an emptied database (0 bytes) beside existing results, and result files of no job, are
// reported in the log, /healthz ("degraded", store.orphan_results) and /metrics.
#include "server/server_harness.hpp"

#include "plateau/server/job_store.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

using namespace plateau::test;
using nlohmann::json;
namespace fs = std::filesystem;
namespace server = plateau::server;

// A database of `rows` finished jobs with 2 KB problem texts: many pages.
void make_store(const fs::path& path, int rows) {
  server::SqliteJobStore store(path);
  for (int i = 0; i < rows; ++i) {
    server::StoredJob job;
    job.id = "job" + std::to_string(1000 + i);
    job.state = plateau::protocol::JobState::Done;
    job.problem = std::string(2000, static_cast<char>('a' + i % 26));
    job.created_ms = job.updated_ms = 1000 + i;
    store.insert(job);
  }
}

// Overwrites `bytes` bytes at `offset` with a pattern.
void clobber(const fs::path& path, std::size_t offset, std::size_t bytes) {
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  REQUIRE(f);
  f.seekp(static_cast<std::streamoff>(offset));
  for (std::size_t i = 0; i < bytes; ++i) f.put(static_cast<char>(0xA5 ^ (i * 37)));
  REQUIRE(f);
}

std::string refusal(const fs::path& path) {
  try {
    server::SqliteJobStore store(path);
  } catch (const server::StoreError& e) {
    return e.what();
  }
  FAIL("the damaged database at " << path << " was opened");
  return "";
}

}  // namespace

TEST_CASE("store integrity: a database with overwritten pages is refused with a clear message") {
  TempDir dir;
  const fs::path db = dir / "jobs.sqlite";
  make_store(db, 40);
  CHECK_NOTHROW(server::SqliteJobStore{db});  // intact: opens
  const std::size_t size = fs::file_size(db);
  REQUIRE(size > 16 * 4096);
  // The b-tree page headers of pages 3 and 8, and the middle of a page further in.
  clobber(db, 2 * 4096, 64);
  clobber(db, 7 * 4096, 64);
  clobber(db, 12 * 4096 + 1500, 300);
  const std::string message = refusal(db);
  INFO(message);
  CHECK(message.find("is damaged and was not opened") != std::string::npos);
  CHECK(message.find("integrity check") != std::string::npos);
  CHECK(message.find(db.string()) != std::string::npos);
  CHECK(message.find("Move it aside") != std::string::npos);
}

TEST_CASE("store integrity: a file that is not a database is refused, and plateau serve exits 1 saying so") {
  TempDir dir;
  const fs::path data = dir / "data";
  fs::create_directories(data / "results");
  const fs::path db = data / "jobs.sqlite";
  make_store(db, 4);
  clobber(db, 0, 100);  // the "SQLite format 3" header and the page size
  const std::string message = refusal(db);
  INFO(message);
  CHECK(message.find("is damaged") != std::string::npos);

  // The server refuses to start on it, without touching the file.
  const auto before = fs::file_size(db);
  CHECK_THROWS_AS(server::Server(test_config(data)).start(), server::StoreError);
  CHECK(fs::file_size(db) == before);
  const std::string command = "'" PLATEAU_BINARY "' serve --port 0 --ws-port 0 --data '" +
                              data.string() + "' >'" + (dir / "out.txt").string() + "' 2>'" +
                              (dir / "err.txt").string() + "'";
  const int status = std::system(command.c_str());
  const std::string err = read_file(dir / "err.txt");
  INFO(err);
  CHECK((WIFEXITED(status) ? WEXITSTATUS(status) : -1) == 1);
  CHECK(err.find("is damaged and was not opened") != std::string::npos);
}

TEST_CASE("store integrity: an emptied database beside results, and orphaned results, are reported") {
  LogCapture log;
  TempDir dir;
  const fs::path data = dir / "data";
  std::string id;
  {
    TestServer server(test_config(data));
    const HttpResult r = http_request(server.http_port(), "POST", "/api/v1/jobs",
                                      catenoid_problem(200).dump());
    REQUIRE(r.status == 202);
    id = r.json().value("id", "");
    REQUIRE(wait_until([&] {
      return http_get(server.http_port(), "/api/v1/jobs/" + id).json().value("state", "") == "done";
    }));
    const json h = http_get(server.http_port(), "/healthz").json();
    CHECK(h["status"] == "ok");
    CHECK(h["store"]["orphan_results"] == 0);
  }
  REQUIRE(fs::exists(data / "results" / (id + ".obj")));

  // A stray result of no job: reported, the database itself is fine.
  write_file(data / "results" / "00000000deadbeef.obj", "v 0 0 0\n");
  {
    TestServer server(test_config(data));
    const json h = http_get(server.http_port(), "/healthz").json();
    INFO(h.dump());
    CHECK(h["status"] == "degraded");
    CHECK(h["store"]["orphan_results"] == 1);
    CHECK(h["store"]["orphans"][0] == "00000000deadbeef.obj");
    CHECK(h["store"]["database_was_empty"] == false);
    CHECK(metric(server.http_port(), "plateau_orphan_results") == 1.0);
  }
  fs::remove(data / "results" / "00000000deadbeef.obj");

  // The database emptied to 0 bytes: its job's result is now an orphan, and the log says the
  // file was empty.
  {
    std::ofstream truncate(data / "jobs.sqlite", std::ios::binary | std::ios::trunc);
  }
  fs::remove(data / "jobs.sqlite-wal");
  fs::remove(data / "jobs.sqlite-shm");
  REQUIRE(fs::file_size(data / "jobs.sqlite") == 0);
  TestServer server(test_config(data));
  const json h = http_get(server.http_port(), "/healthz").json();
  INFO(h.dump());
  CHECK(h["status"] == "degraded");
  CHECK(h["store"]["orphan_results"] == 1);
  CHECK(h["store"]["database_was_empty"] == true);
  CHECK(h["store"]["orphans"][0] == id + ".obj");
  CHECK(log.lines_with({"1 result file(s)", "belong to no job", "was empty", id + ".obj"}).size() == 1);
  CHECK(metric(server.http_port(), "plateau_orphan_results") == 1.0);
  // It still serves: the job is unknown, new jobs run.
  CHECK(http_get(server.http_port(), "/api/v1/jobs/" + id).status == 404);
}
