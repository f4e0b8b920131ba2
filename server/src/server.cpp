#include "plateau/server/server.hpp"

#include "http_server.hpp"
#include "plateau/server/engine_scheduler.hpp"
#include "plateau/server/http_api.hpp"
#include "plateau/server/jobs.hpp"
#include "plateau/server/origin.hpp"
#include "plateau/server/session_registry.hpp"
#include "ws_server.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>

namespace plateau::server {
namespace {

namespace fs = std::filesystem;

constexpr auto kHousekeepingInterval = std::chrono::milliseconds(200);
constexpr auto kMetricsSampleInterval = std::chrono::seconds(1);

std::string url_host(const std::string& host) {
  if (host == "0.0.0.0" || host == "::" || host.empty()) return "127.0.0.1";
  if (host.find(':') != std::string::npos) return "[" + host + "]";
  return host;
}

}  // namespace

fs::path default_web_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / PLATEAU_WEB_INSTALL_SUBDIR;
    if (fs::is_directory(installed, ec)) return installed;
  }
  const fs::path source = PLATEAU_WEB_SOURCE_DIR;
  if (fs::is_directory(source, ec)) return source;
  return {};
}

Server::Server(ServerConfig config) : config_(std::move(config)) {}

Server::~Server() { stop(); }

void Server::start() {
  try {
    const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    const int slots = config_.engine_slots > 0 ? config_.engine_slots : cores;
    scheduler_ = std::make_unique<EngineScheduler>(
        slots, std::chrono::duration_cast<EngineScheduler::Clock::duration>(
                   std::chrono::duration<double, std::milli>(config_.slice_ms)));
    JobLimits job_limits;
    job_limits.workers = std::max(1, config_.workers);
    job_limits.max_queued = config_.max_queued_jobs;
    job_limits.max_vertices = config_.max_vertices;
    job_limits.omp_threads = config_.job_omp_threads > 0
                                 ? config_.job_omp_threads
                                 : std::max(1, cores / job_limits.workers);
    job_limits.store = config_.store;
    job_limits.lease_seconds = config_.job_lease_seconds;
    job_limits.connect_attempts = config_.store_connect_attempts;
    job_limits.scheduler = scheduler_.get();
    jobs_ = std::make_unique<JobManager>(config_.data_dir, job_limits, metrics_);

    SessionLimits session_limits;
    session_limits.max_vertices = config_.max_vertices;
    session_limits.max_frame_rate = config_.frame_rate;
    // Sessions run side by side: one core each, so many sessions do not fight over teams.
    session_limits.omp_threads = 1;
    session_limits.scheduler = scheduler_.get();
    sessions_ = std::make_unique<SessionRegistry>(config_.max_sessions, session_limits, metrics_);

    api_ = std::make_unique<Api>(config_, *jobs_, *sessions_, metrics_);
    api_->set_scheduler(scheduler_.get());
    http_ = std::make_unique<HttpServer>(config_, *api_);
    http_port_ = http_->bind();
    ws_ = std::make_unique<WsServer>(config_, *sessions_, metrics_);
    ws_port_ = ws_->bind(http_port_);
    http_->set_ws_target(config_.host, ws_port_);  // /ws on the HTTP port reaches it too
    api_->set_endpoints({http_port_, ws_port_});
    policy_ = std::make_unique<OriginPolicy>(config_, http_port_);
    http_->set_policy(policy_.get());
    ws_->set_policy(policy_.get());

    jobs_->start();
    ws_->start();
    http_->start();
    housekeeping_ = std::thread([this] { housekeeping_main(); });
  } catch (...) {
    stop();
    throw;
  }
  spdlog::info("plateau {}: http://{}:{}/ and ws://{}:{}/, data in {}, web client {}",
               PLATEAU_VERSION, config_.host, http_port_, config_.host, ws_port_,
               config_.data_dir.string(),
               config_.web_dir.empty() ? "none (API index at /)" : config_.web_dir.string());
  spdlog::info("plateau: pages allowed from {}{}", policy_->describe(),
               policy_->checks_host() ? "; other Host names are refused" : "");
}

int Server::drain(double seconds) {
  if (!jobs_ || !sessions_) return 0;
  const auto deadline =
      std::chrono::steady_clock::now() +
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(seconds));
  jobs_->stop_claiming();
  const int told = sessions_->going_away("this server is shutting down; reconnect to continue");
  const int running = jobs_->running_here();
  spdlog::info("plateau: draining: {} session(s) told to reconnect, {} job(s) running, up to "
               "{:.1f} s for them to finish",
               told, running, seconds);
  const bool idle = jobs_->wait_idle(deadline);
  const int left = idle ? 0 : jobs_->running_here();
  if (left > 0) {
    spdlog::info("plateau: drain time is over: {} job(s) interrupted and released", left);
  } else {
    spdlog::info("plateau: drained: no job runs here");
  }
  return left;
}

void Server::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
  }
  wake_.notify_all();
  if (housekeeping_.joinable()) housekeeping_.join();
  // Outside in: no new requests or connections, then the sessions, then the jobs.
  if (http_) http_->stop();
  if (ws_) ws_->stop();
  if (http_) http_->close_tunnels();  // after the WebSocket closes went through them
  if (sessions_) sessions_->stop_all();
  if (jobs_) jobs_->stop();
  spdlog::info("plateau: stopped");
}

std::string Server::http_url() const {
  return "http://" + url_host(config_.host) + ":" + std::to_string(http_port_);
}

std::string Server::ws_url() const {
  return "ws://" + url_host(config_.host) + ":" + std::to_string(ws_port_) + "/";
}

void Server::housekeeping_main() {
  const std::chrono::duration<double> idle(config_.idle_timeout_seconds);
  auto next_sample = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopping_) {
    lock.unlock();
    const auto now = std::chrono::steady_clock::now();
    sessions_->reap(now, idle);
    if (now >= next_sample) {
      metrics_.sample(now);
      sessions_->sample(now);
      next_sample = now + kMetricsSampleInterval;
    }
    lock.lock();
    wake_.wait_for(lock, kHousekeepingInterval, [&] { return stopping_; });
  }
}

}  // namespace plateau::server
