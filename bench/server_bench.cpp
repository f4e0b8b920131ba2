// Server benchmark: frames per second and frame latency per live session with 1, 4 and 16
// concurrent sessions at 2k vertices, then 16 sessions with a batch of jobs running beside them,
// and batch jobs per minute for 50 small problems, all against a real in-process `plateau serve`
// on ephemeral ports, its sessions opened on /ws of the HTTP port (the public path). Prints a
// table; no asserts.
//
//   plateau_bench_server [--seconds S] [--vertices N] [--jobs J] [--workers W]
//                        [--mixed-only 1] [--direct 1] [--slots N] [--slice-ms MS]
//
// --mixed-only runs only the 16 sessions with the jobs beside them; --direct opens sessions on
// the WebSocket port instead of /ws; --slots sets the engine slots (default: the cores).
//
// Latency is from the engine posting a frame (the frame's extras.posted_us, Unix microseconds)
// to the client receiving the whole binary message: mailbox wait, Draco encoding, the socket.
#include "plateau/server/server.hpp"
#include "plateau/server/ws_client.hpp"

#include <httplib.h>
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;
namespace srv = plateau::server;

std::int64_t unix_micros() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

json rings() {
  return json::array({{{"type", "circle"},
                       {"center", {0, 0, 0.6}},
                       {"normal", {0, 0, 1}},
                       {"radius", 1.1854652182}},
                      {{"type", "circle"},
                       {"center", {0, 0, -0.6}},
                       {"normal", {0, 0, 1}},
                       {"radius", 1.1854652182}}});
}

json problem(int vertices, std::uint64_t seed, double tolerance) {
  return {{"boundaries", rings()}, {"initial", {{"type", "tube"}}}, {"vertices", vertices},
          {"control", {{"t", 0}}}, {"max_iterations", 1000000},     {"tolerance", tolerance},
          {"seed", seed}};
}

// extras.posted_us of a .glb frame, read from its JSON chunk (no Draco decoding: the client
// thread must stay cheap, it shares the two cores with the solvers).
std::int64_t posted_us(const std::string& glb) {
  if (glb.size() < 20) return 0;
  std::uint32_t length = 0;
  std::memcpy(&length, glb.data() + 12, 4);
  if (20 + static_cast<std::size_t>(length) > glb.size()) return 0;
  const json doc = json::parse(glb.begin() + 20, glb.begin() + 20 + length, nullptr, false);
  if (doc.is_discarded()) return 0;
  const json* extras = nullptr;
  if (doc.contains("scenes") && doc["scenes"].is_array() && !doc["scenes"].empty() &&
      doc["scenes"][0].contains("extras")) {
    extras = &doc["scenes"][0]["extras"];
  }
  if (!extras || !extras->contains("posted_us")) return 0;
  return (*extras)["posted_us"].get<std::int64_t>();
}

// One session's client: counts frames and latencies inside the measuring window.
struct Probe {
  std::mutex mutex;
  bool measuring = false;
  std::vector<double> latencies_ms;
  std::size_t bytes = 0;
  int frames = 0;
  int frames_total = 0;
  bool done = false;
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

double scrape(int port, const std::string& name) {
  httplib::Client client("127.0.0.1", port);
  client.set_read_timeout(10, 0);
  const httplib::Result r = client.Get("/metrics");
  if (!r || r->status != 200) return 0.0;
  std::size_t at = 0;
  while ((at = r->body.find(name + " ", at)) != std::string::npos) {
    if (at == 0 || r->body[at - 1] == '\n')
      return std::atof(r->body.c_str() + at + name.size() + 1);
    at += name.size();
  }
  return 0.0;
}

struct SessionRow {
  int sessions = 0;
  int jobs_beside = 0;
  int jobs_done = 0;  // of jobs_beside, finished inside the window
  double fps_mean = 0, fps_min = 0, p50 = 0, p95 = 0, max = 0, kb = 0, its = 0;
  int finished = 0;
};

std::string session_url(srv::Server& server, bool direct) {
  return direct ? server.ws_url() : "ws://127.0.0.1:" + std::to_string(server.http_port()) + "/ws";
}

// Submits `jobs` small problems (the batch of the jobs benchmark); their ids.
std::vector<std::string> submit_jobs(int port, int jobs, int vertices, std::uint64_t seed0) {
  httplib::Client client("127.0.0.1", port);
  client.set_read_timeout(30, 0);
  std::vector<std::string> ids;
  for (int i = 0; i < jobs; ++i) {
    const httplib::Result r = client.Post(
        "/api/v1/jobs", problem(vertices, seed0 + static_cast<std::uint64_t>(i), 1e-7).dump(),
        "application/json");
    if (!r || r->status != 202) {
      std::fprintf(stderr, "job %d: submit failed (%d)\n", i, r ? r->status : 0);
      std::exit(1);
    }
    ids.push_back(json::parse(r->body)["id"]);
  }
  return ids;
}

int jobs_finished(int port) {
  httplib::Client client("127.0.0.1", port);
  client.set_read_timeout(30, 0);
  const httplib::Result r = client.Get("/api/v1/jobs?limit=1000");
  const json list = r && r->status == 200 ? json::parse(r->body, nullptr, false) : json();
  int finished = 0;
  if (list.is_object() && list.contains("jobs")) {
    for (const json& j : list["jobs"]) {
      const std::string s = j["state"];
      if (s == "done" || s == "failed" || s == "cancelled") ++finished;
    }
  }
  return finished;
}

SessionRow bench_sessions(srv::Server& server, int count, int vertices, double seconds,
                          bool direct, int jobs_beside) {
  std::vector<std::unique_ptr<Probe>> probes;
  std::vector<std::unique_ptr<srv::WsClient>> clients;
  for (int i = 0; i < count; ++i) {
    probes.push_back(std::make_unique<Probe>());
    Probe* probe = probes.back().get();
    auto client = std::make_unique<srv::WsClient>();
    client->set_handler([probe](srv::WsClient::Message&& m) {
      const std::int64_t now = unix_micros();
      std::lock_guard<std::mutex> lock(probe->mutex);
      if (!m.binary) {
        if (m.data.find("\"type\":\"done\"") != std::string::npos) probe->done = true;
        return;
      }
      ++probe->frames_total;
      if (!probe->measuring) return;
      ++probe->frames;
      probe->bytes += m.data.size();
      const std::int64_t posted = posted_us(m.data);
      if (posted > 0) probe->latencies_ms.push_back((now - posted) / 1000.0);
    });
    if (!client->connect(session_url(server, direct), "", std::chrono::seconds(10))) {
      std::fprintf(stderr, "session %d: connect failed\n", i);
      std::exit(1);
    }
    // A tolerance no 2k-vertex film reaches: every session solves for the whole window.
    json start = {{"protocol", 1}, {"type", "start"}, {"problem", problem(vertices, 1 + i, 1e-13)}};
    client->send_text(start.dump());
    clients.push_back(std::move(client));
  }
  // Warm-up: every session has sent a frame (initial surfaces built, solvers iterating).
  const auto warm_deadline = Clock::now() + std::chrono::seconds(120);
  for (;;) {
    bool all = true;
    for (auto& p : probes) {
      std::lock_guard<std::mutex> lock(p->mutex);
      all = all && p->frames_total > 0;
    }
    if (all || Clock::now() > warm_deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const int finished_before = jobs_beside > 0 ? jobs_finished(server.http_port()) : 0;
  if (jobs_beside > 0) submit_jobs(server.http_port(), jobs_beside, 200, 5000);
  const double it0 = scrape(server.http_port(), "plateau_solver_iterations_total");
  for (auto& p : probes) {
    std::lock_guard<std::mutex> lock(p->mutex);
    p->measuring = true;
  }
  const auto t0 = Clock::now();
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  for (auto& p : probes) {
    std::lock_guard<std::mutex> lock(p->mutex);
    p->measuring = false;
  }
  const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  const double it1 = scrape(server.http_port(), "plateau_solver_iterations_total");

  SessionRow row;
  row.sessions = count;
  row.jobs_beside = jobs_beside;
  if (jobs_beside > 0) row.jobs_done = jobs_finished(server.http_port()) - finished_before;
  std::vector<double> latencies;
  std::size_t bytes = 0;
  int frames = 0;
  row.fps_min = 1e300;
  for (auto& p : probes) {
    std::lock_guard<std::mutex> lock(p->mutex);
    const double fps = p->frames / elapsed;
    row.fps_mean += fps / count;
    row.fps_min = std::min(row.fps_min, fps);
    latencies.insert(latencies.end(), p->latencies_ms.begin(), p->latencies_ms.end());
    bytes += p->bytes;
    frames += p->frames;
    row.finished += p->done ? 1 : 0;
  }
  row.p50 = percentile(latencies, 0.50);
  row.p95 = percentile(latencies, 0.95);
  row.max = latencies.empty() ? 0.0 : *std::max_element(latencies.begin(), latencies.end());
  row.kb = frames > 0 ? bytes / 1024.0 / frames : 0.0;
  row.its = (it1 - it0) / elapsed;
  clients.clear();  // disconnect: the sessions stop and are reaped
  const auto free_deadline = Clock::now() + std::chrono::seconds(60);
  while (scrape(server.http_port(), "plateau_sessions") > 0 && Clock::now() < free_deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return row;
}

struct JobsRow {
  int jobs = 0;
  int done = 0;
  double seconds = 0;
  int vertices = 0;
};

JobsRow bench_jobs(srv::Server& server, int jobs, int vertices) {
  httplib::Client client("127.0.0.1", server.http_port());
  client.set_read_timeout(30, 0);
  // The jobs queued beside the sessions finish first, so that this batch runs alone.
  for (const auto wait_end = Clock::now() + std::chrono::minutes(20); Clock::now() < wait_end;) {
    const httplib::Result r = client.Get("/api/v1/jobs?limit=1000");
    const json list = r && r->status == 200 ? json::parse(r->body, nullptr, false) : json();
    int pending = 0;
    if (list.is_object() && list.contains("jobs"))
      for (const json& j : list["jobs"])
        pending += j["state"] == "queued" || j["state"] == "running";
    if (pending == 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  std::vector<std::string> ids;
  const auto t0 = Clock::now();
  for (int i = 0; i < jobs; ++i) {
    const httplib::Result r =
        client.Post("/api/v1/jobs", problem(vertices, 1000 + i, 1e-7).dump(), "application/json");
    if (!r || r->status != 202) {
      std::fprintf(stderr, "job %d: submit failed (%d)\n", i, r ? r->status : 0);
      std::exit(1);
    }
    ids.push_back(json::parse(r->body)["id"]);
  }
  JobsRow row;
  row.jobs = jobs;
  row.vertices = vertices;
  const auto deadline = t0 + std::chrono::minutes(20);
  for (;;) {
    int finished = 0;
    row.done = 0;
    const httplib::Result r = client.Get("/api/v1/jobs?limit=1000");
    const json list = r && r->status == 200 ? json::parse(r->body, nullptr, false) : json();
    if (list.is_object() && list.contains("jobs")) {
      for (const json& j : list["jobs"]) {
        if (std::find(ids.begin(), ids.end(), j["id"].get<std::string>()) == ids.end()) continue;
        const std::string s = j["state"];
        if (s == "done") ++row.done;
        if (s == "done" || s == "failed" || s == "cancelled") ++finished;
      }
    }
    if (finished == jobs || Clock::now() > deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  row.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return row;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 10.0;
  int vertices = 2000;
  int jobs = 50;
  int workers = 2;
  bool mixed_only = false;
  bool direct = false;
  int slots = 0;
  double slice_ms = srv::ServerConfig{}.slice_ms;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--mixed-only") mixed_only = std::atoi(argv[i + 1]) != 0;
    if (a == "--direct") direct = std::atoi(argv[i + 1]) != 0;
    if (a == "--slots") slots = std::atoi(argv[i + 1]);
    if (a == "--slice-ms") slice_ms = std::atof(argv[i + 1]);
    if (a == "--seconds")
      seconds = std::atof(argv[i + 1]);
    else if (a == "--vertices")
      vertices = std::atoi(argv[i + 1]);
    else if (a == "--jobs")
      jobs = std::atoi(argv[i + 1]);
    else if (a == "--workers")
      workers = std::atoi(argv[i + 1]);
  }
  spdlog::set_level(spdlog::level::warn);  // the server's per-request lines would drown the table

  std::string pattern = (fs::temp_directory_path() / "plateau-bench-XXXXXX").string();
  if (!mkdtemp(pattern.data())) return 1;
  const fs::path data = pattern;

  srv::ServerConfig config;
  config.port = 0;
  config.ws_port = 0;
  config.data_dir = data;
  config.max_sessions = 16;
  // The mixed row leaves its jobs queued (sessions come first), and the jobs row adds its own.
  config.max_queued_jobs = std::max(64, 2 * jobs + 16);
  config.workers = workers;
  config.job_omp_threads = 1;
  config.engine_slots = slots;
  config.slice_ms = slice_ms;
  std::vector<SessionRow> rows;
  JobsRow job_row;
  {
    srv::Server server(config);
    server.start();
    if (!mixed_only) {
      for (int n : {1, 4, 16}) {
        rows.push_back(bench_sessions(server, n, vertices, seconds, direct, 0));
      }
    }
    rows.push_back(bench_sessions(server, 16, vertices, seconds, direct, jobs));
    if (!mixed_only) job_row = bench_jobs(server, jobs, 200);
    server.stop();
  }
  std::error_code ignored;
  fs::remove_all(data, ignored);

  std::printf(
      "Live sessions: %d-vertex catenoid films, frame rate cap %.0f/s, %.0f s window, "
      "%u hardware threads, engine slots %s, slice %.1f ms, sessions on %s\n\n",
      vertices, config.frame_rate, seconds, std::thread::hardware_concurrency(),
      slots > 0 ? std::to_string(slots).c_str() : "= cores", slice_ms,
      direct ? "the WebSocket port" : "/ws of the HTTP port");
  std::printf(
      "| sessions | jobs beside (done in window) | frames/s per session (mean) | (min) | "
      "latency p50 ms | p95 ms | max ms | KB/frame | solver it/s (all) | converged early |\n");
  std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const SessionRow& r : rows) {
    std::printf("| %d | %d (%d) | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %.0f | %d |\n",
                r.sessions, r.jobs_beside, r.jobs_done, r.fps_mean, r.fps_min, r.p50, r.p95,
                r.max, r.kb, r.its, r.finished);
  }
  if (mixed_only) return 0;
  std::printf("\nBatch jobs: %d problems of %d vertices, %d workers x 1 thread\n\n", job_row.jobs,
              job_row.vertices, workers);
  std::printf("| jobs | done | wall s | jobs/min |\n|---:|---:|---:|---:|\n");
  std::printf("| %d | %d | %.1f | %.1f |\n", job_row.jobs, job_row.done, job_row.seconds,
              job_row.seconds > 0 ? 60.0 * job_row.jobs / job_row.seconds : 0.0);
  return 0;
}
