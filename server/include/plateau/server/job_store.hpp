// Durable batch-job records: one SQLite database under the data directory, or a PostgreSQL
// database that several replicas share.
#pragma once
#include "plateau/protocol/job_json.hpp"
#include "plateau/protocol/messages.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

struct sqlite3;

namespace plateau::server {

/// The database could not be opened, read or written.
class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One job row. Times are milliseconds since the Unix epoch (UTC).
struct StoredJob {
  std::string id;
  protocol::JobState state = protocol::JobState::Queued;
  std::string problem;  ///< the submitted problem document, JSON text (empty in list views)
  std::string format = "obj";  ///< default format of GET .../result
  std::int64_t created_ms = 0;
  std::int64_t updated_ms = 0;
  double progress = 0.0;
  nlohmann::json report = nullptr;             ///< make_report's JSON, or null
  std::optional<protocol::ErrorMessage> error;  ///< why it failed
  std::string result;                           ///< result mesh file name, "" when none
  std::int64_t seq = 0;                         ///< submission order (queue order)
  std::string owner;                            ///< replica holding the lease, "" when none
  int attempts = 0;                             ///< times a worker claimed it
};

/// Where job rows live, behind one interface: the default SQLite file of one process, or a
/// PostgreSQL database shared by replicas (pg_job_store.cpp). Every call is thread-safe and
/// short; failures throw StoreError naming the store.
///
/// Claims: a worker takes the oldest queued job (or a running one whose lease expired: its
/// replica died) with claim(), renews the lease with renew() while it runs, and records the end
/// with finish(), which only the lease holder can do, so a job runs to completion once.
class JobStore {
 public:
  virtual ~JobStore() = default;

  /// Adds a new job (its seq is assigned and returned).
  virtual std::int64_t insert(const StoredJob& job) = 0;
  /// Writes state, updated_ms, progress, report, error and result of an existing job,
  /// whoever holds it (cancel, a failed start).
  virtual void update(const StoredJob& job) = 0;
  /// The job with its problem text, or nothing.
  virtual std::optional<StoredJob> find(const std::string& id) const = 0;
  /// Jobs newest first, without problem text; `state` filters when given.
  virtual std::vector<StoredJob> list(std::optional<protocol::JobState> state, int limit,
                                      int offset) const = 0;
  /// Number of jobs per state name; every state is present.
  virtual std::map<std::string, int> count_by_state() const = 0;
  /// Deletes a job's row (and its stored result); false when there was none.
  virtual bool remove(const std::string& id) = 0;
  /// Every job id.
  virtual std::set<std::string> ids() const = 0;

  /// Marks the oldest claimable job running for `owner` with a lease of `lease_ms` and returns
  /// it with its problem text; nothing when no job is claimable. `attempts` counts claims.
  virtual std::optional<StoredJob> claim(const std::string& owner, std::int64_t lease_ms) = 0;
  /// Extends `owner`'s lease on a running job and records its progress; false when the job is
  /// no longer running under this owner (cancelled, or re-claimed after the lease expired).
  virtual bool renew(const std::string& id, const std::string& owner, std::int64_t lease_ms,
                     double progress) = 0;
  /// Records the final row of a job `owner` holds, with the result file's bytes when the store
  /// keeps results (holds_results()); false when the job is no longer ours (nothing written).
  virtual bool finish(const StoredJob& job, const std::string& owner,
                      const std::string& result_bytes) = 0;
  /// Marks a queued or running job cancelled (whoever holds it: its heartbeat sees it); false
  /// when it is in neither state any more (it finished meanwhile, on any replica).
  virtual bool cancel(const std::string& id, std::int64_t updated_ms) = 0;
  /// Puts a running job `owner` holds back in the queue (a drain that ran out of time).
  virtual bool release(const std::string& id, const std::string& owner) = 0;
  /// Requeues every running job of a previous process; returns how many jobs are queued now.
  /// Only a store of one process (SQLite) does this; a shared one leaves it to the leases.
  virtual int recover_unfinished() = 0;

  /// True when result files live in the store (shared by replicas), not only on local disk.
  virtual bool holds_results() const = 0;
  /// The stored result file `name` of job `id` (holds_results() stores), or nothing.
  virtual std::optional<std::string> load_result(const std::string& id) const = 0;
  /// False when the store had no jobs table when it was opened: new, or emptied (0 bytes).
  virtual bool had_jobs_table() const = 0;
  /// For logs: "SQLite file PATH" or the DSN without its password.
  virtual std::string describe() const = 0;
};

/// Job rows in SQLite (WAL mode). One connection guarded by a mutex: the HTTP threads and the
/// workers all go through here, and every statement is short. One process owns the file, so
/// leases never expire here while it lives and recover_unfinished() requeues at start.
class SqliteJobStore final : public JobStore {
 public:
  /// Opens or creates the database at `path`; throws StoreError, also when the file fails
  /// SQLite's integrity check (a damaged store is refused, never written into).
  explicit SqliteJobStore(const std::filesystem::path& path);
  ~SqliteJobStore() override;
  SqliteJobStore(const SqliteJobStore&) = delete;
  SqliteJobStore& operator=(const SqliteJobStore&) = delete;

  std::int64_t insert(const StoredJob& job) override;
  void update(const StoredJob& job) override;
  std::optional<StoredJob> find(const std::string& id) const override;
  std::vector<StoredJob> list(std::optional<protocol::JobState> state, int limit,
                              int offset) const override;
  std::map<std::string, int> count_by_state() const override;
  bool remove(const std::string& id) override;
  std::set<std::string> ids() const override;
  std::optional<StoredJob> claim(const std::string& owner, std::int64_t lease_ms) override;
  bool renew(const std::string& id, const std::string& owner, std::int64_t lease_ms,
             double progress) override;
  bool finish(const StoredJob& job, const std::string& owner,
              const std::string& result_bytes) override;
  bool cancel(const std::string& id, std::int64_t updated_ms) override;
  bool release(const std::string& id, const std::string& owner) override;
  int recover_unfinished() override;
  bool holds_results() const override { return false; }
  std::optional<std::string> load_result(const std::string&) const override { return {}; }
  bool had_jobs_table() const override { return had_jobs_table_; }
  std::string describe() const override { return "SQLite file " + path_.string(); }

 private:
  using Arg = std::variant<std::string, std::int64_t, double>;
  std::vector<StoredJob> query(const char* sql, const std::vector<Arg>& args,
                               bool with_problem) const;
  // Runs a statement that changes rows; returns how many it changed.
  int execute(const char* sql, const std::vector<Arg>& args);

  void check_integrity(const std::filesystem::path& path);

  std::filesystem::path path_;
  mutable std::mutex mutex_;
  sqlite3* db_ = nullptr;
  bool had_jobs_table_ = false;
};

/// Opens the store `spec` names: "" for DATA_DIR/jobs.sqlite, "sqlite:PATH" for another file,
/// or a "postgresql://USER[:PASSWORD]@HOST:PORT/DB" DSN (libpq), whose migrations run here.
/// `connect_attempts` tries (one second apart, then longer) before an unreachable server is an
/// error. Throws StoreError naming the store and the setting (--store) at fault.
std::unique_ptr<JobStore> open_job_store(const std::string& spec,
                                         const std::filesystem::path& data_dir,
                                         int connect_attempts = 10);

/// A DSN with its password replaced by "***", for logs and error messages.
std::string redact_dsn(const std::string& dsn);

/// A job's error as both stores keep it: {"code", "message", "pointer"} as JSON text, "" for
/// none; parse_error_text is its inverse (text that is not such JSON becomes an internal error
/// carrying the text).
std::string error_text(const std::optional<protocol::ErrorMessage>& error);
std::optional<protocol::ErrorMessage> parse_error_text(const std::string& text);

/// Every job state (protocol::to_string) with a count of 0: what count_by_state starts from, so
/// that a state with no jobs still shows.
std::map<std::string, int> zero_state_counts();

}  // namespace plateau::server
