#include "plateau/server/jobs.hpp"

#include "plateau/engine/errors.hpp"
#include "plateau/engine/initial.hpp"
#include "plateau/engine/io.hpp"
#include "plateau/engine/process.hpp"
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
double progress_of(const engine::IterationStatus& s, int max_iterations, int step, int steps) {
  const double current = progress_of(s, max_iterations);
  if (step < 0) return current;
  return std::clamp((step + current) / (steps + 1), 0.0, 1.0);
}

// Creates DATA/ and DATA/results/ (before the store opens its file there) and names the database.
fs::path prepare_data_dir(const fs::path& data_dir) {
  fs::create_directories(data_dir / "results");
  return data_dir / "jobs.sqlite";
}

}  // namespace

JobManager::JobManager(const fs::path& data_dir, JobLimits limits, Metrics& metrics)
    : data_dir_(data_dir),
      results_dir_(data_dir / "results"),
      limits_(limits),
      metrics_(metrics),
      store_(prepare_data_dir(data_dir)),
      write_file_(write_file_atomically),
      random_(std::random_device{}()) {
  limits_.workers = std::max(1, limits_.workers);
  limits_.max_queued = std::max(0, limits_.max_queued);
  limits_.omp_threads = std::max(1, limits_.omp_threads);
  find_orphans();
}

void JobManager::find_orphans() {
  // Result files are named ID.FORMAT: one whose ID has no row lost its record (an emptied or
  // replaced database, or a removal interrupted between the row and its files).
  const std::set<std::string> ids = store_.ids();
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
  health_.database_was_empty = !store_.had_jobs_table();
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

void JobManager::save_final_locked(const StoredJob& job) {
  try {
    store_.update(job);
    unsaved_.erase(job.id);
  } catch (const StoreError& e) {
    // Shown from memory until the database takes it: a client polling the job sees it end.
    health_.last_storage_error = e.what();
    if (!unsaved_.count(job.id)) {
      spdlog::error("job {}: the database cannot record it as {} ({}); kept in memory and "
                    "retried",
                    job.id, protocol::to_string(job.state), e.what());
    }
    unsaved_[job.id] = job;
  }
}

void JobManager::retry_unsaved_locked() {
  for (auto it = unsaved_.begin(); it != unsaved_.end();) {
    try {
      store_.update(it->second);
      spdlog::info("job {}: recorded as {} after the storage fault", it->first,
                   protocol::to_string(it->second.state));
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
    std::optional<StoredJob> found = store_.find(id);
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
  save_final_locked(job);
}

JobManager::~JobManager() { stop(); }

void JobManager::start() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (started_) return;
  started_ = true;
  // A job left running died with the previous process: it starts over from its problem.
  for (StoredJob& job : store_.unfinished()) {
    if (job.state == JobState::Running) {
      job.state = JobState::Queued;
      job.progress = 0.0;
      job.updated_ms = now_ms();
      store_.update(job);
    }
    queue_.push_back(job.id);
  }
  if (!queue_.empty()) spdlog::info("jobs: {} unfinished job(s) queued again", queue_.size());
  for (int i = 0; i < limits_.workers; ++i) workers_.emplace_back([this] { worker_main(); });
}

void JobManager::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
    for (auto& [id, running] : running_) running->cancel.store(true);
  }
  wake_.notify_all();
  for (std::thread& t : workers_) t.join();
  workers_.clear();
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
  if (static_cast<int>(queue_.size()) >= limits_.max_queued) {
    metrics_.jobs_rejected.fetch_add(1, std::memory_order_relaxed);
    throw ApiError(429, protocol::kErrorLimit,
                   "the job queue is full (" + std::to_string(queue_.size()) +
                       " queued); retry later");
  }
  StoredJob job;
  do {
    job.id = new_id();
  } while (store_.find(job.id));
  job.state = JobState::Queued;
  job.problem = problem_text;
  job.format = protocol::to_string(format);
  job.created_ms = job.updated_ms = now_ms();
  job.seq = store_.insert(job);
  queue_.push_back(job.id);
  metrics_.jobs_submitted.fetch_add(1, std::memory_order_relaxed);
  // Logged before a worker can see the job, so "submitted" always precedes "running".
  spdlog::info("job {}: submitted ({} vertices requested, {} queued)", job.id, problem.vertices,
               queue_.size());
  lock.unlock();
  wake_.notify_one();
  job.problem.clear();
  return job;
}

std::optional<JobView> JobManager::get(const std::string& id) const {
  std::optional<StoredJob> job = store_.find(id);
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
                                      running->steps);
    }
  }
  return view;
}

std::vector<JobView> JobManager::list(std::optional<JobState> state, int limit,
                                      int offset) const {
  std::vector<JobView> views;
  for (StoredJob& job : store_.list(state, std::clamp(limit, 1, 1000), std::max(0, offset))) {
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
    v.job.progress = progress_of(r.status, r.max_iterations, r.step, r.steps);
  }
  return views;
}

StoredJob JobManager::cancel(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::optional<StoredJob> job = store_.find(id);
  if (!job) throw ApiError(404, protocol::kErrorNotFound, "no job '" + id + "'", "");
  job->problem.clear();
  if (job->state == JobState::Cancelled) return *job;
  if (finished(job->state)) {
    throw ApiError(409, protocol::kErrorBadState,
                   std::string("the job is already ") + protocol::to_string(job->state) +
                       "; DELETE with ?purge=true removes it");
  }
  const auto queued = std::find(queue_.begin(), queue_.end(), id);
  if (queued != queue_.end()) queue_.erase(queued);
  const auto running = running_.find(id);
  if (running != running_.end()) {
    // The worker sees the flag after its current iteration and keeps the state cancelled.
    running->second->user_cancelled = true;
    running->second->cancel.store(true);
  }
  job->state = JobState::Cancelled;
  job->updated_ms = now_ms();
  store_.update(*job);
  spdlog::info("job {}: cancelled", id);
  return *job;
}

void JobManager::remove(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  std::optional<StoredJob> job = store_.find(id);
  if (!job) throw ApiError(404, protocol::kErrorNotFound, "no job '" + id + "'", "");
  if (!finished(job->state) || running_.count(id)) {
    throw ApiError(409, protocol::kErrorBadState,
                   std::string("the job is ") + protocol::to_string(job->state) +
                       "; cancel it (DELETE without purge) before removing it");
  }
  store_.remove(id);
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(results_dir_, ec)) {
    if (entry.path().stem() == id) fs::remove(entry.path(), ec);
  }
  spdlog::info("job {}: removed", id);
}

fs::path JobManager::result_file(const std::string& id, ExportFormat format) {
  const std::optional<StoredJob> job = store_.find(id);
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
  // Converted on first request and kept beside the canonical OBJ (exact coordinates).
  const engine::Mesh mesh =
      engine::read_mesh_string(read_file(canonical), engine::MeshFormat::Obj, job->result);
  FileWriter writer;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    writer = write_file_;
  }
  try {
    writer(wanted, export_bytes(mesh, format));
  } catch (const StoreError& e) {
    throw ApiError(503, protocol::kErrorStorage,
                   std::string("the result could not be converted: ") + e.what());
  }
  return wanted;
}

std::map<std::string, int> JobManager::counts() const {
  std::map<std::string, int> counts = store_.count_by_state();
  std::lock_guard<std::mutex> lock(mutex_);
  for (const auto& [id, job] : unsaved_) {
    const std::optional<StoredJob> stored = store_.find(id);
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
  for (;;) {
    std::string id;
    std::shared_ptr<Running> running;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      // Rows the database refused are retried every second while the worker waits.
      for (;;) {
        if (!unsaved_.empty()) retry_unsaved_locked();
        if (stopping_ || !queue_.empty()) break;
        if (unsaved_.empty()) {
          wake_.wait(lock);
        } else {
          wake_.wait_for(lock, std::chrono::seconds(1));
        }
      }
      if (stopping_) return;
      id = queue_.front();
      queue_.pop_front();
      running = std::make_shared<Running>();
      running_[id] = running;
    }
    try {
      run_job(id, *running);
    } catch (const std::exception& e) {
      // Only the store can throw here (disk full, read-only, database removed): the job ends
      // failed, saying why (in memory when the database cannot take even that), and the worker
      // lives on.
      spdlog::error("job {}: {}", id, e.what());
      fail_for_storage(id, e.what());
    }
    std::lock_guard<std::mutex> lock(mutex_);
    running_.erase(id);
  }
}

void JobManager::run_job(const std::string& id, Running& running) {
  std::optional<StoredJob> found = store_.find(id);
  if (!found || finished(found->state)) return;
  StoredJob job = std::move(*found);
  const std::string problem_text = std::move(job.problem);
  job.problem.clear();
  job.state = JobState::Running;
  job.progress = 0.0;
  job.updated_ms = now_ms();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (running.user_cancelled) return;  // cancelled between the pop and here
    spdlog::info("job {}: running", id);
    store_.update(job);
  }
  const auto started = std::chrono::steady_clock::now();

  engine::SolveResult result;
  std::optional<engine::ProcessResult> process;
  int planned_steps = 0;
  bool solved = false;
  std::optional<protocol::BoundarySources> job_sources;
  std::optional<engine::Sweep> job_sweep;
  try {
    protocol::BoundarySources sources;
    const engine::Problem problem = protocol::parse_problem_text(problem_text, sources);
    job_sources = sources;
    job_sweep = problem.sweep;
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
      if (problem.process || problem.sweep) {
        // A boundary process or a sweep (engine/process.hpp): each step's status carries its step.
        const engine::ProcessObserver observer =
            [&](int step, const engine::Model&, const engine::IterationStatus& s) {
              metrics_.add_iteration();
              std::lock_guard<std::mutex> lock(running.mutex);
              running.status = s;
              running.step = step;
              running.has_status = true;
            };
        process = problem.sweep ? engine::solve_sweep(std::move(initial), problem, solver_options,
                                                      observer, &running.cancel)
                                : engine::solve_process(std::move(initial), problem, solver_options,
                                                        observer, &running.cancel);
        result = process->result;
        job.progress = progress_of(result.status, problem.max_iterations, process->steps_done,
                                   planned_steps);
      } else {
        engine::Solver solver(std::move(initial), problem, solver_options);
        const engine::Observer observer = [&](const engine::Model&,
                                              const engine::IterationStatus& s) {
          metrics_.add_iteration();
          std::lock_guard<std::mutex> lock(running.mutex);
          running.status = s;
          running.has_status = true;
        };
        result = solver.run(observer, &running.cancel);
        job.progress = progress_of(result.status, problem.max_iterations);
      }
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
  std::string storage_failure;  // why the result file could not be written
  if (solved) {
    protocol::ReportExtras extras;
    extras.version = version();
    extras.sources = job_sources;
    job.report = process && job_sweep ? protocol::make_sweep_report(*process, *job_sweep, extras)
                 : process            ? protocol::make_report(*process, planned_steps, extras)
                                      : protocol::make_report(result, extras);
    if (result.reason != engine::StopReason::Cancelled) {
      result_name = id + ".obj";
      FileWriter writer;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        writer = write_file_;
      }
      try {
        writer(results_dir_ / result_name,
               engine::write_mesh_string(result.model.mesh, engine::MeshFormat::Obj));
      } catch (const std::exception& e) {
        storage_failure = e.what();
        result_name.clear();
      }
    }
  }

  std::lock_guard<std::mutex> lock(mutex_);
  if (running.user_cancelled) {
    job.state = JobState::Cancelled;
    job.error.reset();
    if (!result_name.empty()) {
      std::error_code ignored;
      fs::remove(results_dir_ / result_name, ignored);
    }
  } else if (solved && result.reason == engine::StopReason::Cancelled) {
    // Interrupted by shutdown: the row stays "running" and the next start runs it again.
    spdlog::info("job {}: interrupted by shutdown; queued for the next start", id);
    return;
  } else if (!storage_failure.empty()) {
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
  save_final_locked(job);
}

}  // namespace plateau::server
