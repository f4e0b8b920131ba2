#include "plateau/server/jobs.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/io.hpp"
#include "plateau/engine/solve.hpp"
#include "plateau/protocol/frame.hpp"
#include "plateau/protocol/problem_json.hpp"
#include "plateau/protocol/report_json.hpp"
#include "plateau/server/api_error.hpp"
#include "plateau/server/cli.hpp"

#include <fcntl.h>
#include <omp.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <system_error>

namespace plateau::server {
namespace {

namespace fs = std::filesystem;
using protocol::ExportFormat;
using protocol::JobState;

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

bool finished(JobState state) {
  return state == JobState::Done || state == JobState::Failed || state == JobState::Cancelled;
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path.string());
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// Why a write failed, in words an operator acts on (disk full, read-only).
std::string errno_text(int error) {
  std::string text = std::strerror(error);
  if (error == ENOSPC || error == EDQUOT) text += " (the disk is full)";
  if (error == EROFS) text += " (the file system is read-only)";
  return text;
}

[[noreturn]] void write_failed(const std::string& what, const fs::path& path, int error) {
  throw StoreError("cannot " + what + " " + path.string() + ": " + errno_text(error));
}

// Write-then-rename, so a reader (or a restart after a crash) never sees half a file. The
// temporary name carries the thread id: two requests converting the same result do not collide.
// Throws StoreError with the system's reason (ENOSPC, EROFS, ...).
void write_file_atomically(const fs::path& path, const std::string& bytes) {
  std::ostringstream suffix;
  suffix << ".partial-" << std::this_thread::get_id();
  const fs::path partial = path.string() + suffix.str();
  const int fd = ::open(partial.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) write_failed("create", path, errno);
  const auto give_up = [&](const char* what) {
    const int error = errno;
    ::close(fd);
    ::unlink(partial.c_str());
    write_failed(what, path, error);
  };
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) give_up("write");
    done += static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) {
    const int error = errno;
    ::unlink(partial.c_str());
    write_failed("write", path, error);
  }
  if (::rename(partial.c_str(), path.c_str()) != 0) {
    const int error = errno;
    ::unlink(partial.c_str());
    write_failed("rename to", path, error);
  }
}

std::string export_bytes(const engine::Mesh& mesh, ExportFormat format) {
  switch (format) {
    case ExportFormat::Glb: {
      protocol::FrameOptions options;
      options.format = protocol::FrameFormat::Glb;  // a download: readable without a decoder
      return protocol::encode_mesh_glb(mesh, options);
    }
    case ExportFormat::Obj: return engine::write_mesh_string(mesh, engine::MeshFormat::Obj);
    case ExportFormat::Off: return engine::write_mesh_string(mesh, engine::MeshFormat::Off);
    case ExportFormat::Ply: return engine::write_mesh_string(mesh, engine::MeshFormat::Ply);
    case ExportFormat::Stl: return engine::write_mesh_string(mesh, engine::MeshFormat::Stl);
  }
  throw std::logic_error("unknown export format");
}

double progress_of(const engine::IterationStatus& s, int max_iterations) {
  if (max_iterations <= 0) return 0.0;
  return std::clamp(static_cast<double>(s.iteration) / max_iterations, 0.0, 1.0);
}

// A boundary process solves steps + 1 times, each with up to max_iterations: the steps done
// plus the share of the current one.
// `step_start`: the global iteration count when the step began (status counts them all).
double progress_of(const engine::IterationStatus& s, int max_iterations, int step, int steps,
                   int step_start) {
  engine::IterationStatus own = s;
  own.iteration -= step_start;
  const double current = progress_of(own, max_iterations);
  if (step < 0) return current;
  return std::clamp((step + current) / (steps + 1), 0.0, 1.0);
}

// Creates DATA/ and DATA/results/ (before the store opens its file there), then the store.
std::unique_ptr<JobStore> prepare_store(const fs::path& data_dir, const JobLimits& limits) {
  fs::create_directories(data_dir / "results");
  return open_job_store(limits.store, data_dir, limits.connect_attempts);
}

// host:pid:random, unique among replicas and across restarts of one.
std::string replica_name() {
  char host[256] = {};
  if (::gethostname(host, sizeof host - 1) != 0) std::strcpy(host, "unknown");
  std::mt19937_64 random(std::random_device{}());
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string tag;
  for (int i = 0; i < 6; ++i) tag += kDigits[random() & 15];
  return std::string(host) + ":" + std::to_string(::getpid()) + ":" + tag;
}

}  // namespace

JobManager::JobManager(const fs::path& data_dir, JobLimits limits, Metrics& metrics)
    : data_dir_(data_dir),
      results_dir_(data_dir / "results"),
      limits_(limits),
      metrics_(metrics),
      store_(prepare_store(data_dir, limits)),
      owner_(replica_name()),
      write_file_(write_file_atomically),
      random_(std::random_device{}()) {
  limits_.workers = std::max(1, limits_.workers);
  limits_.max_queued = std::max(0, limits_.max_queued);
  limits_.omp_threads = std::max(1, limits_.omp_threads);
  limits_.lease_seconds = std::max(0.3, limits_.lease_seconds);
  limits_.poll_seconds = std::clamp(limits_.poll_seconds, 0.01, 10.0);
  // With a shared store results/ is this replica's cache of the database's files: another
  // replica may have removed a job, so a cached file of no job is no sign of damage.
  if (!store_->holds_results()) find_orphans();
}

void JobManager::find_orphans() {
  // Result files are named ID.FORMAT: one whose ID has no row lost its record (an emptied or
  // replaced database, or a removal interrupted between the row and its files).
  const std::set<std::string> ids = store_->ids();
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(results_dir_, ec)) {
    if (!entry.is_regular_file(ec)) continue;
    const std::string name = entry.path().filename().string();
    if (name.find(".partial-") != std::string::npos) continue;
    if (ids.count(entry.path().stem().string())) continue;
    ++health_.orphan_results;
    if (health_.orphans.size() < 20) health_.orphans.push_back(name);
  }
  std::sort(health_.orphans.begin(), health_.orphans.end());
  health_.database_was_empty = !store_->had_jobs_table();
  if (health_.orphan_results == 0) return;
  std::string names;
  for (std::size_t i = 0; i < health_.orphans.size() && i < 5; ++i)
    names += (i ? ", " : "") + health_.orphans[i];
  if (health_.orphan_results > 5) names += ", ...";
  spdlog::warn("jobs: {} result file(s) in {} belong to no job in the database{}: {}",
               health_.orphan_results, results_dir_.string(),
               health_.database_was_empty
                   ? " (the database file was empty or had no jobs table: emptied or replaced?)"
                   : "",
               names);
}

StoreHealth JobManager::store_health() const {
  std::lock_guard<std::mutex> lock(mutex_);
  StoreHealth h = health_;
  h.unsaved_jobs = static_cast<int>(unsaved_.size());
  return h;
}

void JobManager::set_file_writer(FileWriter writer) {
  std::lock_guard<std::mutex> lock(mutex_);
  write_file_ = writer ? std::move(writer) : FileWriter(write_file_atomically);
}

void JobManager::save_final_locked(const StoredJob& job, const std::string& result_bytes) {
  try {
    if (!store_->finish(job, owner_, result_bytes)) {
      spdlog::warn("job {}: no longer held by this replica (cancelled, or claimed again after "
                   "its lease expired): its end ({}) is not recorded here",
                   job.id, protocol::to_string(job.state));
    }
    unsaved_.erase(job.id);
    unsaved_bytes_.erase(job.id);
  } catch (const StoreError& e) {
    // Shown from memory until the database takes it: a client polling the job sees it end.
    health_.last_storage_error = e.what();
    if (!unsaved_.count(job.id)) {
      spdlog::error("job {}: the database cannot record it as {} ({}); kept in memory and "
                    "retried",
                    job.id, protocol::to_string(job.state), e.what());
    }
    unsaved_[job.id] = job;
    if (store_->holds_results()) unsaved_bytes_[job.id] = result_bytes;
  }
}

void JobManager::retry_unsaved_locked() {
  for (auto it = unsaved_.begin(); it != unsaved_.end();) {
    try {
      const auto bytes = unsaved_bytes_.find(it->first);
      const bool ours = store_->finish(
          it->second, owner_, bytes == unsaved_bytes_.end() ? std::string() : bytes->second);
      spdlog::info("job {}: {} after the storage fault", it->first,
                   ours ? "recorded as " + std::string(protocol::to_string(it->second.state))
                        : std::string("no longer held by this replica, not recorded"));
      unsaved_bytes_.erase(it->first);
      it = unsaved_.erase(it);
    } catch (const StoreError&) {
      return;  // still failing: next time
    }
  }
}

void JobManager::fail_for_storage(const std::string& id, const std::string& why) {
  std::lock_guard<std::mutex> lock(mutex_);
  health_.last_storage_error = why;
  const auto running = running_.find(id);
  if (running != running_.end() && running->second->user_cancelled) return;
  StoredJob job;
  try {
    std::optional<StoredJob> found = store_->find(id);
    if (found) job = std::move(*found);
  } catch (const StoreError&) {
  }
  job.id = id;
  job.problem.clear();
  job.state = JobState::Failed;
  job.error = protocol::ErrorMessage{protocol::kErrorStorage,
                                     "the job could not be recorded: " + why, ""};
  job.updated_ms = now_ms();
  spdlog::info("job {}: failed: {}", id, job.error->message);
  save_final_locked(job, "");
}

JobManager::~JobManager() { stop(); }

void JobManager::start() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (started_) return;
  started_ = true;
  // A job left running died with the previous process: it starts over from its problem. In a
  // shared store its lease decides instead (its replica may be alive).
  const int queued = store_->recover_unfinished();
  if (queued > 0) {
    spdlog::info(store_->holds_results() ? "jobs: {} job(s) queued in the shared store"
                                         : "jobs: {} unfinished job(s) queued again",
                 queued);
  }
  spdlog::info("jobs: {} worker(s) claim jobs from {} as {} (lease {:.1f} s)", limits_.workers,
               store_->describe(), owner_, limits_.lease_seconds);
  for (int i = 0; i < limits_.workers; ++i) workers_.emplace_back([this] { worker_main(); });
  heartbeat_ = std::thread([this] { heartbeat_main(); });
}

void JobManager::stop_claiming() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!claiming_) return;
    claiming_ = false;
  }
  spdlog::info("jobs: no new claims; {} job(s) running here", running_here());
  wake_.notify_all();
}

bool JobManager::wait_idle(std::chrono::steady_clock::time_point deadline) {
  std::unique_lock<std::mutex> lock(mutex_);
  return idle_.wait_until(lock, deadline, [&] { return running_.empty(); });
}

int JobManager::running_here() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(running_.size());
}

void JobManager::heartbeat_main() {
  const auto lease_ms = static_cast<std::int64_t>(limits_.lease_seconds * 1000.0);
  const auto period = std::chrono::duration<double>(limits_.lease_seconds / 3.0);
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopping_) {
    beat_.wait_for(lock, period, [&] { return stopping_; });
    if (stopping_) break;
    std::vector<std::pair<std::string, std::shared_ptr<Running>>> held(running_.begin(),
                                                                       running_.end());
    lock.unlock();
    for (auto& [id, running] : held) {
      double progress = 0.0;
      {
        std::lock_guard<std::mutex> status_lock(running->mutex);
        if (running->has_status) {
          progress = progress_of(running->status, running->max_iterations, running->step,
                                 running->steps, running->step_start);
        }
      }
      try {
        if (!store_->renew(id, owner_, lease_ms, progress) && !running->lost.exchange(true)) {
          // Cancelled (here or on another replica), or claimed again after the lease ran out
          // while the store was unreachable: stop; the row's holder records the end.
          spdlog::info("job {}: the store no longer gives this replica its lease; stopping it",
                       id);
          running->cancel.store(true);
        }
      } catch (const StoreError& e) {
        spdlog::warn("job {}: lease not renewed: {}", id, e.what());
      }
    }
    lock.lock();
  }
}

void JobManager::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
    for (auto& [id, running] : running_) running->cancel.store(true);
  }
  wake_.notify_all();
  beat_.notify_all();
  for (std::thread& t : workers_) t.join();
  workers_.clear();
  if (heartbeat_.joinable()) heartbeat_.join();
}

std::string JobManager::new_id() {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string id;
  for (int i = 0; i < 16; ++i) id += kDigits[random_() & 15];
  return id;
}

StoredJob JobManager::submit(const std::string& problem_text, const engine::Problem& problem,
                             ExportFormat format) {
  check_vertex_limit(problem, limits_.max_vertices, "");
  std::unique_lock<std::mutex> lock(mutex_);
  if (stopping_) throw ApiError(503, protocol::kErrorLimit, "the server is shutting down");
  // The queue is the store's: with replicas sharing it, the limit holds for all of them.
  const int queued = store_->count_by_state()["queued"];
  if (queued >= limits_.max_queued) {
    metrics_.jobs_rejected.fetch_add(1, std::memory_order_relaxed);
    throw ApiError(429, protocol::kErrorLimit,
                   "the job queue is full (" + std::to_string(queued) + " queued); retry later");
  }
  StoredJob job;
  do {
    job.id = new_id();
  } while (store_->find(job.id));
  job.state = JobState::Queued;
  job.problem = problem_text;
  job.format = protocol::to_string(format);
  job.created_ms = job.updated_ms = now_ms();
  // Logged before a worker can see the job, so "submitted" always precedes "running".
  spdlog::info("job {}: submitted ({} vertices requested, {} queued)", job.id, problem.vertices,
               queued + 1);
  try {
    job.seq = store_->insert(job);
  } catch (const StoreError& e) {
    spdlog::error("job {}: not accepted: {}", job.id, e.what());
    throw;
  }
  metrics_.jobs_submitted.fetch_add(1, std::memory_order_relaxed);
  work_posted_ = true;
  lock.unlock();
  wake_.notify_one();
  job.problem.clear();
  return job;
}

std::optional<JobView> JobManager::get(const std::string& id) const {
  std::optional<StoredJob> job = store_->find(id);
  if (!job) return std::nullopt;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto unsaved = unsaved_.find(id);
    if (unsaved != unsaved_.end()) job = unsaved->second;
  }
  job->problem.clear();  // can be 64 MiB; GET never shows it
  JobView view{std::move(*job), std::nullopt, std::nullopt};
  std::shared_ptr<Running> running;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = running_.find(id);
    if (it != running_.end()) running = it->second;
  }
  if (running && view.job.state == JobState::Running) {
    std::lock_guard<std::mutex> lock(running->mutex);
    if (running->has_status) {
      view.live = running->status;
      if (running->step >= 0) view.live_step = running->step;
      view.job.progress = progress_of(running->status, running->max_iterations, running->step,
                                      running->steps, running->step_start);
    }
  }
  return view;
}

std::vector<JobView> JobManager::list(std::optional<JobState> state, int limit,
                                      int offset) const {
  std::vector<JobView> views;
  for (StoredJob& job : store_->list(state, std::clamp(limit, 1, 1000), std::max(0, offset))) {
    views.push_back({std::move(job), std::nullopt, std::nullopt});
  }
  std::lock_guard<std::mutex> lock(mutex_);
  for (JobView& v : views) {
    const auto unsaved = unsaved_.find(v.job.id);
    if (unsaved != unsaved_.end()) {
      v.job = unsaved->second;
      v.job.problem.clear();
      continue;
    }
    const auto it = running_.find(v.job.id);
    if (it == running_.end() || v.job.state != JobState::Running) continue;
    std::lock_guard<std::mutex> status_lock(it->second->mutex);
    if (!it->second->has_status) continue;
    const Running& r = *it->second;
    v.live = r.status;
    if (r.step >= 0) v.live_step = r.step;
    v.job.progress = progress_of(r.status, r.max_iterations, r.step, r.steps, r.step_start);
  }
  return views;
}

StoredJob JobManager::cancel(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::optional<StoredJob> job = store_->find(id);
  if (!job) throw ApiError(404, protocol::kErrorNotFound, "no job '" + id + "'", "");
  job->problem.clear();
  if (job->state == JobState::Cancelled) return *job;
  if (finished(job->state)) {
    throw ApiError(409, protocol::kErrorBadState,
                   std::string("the job is already ") + protocol::to_string(job->state) +
                       "; DELETE with ?purge=true removes it");
  }
  job->state = JobState::Cancelled;
  job->updated_ms = now_ms();
  // Conditional: a replica may have finished it since it was read.
  if (!store_->cancel(id, job->updated_ms)) {
    const std::optional<StoredJob> now = store_->find(id);
    if (!now) throw ApiError(404, protocol::kErrorNotFound, "no job '" + id + "'", "");
    if (now->state != JobState::Cancelled) {
      throw ApiError(409, protocol::kErrorBadState,
                     std::string("the job is already ") + protocol::to_string(now->state) +
                         "; DELETE with ?purge=true removes it");
    }
  }
  const auto running = running_.find(id);
  if (running != running_.end()) {
    // The worker sees the flag after its current iteration and keeps the state cancelled; a
    // job running on another replica stops when its heartbeat finds the row cancelled.
    running->second->user_cancelled = true;
    running->second->cancel.store(true);
  }
  spdlog::info("job {}: cancelled", id);
  return *job;
}

void JobManager::remove(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::optional<StoredJob> job = store_->find(id);
  if (!job) throw ApiError(404, protocol::kErrorNotFound, "no job '" + id + "'", "");
  if (!finished(job->state) || running_.count(id)) {
    throw ApiError(409, protocol::kErrorBadState,
                   std::string("the job is ") + protocol::to_string(job->state) +
                       "; cancel it (DELETE without purge) before removing it");
  }
  store_->remove(id);
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(results_dir_, ec)) {
    if (entry.path().stem() == id) fs::remove(entry.path(), ec);
  }
  spdlog::info("job {}: removed", id);
}

fs::path JobManager::result_file(const std::string& id, ExportFormat format) {
  const std::optional<StoredJob> job = store_->find(id);
  if (!job) throw ApiError(404, protocol::kErrorNotFound, "no job '" + id + "'", "");
  if (job->result.empty()) {
    throw ApiError(409, protocol::kErrorBadState,
                   std::string("the job is ") + protocol::to_string(job->state) +
                       " and has no result");
  }
  const fs::path canonical = results_dir_ / job->result;
  const fs::path wanted = results_dir_ / (id + "." + protocol::to_string(format));
  std::error_code ec;
  if (fs::exists(wanted, ec)) return wanted;
  FileWriter writer;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    writer = write_file_;
  }
  if (store_->holds_results() && !fs::exists(canonical, ec)) {
    // Another replica ran it: the store has the file; this replica keeps a copy.
    const std::optional<std::string> bytes = store_->load_result(id);
    if (!bytes) {
      throw ApiError(503, protocol::kErrorStorage,
                     "the job's result file is missing from " + store_->describe());
    }
    try {
      writer(canonical, *bytes);
    } catch (const StoreError& e) {
      throw ApiError(503, protocol::kErrorStorage,
                     std::string("the result could not be cached: ") + e.what());
    }
    if (canonical == wanted) return wanted;
  }
  // Converted on first request and kept beside the canonical OBJ (exact coordinates).
  const engine::Mesh mesh =
      engine::read_mesh_string(read_file(canonical), engine::MeshFormat::Obj, job->result);
  try {
    writer(wanted, export_bytes(mesh, format));
  } catch (const StoreError& e) {
    throw ApiError(503, protocol::kErrorStorage,
                   std::string("the result could not be converted: ") + e.what());
  }
  return wanted;
}

std::map<std::string, int> JobManager::counts() const {
  std::map<std::string, int> counts = store_->count_by_state();
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& [id, job] : unsaved_) {
    const std::optional<StoredJob> stored = store_->find(id);
    if (!stored || stored->state == job.state) continue;
    --counts[protocol::to_string(stored->state)];
    ++counts[protocol::to_string(job.state)];
  }
  return counts;
}

int JobManager::retry_after_seconds() const {
  std::lock_guard<std::mutex> lock(mutex_);
  // One finished job frees one slot; with no history yet assume a small job's few seconds.
  const double mean = mean_job_seconds_ > 0.0 ? mean_job_seconds_ : 5.0;
  const double wait = std::ceil(mean / limits_.workers);
  return static_cast<int>(std::clamp(wait, 1.0, 3600.0));
}

void JobManager::worker_main() {
  // Parallelism comes from the workers and sessions; nested OpenMP teams would oversubscribe.
  omp_set_num_threads(limits_.omp_threads);
  const auto lease_ms = static_cast<std::int64_t>(limits_.lease_seconds * 1000.0);
  // A submission here wakes a worker at once; other replicas' submissions and expired leases
  // are found by polling. The one-process SQLite store only needs the wake (and the retries).
  const auto poll = store_->holds_results() ? std::chrono::duration<double>(limits_.poll_seconds)
                                            : std::chrono::duration<double>(1.0);
  bool store_down = false;
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      // Rows the database refused are retried every second while the worker waits.
      if (!unsaved_.empty()) retry_unsaved_locked();
      if (stopping_) return;
      if (!claiming_) {
        wake_.wait_for(lock, poll, [&] { return stopping_; });
        continue;
      }
      work_posted_ = false;
    }
    std::optional<StoredJob> claimed;
    try {
      claimed = store_->claim(owner_, lease_ms);
      if (store_down) spdlog::info("jobs: the store answers again; claiming");
      store_down = false;
    } catch (const StoreError& e) {
      // Nothing is lost: the queued rows wait in the store until it answers again.
      if (!store_down) spdlog::error("jobs: cannot claim ({}); retrying every second", e.what());
      store_down = true;
      std::unique_lock<std::mutex> lock(mutex_);
      health_.last_storage_error = e.what();
      wake_.wait_for(lock, std::chrono::seconds(1), [&] { return stopping_; });
      continue;
    }
    if (!claimed) {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait_for(lock, poll, [&] { return stopping_ || !claiming_ || work_posted_; });
      continue;
    }
    const std::string id = claimed->id;
    auto running = std::make_shared<Running>();
    bool give_back = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      give_back = stopping_ || !claiming_;
      if (!give_back) running_[id] = running;
    }
    if (give_back) {
      try {
        store_->release(id, owner_);
      } catch (const StoreError& e) {
        spdlog::warn("job {}: lease not released ({}); it expires", id, e.what());
      }
      continue;
    }
    try {
      run_job(std::move(*claimed), *running);
    } catch (const std::exception& e) {
      // Only the store can throw here (disk full, read-only, database removed): the job ends
      // failed, saying why (in memory when the database cannot take even that), and the worker
      // lives on.
      spdlog::error("job {}: {}", id, e.what());
      fail_for_storage(id, e.what());
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      running_.erase(id);
    }
    idle_.notify_all();
  }
}

void JobManager::run_job(StoredJob job, Running& running) {
  const std::string id = job.id;
  const std::string problem_text = std::move(job.problem);
  job.problem.clear();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (job.attempts > 1) {
      spdlog::info("job {}: running (attempt {}: claimed again, its earlier run did not finish)",
                   id, job.attempts);
    } else {
      spdlog::info("job {}: running", id);
    }
  }
  const auto started = std::chrono::steady_clock::now();

  engine::SolveRun run;
  const engine::SolveResult& result = run.result;
  int planned_steps = 0;
  bool solved = false;
  std::optional<protocol::BoundarySources> job_sources;
  try {
    protocol::BoundarySources sources;
    const engine::Problem problem = protocol::parse_problem_text(problem_text, sources);
    job_sources = sources;
    check_vertex_limit(problem, limits_.max_vertices, "");
    planned_steps = problem.process ? problem.process->steps : problem.sweep ? problem.sweep->steps : 0;
    {
      std::lock_guard<std::mutex> lock(running.mutex);
      running.max_iterations = problem.max_iterations;
      running.steps = planned_steps;
    }
    // A small edge_length must not grow the mesh past this server's vertex limit.
    engine::SolverOptions solver_options;
    solver_options.max_vertices = limits_.max_vertices;
    solver_options.initial_from_problem = true;  // coarse to fine applies (solver.hpp)
    try {
      engine::Model initial = engine::build_initial_model(problem);
      // Iterations run on an engine slot that no live session wants (engine_scheduler.hpp).
      EngineLease lease(limits_.scheduler, EngineScheduler::Priority::Batch, &running.cancel,
                        limits_.omp_threads);
      // One entry point for a plain solve, a boundary process and a sweep (engine/solve.hpp):
      // each status carries its step and the run's global iteration counter.
      engine::SolveObserver observer;
      observer.event = [&](const engine::SolverEvent& e) {
        if (e.kind != engine::SolverEvent::Kind::Step) return;
        std::lock_guard<std::mutex> lock(running.mutex);
        running.step = e.step;
        running.step_start = e.iteration;
      };
      observer.iteration = [&](int, const engine::Model&, const engine::IterationStatus& s) {
        metrics_.add_iteration();
        {
          std::lock_guard<std::mutex> lock(running.mutex);
          running.status = s;
          running.has_status = true;
        }
        lease.checkpoint();
      };
      run = engine::solve(problem, std::move(initial), observer, &running.cancel, solver_options);
      // The last solve's own iterations: a share of its max_iterations.
      job.progress = run.stepped() ? progress_of(run.per_step.back(), problem.max_iterations,
                                                 run.steps_done, planned_steps, 0)
                                   : progress_of(run.result.status, problem.max_iterations);
    } catch (const protocol::ProblemError&) {
      throw;
    } catch (const engine::InvalidInput& e) {
      // The engine names its own vectors ("/cables/0/length"): report the document's pointer.
      throw protocol::in_document(e, sources);
    }
    solved = true;
  } catch (const ApiError& e) {
    job.state = JobState::Failed;
    job.error = e.error();
  } catch (const std::exception& e) {
    job.state = JobState::Failed;
    job.error = protocol::make_error(e);
  }

  // The report and the mesh file are written before taking the lock: both can take a while
  // for a large mesh and GET must not wait for them.
  std::string result_name;
  std::string result_bytes;     // the canonical OBJ, for a store that holds results
  std::string storage_failure;  // why the result file could not be written
  if (solved) {
    protocol::ReportExtras extras;
    extras.version = version();
    extras.sources = job_sources;
    job.report = protocol::make_report(run, extras);
    if (result.reason != engine::StopReason::Cancelled) {
      result_name = id + ".obj";
      FileWriter writer;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        writer = write_file_;
      }
      try {
        result_bytes = engine::write_mesh_string(result.model.mesh, engine::MeshFormat::Obj);
        writer(results_dir_ / result_name, result_bytes);
        if (!store_->holds_results()) result_bytes.clear();
      } catch (const std::exception& e) {
        storage_failure = e.what();
        result_name.clear();
      }
    }
  }

  std::lock_guard<std::mutex> lock(mutex_);
  const auto discard_result = [&] {
    if (result_name.empty()) return;
    std::error_code ignored;
    fs::remove(results_dir_ / result_name, ignored);
  };
  if (running.user_cancelled) {
    // Cancelled here: the row says so already; the report of the part that ran is added.
    job.state = JobState::Cancelled;
    job.error.reset();
    job.result.clear();
    job.updated_ms = now_ms();
    discard_result();
    try {
      store_->update(job);
    } catch (const StoreError& e) {
      spdlog::warn("job {}: the report of the cancelled run is not recorded: {}", id, e.what());
    }
    return;
  }
  if (running.lost.load()) {
    // Cancelled on another replica, or claimed again by one after this lease ran out: the
    // row belongs to its new holder, and this run's end is not recorded.
    discard_result();
    spdlog::info("job {}: stopped, no longer held by this replica; its result is discarded", id);
    return;
  }
  if (solved && result.reason == engine::StopReason::Cancelled) {
    // Interrupted by shutdown: queued again for another replica or the next start.
    discard_result();
    bool released = false;
    try {
      released = store_->release(id, owner_);
    } catch (const StoreError& e) {
      spdlog::warn("job {}: lease not released ({}); it expires", id, e.what());
    }
    spdlog::info("job {}: interrupted by shutdown; {}", id,
                 released ? "its lease is released and it is queued again"
                          : "it is queued again when its lease expires");
    return;
  }
  if (!storage_failure.empty()) {
    job.state = JobState::Failed;
    job.result.clear();
    job.error = protocol::ErrorMessage{
        protocol::kErrorStorage,
        "the solve ended (" + std::string(engine::to_string(result.reason)) +
            ") but its result could not be saved: " + storage_failure,
        ""};
    health_.last_storage_error = storage_failure;
  } else if (solved) {
    job.result = result_name;
    if (result.reason == engine::StopReason::NumericalFailure) {
      job.state = JobState::Failed;  // the last good state is still served as the result
      job.error = protocol::ErrorMessage{protocol::kErrorInternal, result.message, ""};
    } else if (result.reason == engine::StopReason::Diverged ||
               result.reason == engine::StopReason::NoFilm) {
      // The problem's own limit (its control has no stable film): failed, with the last state.
      job.state = JobState::Failed;
      job.error = protocol::ErrorMessage{protocol::kErrorLimit, result.message, ""};
    } else {
      job.state = JobState::Done;
      job.progress = 1.0;
    }
  }
  job.updated_ms = now_ms();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  mean_job_seconds_ = mean_job_seconds_ > 0.0 ? 0.8 * mean_job_seconds_ + 0.2 * seconds : seconds;
  // Logged before the record changes: a client that sees the final state finds the line too.
  spdlog::info("job {}: {} after {:.2f} s{}{}", id, protocol::to_string(job.state), seconds,
               solved ? std::string(" (") + engine::to_string(result.reason) + ")" : "",
               job.error ? ": " + job.error->message : "");
  save_final_locked(job, result_bytes);
}

}  // namespace plateau::server
