// Batch jobs: a bounded FIFO queue in the job store (SQLite, or PostgreSQL shared by replicas),
// a fixed pool of worker threads that claim jobs under a lease, and result files, so jobs and
// results survive a restart or the loss of a replica.
#pragma once
#include "plateau/server/engine_scheduler.hpp"
#include "plateau/engine/problem.hpp"
#include "plateau/engine/solver.hpp"
#include "plateau/protocol/messages.hpp"
#include "plateau/server/job_store.hpp"
#include "plateau/server/metrics.hpp"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace plateau::server {

struct JobLimits {
  int workers = 1;           ///< worker threads, each running one job at a time
  int max_queued = 64;       ///< queued (not yet running) jobs; one more gives 429
  int max_vertices = 200000; ///< per problem (check_vertex_limit)
  int omp_threads = 1;       ///< OpenMP threads per worker (the engine's face loops)
  /// Where the rows live: "" (DATA/jobs.sqlite), "sqlite:PATH" or a postgresql:// DSN shared
  /// by replicas (open_job_store).
  std::string store;
  double lease_seconds = 30.0;  ///< a claimed job's lease; a heartbeat renews it at a third
  double poll_seconds = 0.25;   ///< how often an idle worker looks for work in a shared store
  int connect_attempts = 10;    ///< tries to reach a PostgreSQL store at start

  /// The process's engine slots: a job iterates only on a slot no live session wants, with
  /// the OpenMP team the scheduler grants. Null: unscheduled, omp_threads threads.
  EngineScheduler* scheduler = nullptr;
};

/// A job as GET shows it: the stored row, plus the solver's latest metrics while it runs.
struct JobView {
  StoredJob job;
  std::optional<engine::IterationStatus> live;
  /// With live, for a boundary process: the step being solved (0 = the first solve).
  std::optional<int> live_step;
};

/// What the data directory holds that the job database does not explain, found at start.
struct StoreHealth {
  bool database_was_empty = false;   ///< no jobs table in the file (new, or emptied to 0 bytes)
  int orphan_results = 0;            ///< files in results/ of no job row
  std::vector<std::string> orphans;  ///< their names (at most 20)
  int unsaved_jobs = 0;              ///< finished jobs the database could not record (in memory)
  std::string last_storage_error;    ///< the last write that failed ("" when none)
};

/// Owns the job queue and the workers. Thread-safe; every public call is short except stop().
class JobManager {
 public:
  /// Writes a whole file (the result meshes); throws on failure with the system's reason.
  using FileWriter =
      std::function<void(const std::filesystem::path& path, const std::string& bytes)>;

  /// Opens the store limits.store names (DATA/jobs.sqlite by default; its migrations run) and
  /// DATA/results/ (the result files, or with a shared store a cache of them); throws StoreError
  /// or std::filesystem::filesystem_error when either is unusable.
  JobManager(const std::filesystem::path& data_dir, JobLimits limits, Metrics& metrics);
  /// Stops and joins the workers (as stop()).
  ~JobManager();
  JobManager(const JobManager&) = delete;
  JobManager& operator=(const JobManager&) = delete;

  /// Queues the jobs a previous process left running (SQLite; a shared store leaves them to
  /// their leases), then starts the workers and the lease heartbeat.
  void start();
  /// Interrupts running jobs, releases their leases (queued again, for another replica or the
  /// next start) and joins every worker. Idempotent.
  void stop();
  /// The first step of a drain: workers claim no new job; running ones go on.
  void stop_claiming();
  /// Waits until no job runs here or `deadline` passes; true when none runs.
  bool wait_idle(std::chrono::steady_clock::time_point deadline);
  /// True after stop_claiming() (a drain).
  bool draining() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return !claiming_;
  }
  /// Jobs running in this process.
  int running_here() const;
  /// This replica's name in the store's owner column (host:pid:random).
  const std::string& owner() const { return owner_; }
  /// The store, for logs ("SQLite file ..." or "PostgreSQL postgresql://...").
  std::string store_description() const { return store_->describe(); }

  /// Stores and queues a validated problem (`problem_text` is the document as submitted, kept
  /// so a restart loses nothing). Throws ApiError 429 (code limit) when the queue is full and
  /// ApiError 413 over the vertex limit.
  StoredJob submit(const std::string& problem_text, const engine::Problem& problem,
                   protocol::ExportFormat format);

  /// The job, or nothing for an unknown id.
  std::optional<JobView> get(const std::string& id) const;
  /// Jobs newest first (limit in [1, 1000]); `state` filters.
  std::vector<JobView> list(std::optional<protocol::JobState> state, int limit, int offset) const;

  /// Cancels a queued or running job (a cancelled one is returned as it is). Throws ApiError 404
  /// for an unknown id and 409 (bad_state) for a job that already finished.
  StoredJob cancel(const std::string& id);
  /// Deletes a finished or cancelled job's record and files. Throws ApiError 404 / 409 (a job
  /// that is queued or running must be cancelled first).
  void remove(const std::string& id);

  /// The job's result as a file in `format`, converted from the stored mesh on first use.
  /// Throws ApiError 404 (unknown job) or 409 (no result: not finished, failed or cancelled).
  std::filesystem::path result_file(const std::string& id, protocol::ExportFormat format);

  /// Jobs per state name, every state present.
  std::map<std::string, int> counts() const;
  /// Seconds a client should wait after a 429: the expected time until a queue slot frees.
  int retry_after_seconds() const;
  const JobLimits& limits() const { return limits_; }
  /// Orphaned results found at start and storage failures since.
  StoreHealth store_health() const;
  /// Replaces how result files are written (write-then-rename by default): a fault-injection
  /// seam for tests (a writer that throws as a full disk does).
  void set_file_writer(FileWriter writer);

 private:
  struct Running {
    std::atomic<bool> cancel{false};
    std::atomic<bool> lost{false};  // the store says the job is no longer ours (heartbeat)
    bool user_cancelled = false;  // guarded by JobManager::mutex_
    std::mutex mutex;             // guards status
    engine::IterationStatus status;
    bool has_status = false;
    int max_iterations = 0;
    int step = -1;   // a boundary process's current step, else -1
    int steps = 0;   // its planned steps
    int step_start = 0;  // the global iteration count when that step began
  };

  void worker_main();
  void heartbeat_main();
  void run_job(StoredJob job, Running& running);
  // Records a job's final row; when the database cannot, keeps it in unsaved_ (GET shows it)
  // and retries later. Needs mutex_.
  void save_final_locked(const StoredJob& job, const std::string& result_bytes);
  void retry_unsaved_locked();
  // A job whose record could not be written at all (the "running" update): failed, saying why.
  void fail_for_storage(const std::string& id, const std::string& why);
  void find_orphans();
  std::string new_id();

  std::filesystem::path data_dir_;
  std::filesystem::path results_dir_;
  JobLimits limits_;
  Metrics& metrics_;
  std::unique_ptr<JobStore> store_;
  std::string owner_;

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;   // running_ lost an entry
  std::condition_variable beat_;   // wakes the heartbeat to stop (not submissions: wake_)
  bool work_posted_ = false;       // a submission since a worker last looked
  std::map<std::string, std::shared_ptr<Running>> running_;
  std::vector<std::thread> workers_;
  std::thread heartbeat_;
  bool stopping_ = false;
  bool claiming_ = true;
  bool started_ = false;
  double mean_job_seconds_ = 0.0;  // moving average of finished jobs, for Retry-After
  FileWriter write_file_;          // guarded by mutex_ (copied before use)
  std::map<std::string, StoredJob> unsaved_;  // final rows the database refused
  std::map<std::string, std::string> unsaved_bytes_;  // their result files (shared store)
  StoreHealth health_;             // guarded by mutex_
  std::mt19937_64 random_;
};

}  // namespace plateau::server
