// Session re-convergence benchmark: how long a designer waits after moving a ring. A real
// in-process `plateau serve` on ephemeral ports and a real WebSocket client (WsClient): `start`
// the catenoid (rings of radius 1.1854652182 at z = +-0.6, t = 0), wait for its `done`, then move
// the upper ring by +delta, -delta, +delta, ... in z with `set_boundaries` (warm start) and time
// each move from sending the message to receiving `done`. Prints a markdown table; no asserts.
//
//   plateau_bench_session [--vertices N] [--moves K] [--delta D]
//
// The time includes everything the client waits for: the message's trip, the warm start, the
// solve, the last frame's encoding (done follows the last frame) and the socket. Iterations are
// the done report's counter minus the counter the warm_start event announced (the session counts
// iterations over its whole life).
#include "plateau/server/server.hpp"
#include "plateau/server/ws_client.hpp"

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;
namespace srv = plateau::server;

constexpr double kRadius = 1.1854652182;
constexpr double kHalfHeight = 0.6;

json rings(double z_upper) {
  return json::array({{{"type", "circle"},
                       {"center", {0, 0, z_upper}},
                       {"normal", {0, 0, 1}},
                       {"radius", kRadius}},
                      {{"type", "circle"},
                       {"center", {0, 0, -kHalfHeight}},
                       {"normal", {0, 0, 1}},
                       {"radius", kRadius}}});
}

std::string loadavg() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

std::string git_commit() {
  if (const char* env = std::getenv("PLATEAU_BENCH_GIT")) return env;
  std::string out;
  const std::string cmd = "git -C '" PLATEAU_SOURCE_DIR "' rev-parse --short HEAD 2>/dev/null";
  if (FILE* p = popen(cmd.c_str(), "r")) {
    char b[256];
    while (std::fgets(b, sizeof b, p)) out += b;
    pclose(p);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out.empty() ? "unknown" : out;
}

// Text messages with the time the client's network thread received them; binary frames are
// only counted (the handler must stay cheap: it shares the two cores with the solver).
struct Inbox {
  struct Text {
    Clock::time_point at;
    json doc;
  };
  std::mutex mutex;
  std::condition_variable ready;
  std::deque<Text> texts;
  int frames = 0;

  void on_message(srv::WsClient::Message&& m) {
    const Clock::time_point now = Clock::now();
    std::lock_guard<std::mutex> lock(mutex);
    if (m.binary) {
      ++frames;
      return;
    }
    json doc = json::parse(m.data, nullptr, false);
    if (doc.is_discarded()) {
      std::fprintf(stderr, "session_bench: the server sent text that is not JSON: %s\n",
                   m.data.substr(0, 200).c_str());
      std::exit(1);
    }
    texts.push_back({now, std::move(doc)});
    ready.notify_all();
  }

  // The next text message, or exits after `timeout`.
  Text next(std::chrono::seconds timeout, const char* waiting_for) {
    std::unique_lock<std::mutex> lock(mutex);
    if (!ready.wait_for(lock, timeout, [this] { return !texts.empty(); })) {
      std::fprintf(stderr, "session_bench: no message within %lld s while waiting for %s\n",
                   static_cast<long long>(timeout.count()), waiting_for);
      std::exit(1);
    }
    Text t = std::move(texts.front());
    texts.pop_front();
    return t;
  }
};

struct Done {
  Clock::time_point at;
  json report;
  std::string reason;
  long long warm_start_iteration = -1;  // from the warm_start event; -1 when none came
};

// Reads messages until `done`; an `error` ends the benchmark.
Done wait_done(Inbox& inbox, std::chrono::seconds timeout, const char* what) {
  Done d;
  for (;;) {
    Inbox::Text t = inbox.next(timeout, what);
    const std::string type = t.doc.value("type", "");
    if (type == "error") {
      std::fprintf(stderr, "session_bench: %s: server error %s\n", what, t.doc.dump().c_str());
      std::exit(1);
    }
    if (type == "event" && t.doc.value("kind", "") == "warm_start" && t.doc.contains("data") &&
        t.doc["data"].contains("iteration")) {
      d.warm_start_iteration = t.doc["data"]["iteration"].get<long long>();
    }
    if (type == "done") {
      d.at = t.at;
      d.reason = t.doc.value("reason", "");
      d.report = t.doc.value("report", json::object());
      return d;
    }
  }
}

struct Row {
  int move = 0;
  double z = 0;
  double ms = 0;
  long long iterations = 0;
  int vertices = 0;
  double area = 0;
  std::string reason;
};

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr,
               "plateau_bench_session: %s\nusage: plateau_bench_session [--vertices N] "
               "[--moves K] [--delta D]\n",
               why);
  std::exit(2);
}

}  // namespace

int main(int argc, char** argv) {
  int vertices = 2000;
  int moves = 10;
  double delta = 0.02;
  for (int i = 1; i < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") usage("session re-convergence after ring moves");
    if (i + 1 >= argc) usage(("missing value after " + a).c_str());
    char* end = nullptr;
    if (a == "--vertices") {
      vertices = static_cast<int>(std::strtol(argv[i + 1], &end, 10));
      if (*end || vertices < 10) usage("--vertices: an integer of at least 10");
    } else if (a == "--moves") {
      moves = static_cast<int>(std::strtol(argv[i + 1], &end, 10));
      if (*end || moves < 1) usage("--moves: a positive integer");
    } else if (a == "--delta") {
      delta = std::strtod(argv[i + 1], &end);
      if (*end || !(delta > 0.0) || delta >= kHalfHeight) usage("--delta: a number in (0, 0.6)");
    } else {
      usage(("unknown option " + a).c_str());
    }
  }
  spdlog::set_level(spdlog::level::warn);  // the server's per-message lines would drown the table
  const std::string load_start = loadavg();
  const std::string commit = git_commit();

  std::string pattern = (fs::temp_directory_path() / "plateau-bench-session-XXXXXX").string();
  if (!mkdtemp(pattern.data())) {
    std::perror("mkdtemp");
    return 1;
  }
  const fs::path data = pattern;

  srv::ServerConfig config;
  config.port = 0;
  config.ws_port = 0;
  config.data_dir = data;
  config.max_sessions = 1;
  config.workers = 1;
  config.job_omp_threads = 1;

  std::vector<Row> rows;
  Done first;
  double first_ms = 0;
  int frames = 0;
  {
    srv::Server server(config);
    server.start();
    Inbox inbox;
    {
      srv::WsClient client;
      client.set_handler([&inbox](srv::WsClient::Message&& m) { inbox.on_message(std::move(m)); });
      if (!client.connect(server.ws_url(), "", std::chrono::seconds(10))) {
        std::fprintf(stderr, "session_bench: connect to %s failed\n", server.ws_url().c_str());
        return 1;
      }
      // The problem's own tolerance and the default frame format (draco): what a client gets.
      const json problem = {{"boundaries", rings(kHalfHeight)},
                            {"initial", {{"type", "tube"}}},
                            {"vertices", vertices},
                            {"control", {{"t", 0}}},
                            {"seed", 1}};
      const json start = {{"protocol", 1}, {"type", "start"}, {"problem", problem}};
      const Clock::time_point t0 = Clock::now();
      client.send_text(start.dump());
      first = wait_done(inbox, std::chrono::seconds(900), "the first done");
      first_ms = std::chrono::duration<double, std::milli>(first.at - t0).count();
      long long iteration = first.report.value("iterations", 0LL);

      for (int k = 1; k <= moves; ++k) {
        const double z = kHalfHeight + (k % 2 ? delta : 0.0);
        const json msg = {{"protocol", 1},
                          {"type", "set_boundaries"},
                          {"boundaries", rings(z)},
                          {"warm_start", true}};
        const Clock::time_point sent = Clock::now();
        client.send_text(msg.dump());
        const Done d = wait_done(inbox, std::chrono::seconds(300), "done after a move");
        Row r;
        r.move = k;
        r.z = z;
        r.ms = std::chrono::duration<double, std::milli>(d.at - sent).count();
        const long long total = d.report.value("iterations", 0LL);
        r.iterations = total - (d.warm_start_iteration >= 0 ? d.warm_start_iteration : iteration);
        iteration = total;
        r.vertices = d.report.value("vertices", 0);
        r.area = d.report.value("area", 0.0);
        r.reason = d.reason;
        rows.push_back(r);
      }
      client.close();
    }
    {
      std::lock_guard<std::mutex> lock(inbox.mutex);
      frames = inbox.frames;
    }
    server.stop();
  }
  std::error_code ignored;
  fs::remove_all(data, ignored);
  const std::string load_end = loadavg();

  std::printf(
      "Session re-convergence: %d-vertex catenoid (rings r = %.11g at z = +-%.1f, t = 0), "
      "upper ring moved by +-%g in z with set_boundaries (warm start), draco frames; one session "
      "(1 OpenMP thread, as `plateau serve`), %u hardware threads. Time: sending the message to "
      "receiving done, on the client.\n\n",
      vertices, kRadius, kHalfHeight, delta, std::thread::hardware_concurrency());
  std::printf("First solve: %.0f ms, %lld iterations, %d vertices, area %.6f, %s.\n\n", first_ms,
              first.report.value("iterations", 0LL), first.report.value("vertices", 0),
              first.report.value("area", 0.0), first.reason.c_str());
  std::printf("| move | upper z | time to done ms | iterations | vertices | final area | reason |\n");
  std::printf("|---:|---:|---:|---:|---:|---:|---|\n");
  std::vector<double> ms;
  for (const Row& r : rows) {
    std::printf("| %d | %.4f | %.1f | %lld | %d | %.6f | %s |\n", r.move, r.z, r.ms, r.iterations,
                r.vertices, r.area, r.reason.c_str());
    ms.push_back(r.ms);
  }
  std::vector<double> its;
  for (const Row& r : rows) its.push_back(static_cast<double>(r.iterations));
  std::printf("\nTime to done: median %.1f ms, max %.1f ms; iterations: median %.0f, max %.0f "
              "(%d moves, %d frames received in all).\n",
              median(ms), *std::max_element(ms.begin(), ms.end()), median(its),
              *std::max_element(its.begin(), its.end()), moves, frames);
  std::printf("Load average at start %s, at end %s; commit %s.\n", load_start.c_str(),
              load_end.c_str(), commit.c_str());
  return 0;
}
