// Engine slots (engine_scheduler.hpp): the threads iterating never exceed the slots, every
// session gets its turns, a job gives way to a session, idle slots become OpenMP threads and
// go back; and in a real server, many sessions on few slots all stream frames while /metrics
// shows each one's iteration and frame rates.
#include "server/server_harness.hpp"

#include "plateau/server/engine_scheduler.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <memory>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

namespace {

using namespace plateau::test;
using plateau::server::EngineLease;
using plateau::server::EngineScheduler;
using nlohmann::json;
using Priority = EngineScheduler::Priority;

// Busy work of about `d` (an "iteration").
void spin(std::chrono::microseconds d) {
  const auto end = std::chrono::steady_clock::now() + d;
  volatile double x = 1.0;
  while (std::chrono::steady_clock::now() < end) x = x * 1.0000001 + 1e-9;
}

// Threads in use as the holders themselves count them (each adds its team while iterating).
struct Occupancy {
  std::atomic<int> now{0};
  std::atomic<int> peak{0};
  void enter(int team) {
    const int v = now.fetch_add(team) + team;
    int p = peak.load();
    while (v > p && !peak.compare_exchange_weak(p, v)) {
    }
  }
  void leave(int team) { now.fetch_sub(team); }
};

}  // namespace

TEST_CASE("scheduler: six sessions on two slots never exceed the slots, and none starves") {
  EngineScheduler scheduler(2, std::chrono::milliseconds(3));
  Occupancy occupancy;
  constexpr int kSessions = 6;
  std::vector<int> iterations(kSessions, 0);
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  for (int k = 0; k < kSessions; ++k) {
    threads.emplace_back([&, k] {
      EngineLease lease(&scheduler, Priority::Interactive);
      while (!stop.load()) {
        const int team = lease.team();
        occupancy.enter(team);
        spin(std::chrono::microseconds(400));
        occupancy.leave(team);
        ++iterations[static_cast<std::size_t>(k)];
        lease.checkpoint();
      }
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  stop.store(true);
  for (std::thread& t : threads) t.join();

  const EngineScheduler::Stats s = scheduler.stats();
  CHECK(occupancy.peak.load() <= 2);
  CHECK(s.threads_peak <= 2);
  CHECK(s.threads_in_use == 0);  // every lease gave its slot back
  CHECK(s.handoffs > 0);
  const int total = std::accumulate(iterations.begin(), iterations.end(), 0);
  const int least = *std::min_element(iterations.begin(), iterations.end());
  CAPTURE(total);
  CAPTURE(least);
  // A fair share is total / 6; turns go round first come, first served, so even on a loaded
  // machine nobody falls far below it.
  CHECK(least > 0);
  CHECK(least * kSessions * 4 >= total);
}

TEST_CASE("scheduler: a job gives its slot to a waiting session at its next iteration") {
  EngineScheduler scheduler(1, std::chrono::seconds(1));
  std::atomic<int> job_iterations{0};
  std::atomic<bool> stop{false};
  std::thread job([&] {
    EngineLease lease(&scheduler, Priority::Batch);
    while (!stop.load()) {
      spin(std::chrono::microseconds(300));
      job_iterations.fetch_add(1);
      lease.checkpoint();
    }
  });
  REQUIRE(wait_until([&] { return job_iterations.load() > 10; }, 10s, 1ms));
  {
    const auto asked = std::chrono::steady_clock::now();
    EngineLease session(&scheduler, Priority::Interactive);
    const double waited =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - asked).count();
    CAPTURE(waited);
    CHECK(session.team() == 1);
    // Not the job's 1 s slice: the job yields at its next iteration (0.3 ms, plus whatever a
    // loaded machine adds).
    CHECK(waited < 500.0);
    // While the session holds the only slot, the job does not iterate.
    const int before = job_iterations.load();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    CHECK(job_iterations.load() <= before + 1);
    CHECK(scheduler.stats().waiting_batch == 1);
  }
  // The session left: the job runs again.
  const int after = job_iterations.load();
  CHECK(wait_until([&] { return job_iterations.load() > after + 5; }, 10s, 1ms));
  stop.store(true);
  job.join();
  CHECK(scheduler.stats().threads_peak <= 1);
}

TEST_CASE("scheduler: idle slots become OpenMP threads and go back when someone waits") {
  EngineScheduler scheduler(2, std::chrono::milliseconds(2));
  EngineLease first(&scheduler, Priority::Interactive);
  CHECK(first.team() == 2);  // nobody else: both slots
  CHECK(scheduler.stats().threads_in_use == 2);
  std::atomic<bool> second_in{false};
  std::atomic<int> second_team{0};
  std::thread other([&] {
    EngineLease second(&scheduler, Priority::Interactive);
    second_team.store(second.team());
    second_in.store(true);
    while (second_in.load()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  });
  REQUIRE(wait_until([&] { return scheduler.stats().waiting_interactive == 1; }, 10s, 1ms));
  CHECK_FALSE(second_in.load());  // the extra threads are held until the first checkpoint
  first.checkpoint();             // sheds its extras at once (and keeps its own slice)
  REQUIRE(wait_until([&] { return second_in.load(); }, 10s, 1ms));
  CHECK(first.team() == 1);
  CHECK(second_team.load() == 1);
  CHECK(scheduler.stats().threads_in_use == 2);
  CHECK(scheduler.stats().threads_peak == 2);
  second_in.store(false);
  other.join();
  // Alone again: the next checkpoint takes the idle slots back.
  first.checkpoint();
  CHECK(first.team() == 2);
  first.suspend();
  CHECK(scheduler.stats().threads_in_use == 0);
}

TEST_CASE("scheduler: a waiter whose run is cancelled stops waiting without a slot") {
  EngineScheduler scheduler(1, std::chrono::milliseconds(5));
  EngineLease holder(&scheduler, Priority::Interactive);
  std::atomic<bool> cancel{false};
  std::atomic<bool> returned{false};
  std::atomic<int> team{-1};
  std::thread waiter([&] {
    EngineLease lease(&scheduler, Priority::Interactive, &cancel);
    team.store(lease.team());
    returned.store(true);
  });
  REQUIRE(wait_until([&] { return scheduler.stats().waiting_interactive == 1; }, 10s, 1ms));
  cancel.store(true);
  REQUIRE(wait_until([&] { return returned.load(); }, 10s, 1ms));
  waiter.join();
  CHECK(team.load() == 0);
  CHECK(scheduler.stats().waiting_interactive == 0);
  CHECK(scheduler.stats().threads_in_use == 1);  // only the holder
}

TEST_CASE("scheduler: eight sessions on two engine slots all stream, and /metrics shows each") {
  TempDir dir;
  plateau::server::ServerConfig config = test_config(dir.path());
  config.engine_slots = 2;
  config.frame_rate = 20;
  TestServer server(config);
  constexpr int kSessions = 8;
  std::vector<std::unique_ptr<SessionClient>> clients;
  for (int k = 0; k < kSessions; ++k) {
    clients.push_back(std::make_unique<SessionClient>(
        "ws://127.0.0.1:" + std::to_string(server.http_port()) + "/ws"));
    REQUIRE(clients.back()->connected());
    json problem = catenoid_problem(300, 10 + static_cast<std::uint64_t>(k));
    problem["tolerance"] = 1e-300;  // keeps iterating for the whole test
    problem["max_iterations"] = 1000000;
    clients.back()->start(problem);
  }
  // Every session streams frames (reading them here keeps each client's queue short).
  const auto deadline = Clock::now() + kWait;
  std::vector<std::size_t> frames(kSessions, 0);
  while (Clock::now() < deadline &&
         *std::min_element(frames.begin(), frames.end()) < 4) {
    for (int k = 0; k < kSessions; ++k) {
      if (std::optional<WsMessage> m = clients[static_cast<std::size_t>(k)]->next(5ms)) {
        if (m->binary) ++frames[static_cast<std::size_t>(k)];
      }
    }
  }
  CHECK(*std::min_element(frames.begin(), frames.end()) >= 4);
  // Rates need two samples a second apart.
  std::this_thread::sleep_for(std::chrono::milliseconds(2200));
  const HttpResult r = http_get(server.http_port(), "/metrics");
  REQUIRE(r.status == 200);
  const std::map<std::string, double> m = parse_prometheus(r.body);
  CHECK(m.at("plateau_engine_slots") == 2);
  CHECK(m.at("plateau_engine_threads_peak") <= 2);
  CHECK(m.at("plateau_engine_threads") <= 2);
  CHECK(m.at("plateau_engine_handoffs_total") > 0);
  int listed = 0;
  for (const auto& [name, value] : m) {
    if (name.rfind("plateau_session_iterations_per_second{session=", 0) == 0) {
      ++listed;
      CAPTURE(name);
      CHECK(value > 0.0);
    }
    if (name.rfind("plateau_session_frames_per_second{session=", 0) == 0) {
      CAPTURE(name);
      CHECK(value >= 0.0);
    }
  }
  CHECK(listed == kSessions);
  CHECK(m.count("plateau_session_frames_total{session=\"s1\"}") == 1);
  CHECK(m.count("plateau_engine_waiting{priority=\"interactive\"}") == 1);
  CHECK(m.count("plateau_engine_waiting{priority=\"batch\"}") == 1);
}
