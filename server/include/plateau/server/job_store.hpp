// Durable batch-job records: one SQLite database under the data directory.
#pragma once
#include "plateau/protocol/job_json.hpp"
#include "plateau/protocol/messages.hpp"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <map>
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
};

/// Job rows in SQLite (WAL mode). One connection guarded by a mutex: the HTTP threads and the
/// workers all go through here, and every statement is short.
class JobStore {
 public:
  /// Opens or creates the database at `path`; throws StoreError, also when the file fails
  /// SQLite's integrity check (a damaged store is refused, never written into).
  explicit JobStore(const std::filesystem::path& path);
  ~JobStore();
  JobStore(const JobStore&) = delete;
  JobStore& operator=(const JobStore&) = delete;

  /// Adds a new job (its seq is assigned and returned).
  std::int64_t insert(const StoredJob& job);
  /// Writes state, updated_ms, progress, report, error and result of an existing job.
  void update(const StoredJob& job);
  /// The job with its problem text, or nothing.
  std::optional<StoredJob> find(const std::string& id) const;
  /// Jobs newest first, without problem text; `state` filters when given.
  std::vector<StoredJob> list(std::optional<protocol::JobState> state, int limit,
                              int offset) const;
  /// Queued and running jobs in submission order, with problem text (for a restart).
  std::vector<StoredJob> unfinished() const;
  /// Number of jobs per state name; every state is present.
  std::map<std::string, int> count_by_state() const;
  /// Deletes a job's row; false when there was none.
  bool remove(const std::string& id);
  /// Every job id.
  std::set<std::string> ids() const;
  /// False when the file had no jobs table when it was opened: new, or emptied (0 bytes).
  bool had_jobs_table() const { return had_jobs_table_; }

 private:
  using Arg = std::variant<std::string, std::int64_t>;
  std::vector<StoredJob> query(const char* sql, const std::vector<Arg>& args,
                               bool with_problem) const;

  void check_integrity(const std::filesystem::path& path);

  mutable std::mutex mutex_;
  sqlite3* db_ = nullptr;
  bool had_jobs_table_ = false;
};

}  // namespace plateau::server
