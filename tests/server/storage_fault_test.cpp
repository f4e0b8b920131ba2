// Storage faults end a job as failed with an error that says why, soon after the write fails,
// and the server keeps serving: a fault-injection seam for the result writer
// (JobManager::set_file_writer), and real faults on a small tmpfs mounted for --data (the tests
// run as root; a refused mount fails the test, it never skips): a full disk, where the database
// cannot record the final row either (the job is shown failed from memory until it can), and a
// read-only results directory (a read-only bind mount over DATA/results).
#include "server/server_harness.hpp"

#include "plateau/protocol/problem_json.hpp"
#include "plateau/server/job_store.hpp"
#include "plateau/server/jobs.hpp"
#include "plateau/server/metrics.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <sys/mount.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>

namespace {

using namespace plateau::test;
using nlohmann::json;
namespace fs = std::filesystem;
namespace server = plateau::server;
namespace protocol = plateau::protocol;

constexpr auto kFailedWithin = std::chrono::seconds(10);

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// A tmpfs of `bytes` mounted at DIR/mnt, unmounted (with any mounts inside it) on destruction.
class Tmpfs {
 public:
  Tmpfs(const TempDir& dir, std::size_t bytes) : path_(dir / "mnt") {
    fs::create_directories(path_);
    const std::string options = "size=" + std::to_string(bytes) + ",mode=0755";
    const int rc = ::mount("tmpfs", path_.c_str(), "tmpfs", 0, options.c_str());
    INFO("mount tmpfs on " << path_ << ": " << std::strerror(errno)
                           << " (these tests run as root, as the README's test command does)");
    REQUIRE(rc == 0);
    mounted_ = true;
  }
  ~Tmpfs() {
    for (auto it = inner_.rbegin(); it != inner_.rend(); ++it) ::umount2(it->c_str(), MNT_DETACH);
    if (mounted_) ::umount2(path_.c_str(), MNT_DETACH);
  }
  Tmpfs(const Tmpfs&) = delete;
  Tmpfs& operator=(const Tmpfs&) = delete;
  const fs::path& path() const { return path_; }

  // Makes `dir` (inside the tmpfs) read-only: a read-only bind mount over it.
  void make_read_only(const fs::path& dir) {
    REQUIRE(::mount(dir.c_str(), dir.c_str(), nullptr, MS_BIND, nullptr) == 0);
    inner_.push_back(dir);
    INFO("remount read-only: " << std::strerror(errno));
    REQUIRE(::mount(nullptr, dir.c_str(), nullptr, MS_REMOUNT | MS_BIND | MS_RDONLY, nullptr) == 0);
  }

 private:
  fs::path path_;
  bool mounted_ = false;
  std::vector<fs::path> inner_;
};

// Writes to `path` until the file system is full; returns the bytes written.
std::size_t fill_disk(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  REQUIRE(fd >= 0);
  const std::string block(4096, 'x');
  std::size_t total = 0;
  for (;;) {
    const ssize_t n = ::write(fd, block.data(), block.size());
    if (n <= 0) break;
    total += static_cast<std::size_t>(n);
  }
  const int error = errno;
  ::close(fd);
  CHECK(error == ENOSPC);
  return total;
}

std::string submit(int port, const json& problem) {
  const HttpResult r = http_request(port, "POST", "/api/v1/jobs", problem.dump());
  INFO(r.body);
  REQUIRE(r.status == 202);
  return r.json().value("id", "");
}

json get_job(int port, const std::string& id) {
  const HttpResult r = http_get(port, "/api/v1/jobs/" + id);
  INFO(r.body);
  REQUIRE(r.status == 200);
  return r.json();
}

json wait_state(int port, const std::string& id, const std::vector<std::string>& states,
                std::chrono::milliseconds timeout = kWait) {
  json last;
  const bool reached = wait_until(
      [&] {
        last = get_job(port, id);
        const std::string s = last.value("state", "");
        return std::find(states.begin(), states.end(), s) != states.end();
      },
      timeout, 20ms);
  INFO("last record: " << last.dump().substr(0, 800));
  REQUIRE(reached);
  return last;
}

// A job that solves for time_limit seconds (its tolerance is out of reach), then writes a result
// of ~150 KB (2000 vertices): long enough to break the disk under it.
json timed_problem(double time_limit) {
  json p = catenoid_problem(2000, 3);
  p["tolerance"] = 1e-14;
  p["time_limit"] = time_limit;
  return p;
}

}  // namespace

TEST_CASE("storage fault: a result write that fails (seam) ends the job failed with the reason, at once") {
  TempDir dir;
  server::Metrics metrics;
  server::JobLimits limits;
  server::JobManager jobs(dir / "data", limits, metrics);
  std::optional<Clock::time_point> failed_at;
  std::mutex failed_mutex;
  jobs.set_file_writer([&](const fs::path& path, const std::string&) {
    std::lock_guard<std::mutex> lock(failed_mutex);
    failed_at = Clock::now();
    throw server::StoreError("cannot write " + path.string() +
                             ": No space left on device (the disk is full)");
  });
  jobs.start();
  const std::string text = catenoid_problem(200).dump();
  const server::StoredJob job =
      jobs.submit(text, protocol::parse_problem_text(text), protocol::ExportFormat::Obj);
  std::optional<server::JobView> view;
  REQUIRE(wait_until([&] {
    view = jobs.get(job.id);
    return view && view->job.state == protocol::JobState::Failed;
  }, kWait, 5ms));
  const Clock::time_point seen = Clock::now();
  REQUIRE(failed_at);
  const double delay = std::chrono::duration<double>(seen - *failed_at).count();
  MESSAGE("seam: failed visible " << delay * 1000 << " ms after the write failed");
  CHECK(delay < 10.0);
  REQUIRE(view->job.error);
  CHECK(view->job.error->code == "storage");
  CHECK(view->job.error->message.find("disk is full") != std::string::npos);
  CHECK(view->job.error->message.find("could not be saved") != std::string::npos);
  CHECK(view->job.result.empty());
  CHECK(jobs.store_health().last_storage_error.find("disk is full") != std::string::npos);

  // The worker lives on: with the writer restored the next job is done.
  jobs.set_file_writer(nullptr);
  const server::StoredJob next =
      jobs.submit(text, protocol::parse_problem_text(text), protocol::ExportFormat::Obj);
  REQUIRE(wait_until([&] {
    view = jobs.get(next.id);
    return view && view->job.state == protocol::JobState::Done;
  }));
  CHECK(fs::exists(dir / "data" / "results" / (next.id + ".obj")));
  jobs.stop();
}

TEST_CASE("storage fault: on a full tmpfs a running job ends failed, saying the disk is full, and the server keeps serving") {
  LogCapture log;
  TempDir dir;
  Tmpfs disk(dir, 2u << 20);
  const fs::path data = disk.path() / "data";
  std::optional<TestServer> server_holder;
  server_holder.emplace(test_config(data));
  const int port = server_holder->http_port();

  // A first job warms up the database (its pages and WAL exist before the disk fills).
  const std::string warm = submit(port, catenoid_problem(200));
  CHECK(wait_state(port, warm, {"done", "failed"})["state"] == "done");

  const double time_limit = 2.0;
  const std::string id = submit(port, timed_problem(time_limit));
  wait_state(port, id, {"running"});
  const Clock::time_point running_seen = Clock::now();
  const std::size_t filled = fill_disk(disk.path() / "filler");
  MESSAGE("filled the tmpfs with " << filled << " bytes");

  const json failed = wait_state(port, id, {"failed", "done", "cancelled"}, kWait);
  const double after_solve = seconds_since(running_seen) - time_limit;
  MESSAGE("full disk: failed visible " << after_solve
                                       << " s after the solve's time limit (the write follows it)");
  CHECK(after_solve < std::chrono::duration<double>(kFailedWithin).count());
  REQUIRE(failed["state"] == "failed");
  REQUIRE(failed["error"].is_object());
  CHECK(failed["error"]["code"] == "storage");
  const std::string message = failed["error"]["message"];
  CHECK(message.find("No space left on device") != std::string::npos);
  CHECK(message.find("disk is full") != std::string::npos);

  // The server keeps serving; with the database unable to record the row, /healthz says so.
  const HttpResult health = http_get(port, "/healthz");
  CHECK(health.status == 200);
  INFO("healthz: " << health.body);
  const json h = health.json();
  const bool unsaved = h["store"]["unsaved_jobs"].get<int>() > 0;
  MESSAGE("the database " << std::string(unsaved ? "could not" : "could") << " record the failed row");
  CHECK(h["status"] == (unsaved ? "degraded" : "ok"));
  CHECK(h["store"]["last_error"].get<std::string>().find("disk is full") != std::string::npos);
  CHECK(http_get(port, "/api/v1/jobs").status == 200);

  // Space again: the row is recorded within a few seconds, and new jobs are done.
  fs::remove(disk.path() / "filler");
  CHECK(wait_until([&] {
    return http_get(port, "/healthz").json()["store"]["unsaved_jobs"].get<int>() == 0;
  }, std::chrono::seconds(15), 100ms));
  CHECK(http_get(port, "/healthz").json()["status"] == "ok");
  const std::string after = submit(port, catenoid_problem(200));
  CHECK(wait_state(port, after, {"done", "failed"})["state"] == "done");

  // The failed row is in the database: a restart on the same data shows it failed, and does
  // not run it again.
  server_holder.reset();
  server_holder.emplace(test_config(data));
  const json reread = get_job(server_holder->http_port(), id);
  CHECK(reread["state"] == "failed");
  CHECK(reread["error"]["code"] == "storage");
  server_holder.reset();
}

TEST_CASE("storage fault: a read-only results directory ends the job failed, saying read-only") {
  TempDir dir;
  Tmpfs disk(dir, 4u << 20);
  const fs::path data = disk.path() / "data";
  TestServer server(test_config(data));
  const int port = server.http_port();
  const double time_limit = 1.5;
  const std::string id = submit(port, timed_problem(time_limit));
  wait_state(port, id, {"running"});
  const Clock::time_point running_seen = Clock::now();
  disk.make_read_only(data / "results");

  const json failed = wait_state(port, id, {"failed", "done", "cancelled"});
  const double after_solve = seconds_since(running_seen) - time_limit;
  MESSAGE("read-only: failed visible " << after_solve << " s after the solve's time limit");
  CHECK(after_solve < std::chrono::duration<double>(kFailedWithin).count());
  REQUIRE(failed["state"] == "failed");
  CHECK(failed["error"]["code"] == "storage");
  CHECK(failed["error"]["message"].get<std::string>().find("read-only") != std::string::npos);
  // The database itself was writable: the row is recorded, nothing waits in memory.
  CHECK(http_get(port, "/healthz").json()["store"]["unsaved_jobs"] == 0);
  CHECK(http_get(port, "/healthz").status == 200);
  // A failed job has no result (409), and the server still answers everything else.
  CHECK(http_get(port, "/api/v1/jobs/" + id + "/result").status == 409);
  CHECK(http_get(port, "/api/v1/config").status == 200);
}
