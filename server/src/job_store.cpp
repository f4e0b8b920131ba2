#include "plateau/server/job_store.hpp"

#include <sqlite3.h>

#include <array>
#include <chrono>
#include <utility>

namespace plateau::server {
namespace {

using nlohmann::json;

// 1: the jobs table; 2: owner, lease_until and attempts (claims under a lease).
constexpr int kSchemaVersion = 2;

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS jobs (
  seq        INTEGER PRIMARY KEY AUTOINCREMENT,
  id         TEXT NOT NULL UNIQUE,
  state      TEXT NOT NULL,
  problem    TEXT NOT NULL,
  format     TEXT NOT NULL,
  created_ms INTEGER NOT NULL,
  updated_ms INTEGER NOT NULL,
  progress   REAL NOT NULL DEFAULT 0,
  report     TEXT,
  error      TEXT,
  result     TEXT,
  owner      TEXT,
  lease_until INTEGER,
  attempts   INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS jobs_by_state ON jobs(state, seq);
)sql";

constexpr const char* kColumns =
    "id, state, format, created_ms, updated_ms, progress, report, error, result, seq, owner, "
    "attempts";

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

[[noreturn]] void fail(sqlite3* db, const std::string& what) {
  throw StoreError("job database: " + what + ": " + (db ? sqlite3_errmsg(db) : "out of memory"));
}

// A prepared statement that is finalised on every path out of a query.
class Statement {
 public:
  Statement(sqlite3* db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK) fail(db, "prepare");
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  void bind(int index, const std::string& text) {
    if (sqlite3_bind_text(stmt_, index, text.data(), static_cast<int>(text.size()),
                          SQLITE_TRANSIENT) != SQLITE_OK)
      fail(db_, "bind");
  }
  void bind(int index, std::int64_t value) {
    if (sqlite3_bind_int64(stmt_, index, value) != SQLITE_OK) fail(db_, "bind");
  }
  void bind(int index, double value) {
    if (sqlite3_bind_double(stmt_, index, value) != SQLITE_OK) fail(db_, "bind");
  }
  void bind_null(int index) {
    if (sqlite3_bind_null(stmt_, index) != SQLITE_OK) fail(db_, "bind");
  }
  void bind_optional(int index, const std::string& text) {
    text.empty() ? bind_null(index) : bind(index, text);
  }
  // True while there is a row; throws on an error.
  bool step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    fail(db_, "step");
  }
  std::string text(int column) const {
    const unsigned char* p = sqlite3_column_text(stmt_, column);
    return p ? std::string(reinterpret_cast<const char*>(p),
                           static_cast<std::size_t>(sqlite3_column_bytes(stmt_, column)))
             : std::string();
  }
  std::int64_t integer(int column) const { return sqlite3_column_int64(stmt_, column); }
  double real(int column) const { return sqlite3_column_double(stmt_, column); }
  bool is_null(int column) const { return sqlite3_column_type(stmt_, column) == SQLITE_NULL; }

 private:
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
};

void exec(sqlite3* db, const char* sql) {
  char* message = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &message) != SQLITE_OK) {
    const std::string text = message ? message : "unknown error";
    sqlite3_free(message);
    throw StoreError(std::string("job database: ") + text);
  }
}


protocol::JobState state_from_name(const std::string& name) {
  return protocol::parse_job_state(json(name), "/state");
}

// Reads the kColumns of the current row (and the problem as a 13th column when asked).
StoredJob read_row(const Statement& s, bool with_problem) {
  StoredJob job;
  job.id = s.text(0);
  job.state = state_from_name(s.text(1));
  job.format = s.text(2);
  job.created_ms = s.integer(3);
  job.updated_ms = s.integer(4);
  job.progress = s.real(5);
  if (!s.is_null(6)) job.report = json::parse(s.text(6), nullptr, false);
  if (job.report.is_discarded()) job.report = nullptr;
  job.error = parse_error_text(s.text(7));
  job.result = s.text(8);
  job.seq = s.integer(9);
  job.owner = s.text(10);
  job.attempts = static_cast<int>(s.integer(11));
  if (with_problem) job.problem = s.text(12);
  return job;
}

}  // namespace

std::map<std::string, int> zero_state_counts() {
  std::map<std::string, int> counts;
  for (protocol::JobState s :
       {protocol::JobState::Queued, protocol::JobState::Running, protocol::JobState::Done,
        protocol::JobState::Failed, protocol::JobState::Cancelled}) {
    counts[protocol::to_string(s)] = 0;
  }
  return counts;
}

std::string error_text(const std::optional<protocol::ErrorMessage>& error) {
  if (!error) return {};
  return json{{"code", error->code}, {"message", error->message}, {"pointer", error->pointer}}
      .dump(-1, ' ', false, json::error_handler_t::replace);
}

std::optional<protocol::ErrorMessage> parse_error_text(const std::string& text) {
  if (text.empty()) return std::nullopt;
  const json doc = json::parse(text, nullptr, false);
  if (!doc.is_object()) return protocol::ErrorMessage{protocol::kErrorInternal, text, ""};
  return protocol::ErrorMessage{doc.value("code", std::string(protocol::kErrorInternal)),
                                doc.value("message", std::string()),
                                doc.value("pointer", std::string())};
}

SqliteJobStore::SqliteJobStore(const std::filesystem::path& path) : path_(path) {
  // FULLMUTEX keeps SQLite itself thread-safe too, though every call here holds mutex_.
  const int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX;
  if (sqlite3_open_v2(path.string().c_str(), &db_, flags, nullptr) != SQLITE_OK) {
    const std::string message = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw StoreError("job database " + path.string() + ": " + message);
  }
  try {
    sqlite3_busy_timeout(db_, 5000);
    check_integrity(path);
    {
      Statement tables(db_, "SELECT COUNT(*) FROM sqlite_master WHERE type = 'table' AND name = 'jobs'");
      had_jobs_table_ = tables.step() && tables.integer(0) > 0;
    }
    // WAL: readers (GET) never wait for a worker's write; NORMAL sync is durable across a
    // process crash, which is what a restart needs.
    exec(db_, "PRAGMA journal_mode=WAL; PRAGMA synchronous=NORMAL;");
    std::int64_t found = 0;
    {
      Statement version(db_, "PRAGMA user_version");
      found = version.step() ? version.integer(0) : 0;
    }
    if (found > kSchemaVersion) {
      throw StoreError("job database " + path.string() + ": schema version " +
                       std::to_string(found) + " is newer than this server (" +
                       std::to_string(kSchemaVersion) + ")");
    }
    // Versioned migrations: a version-1 file gets the lease columns; a new file the whole table.
    if (had_jobs_table_ && found < 2) {
      exec(db_,
           "BEGIN; ALTER TABLE jobs ADD COLUMN owner TEXT; "
           "ALTER TABLE jobs ADD COLUMN lease_until INTEGER; "
           "ALTER TABLE jobs ADD COLUMN attempts INTEGER NOT NULL DEFAULT 0; COMMIT;");
    }
    exec(db_, kSchema);
    exec(db_, ("PRAGMA user_version = " + std::to_string(kSchemaVersion)).c_str());
  } catch (...) {
    sqlite3_close(db_);
    db_ = nullptr;
    throw;
  }
}

SqliteJobStore::~SqliteJobStore() { sqlite3_close(db_); }

void SqliteJobStore::check_integrity(const std::filesystem::path& path) {
  // quick_check reads every page (O(N), without integrity_check's index cross-checks): a torn or
  // overwritten page, a truncated file or a file that is not a database at all is found here,
  // before any new job is written into it.
  std::string found;
  int rc = SQLITE_OK;
  {
    sqlite3_stmt* stmt = nullptr;
    rc = sqlite3_prepare_v2(db_, "PRAGMA quick_check(20)", -1, &stmt, nullptr);
    while (rc == SQLITE_OK || rc == SQLITE_ROW) {
      rc = stmt ? sqlite3_step(stmt) : SQLITE_ERROR;
      if (rc != SQLITE_ROW) break;
      const unsigned char* text = sqlite3_column_text(stmt, 0);
      const std::string line = text ? reinterpret_cast<const char*>(text) : "";
      if (line == "ok") continue;
      if (!found.empty()) found += "; ";
      found += line;
    }
    if (rc != SQLITE_DONE && found.empty()) found = sqlite3_errmsg(db_);
    sqlite3_finalize(stmt);
  }
  if (found.empty()) return;
  if (found.size() > 600) found = found.substr(0, 600) + "...";
  throw StoreError("job database " + path.string() +
                   " is damaged and was not opened (SQLite integrity check: " + found +
                   "). Move it aside to start with an empty history, or restore a backup; the "
                   "result files stay in the results directory");
}

std::set<std::string> SqliteJobStore::ids() const {
  std::lock_guard<std::mutex> lock(mutex_);
  Statement s(db_, "SELECT id FROM jobs");
  std::set<std::string> out;
  while (s.step()) out.insert(s.text(0));
  return out;
}

std::int64_t SqliteJobStore::insert(const StoredJob& job) {
  std::lock_guard<std::mutex> lock(mutex_);
  Statement s(db_,
              "INSERT INTO jobs (id, state, problem, format, created_ms, updated_ms, progress, "
              "report, error, result) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)");
  s.bind(1, job.id);
  s.bind(2, std::string(protocol::to_string(job.state)));
  s.bind(3, job.problem);
  s.bind(4, job.format);
  s.bind(5, job.created_ms);
  s.bind(6, job.updated_ms);
  s.bind(7, job.progress);
  s.bind_optional(8, job.report.is_null() ? std::string() : job.report.dump(-1, ' ', false, json::error_handler_t::replace));
  s.bind_optional(9, error_text(job.error));
  s.bind_optional(10, job.result);
  s.step();
  return sqlite3_last_insert_rowid(db_);
}

void SqliteJobStore::update(const StoredJob& job) {
  std::lock_guard<std::mutex> lock(mutex_);
  Statement s(db_,
              "UPDATE jobs SET state = ?, updated_ms = ?, progress = ?, report = ?, error = ?, "
              "result = ? WHERE id = ?");
  s.bind(1, std::string(protocol::to_string(job.state)));
  s.bind(2, job.updated_ms);
  s.bind(3, job.progress);
  s.bind_optional(4, job.report.is_null() ? std::string() : job.report.dump(-1, ' ', false, json::error_handler_t::replace));
  s.bind_optional(5, error_text(job.error));
  s.bind_optional(6, job.result);
  s.bind(7, job.id);
  s.step();
}

std::vector<StoredJob> SqliteJobStore::query(const char* sql, const std::vector<Arg>& args,
                                       bool with_problem) const {
  std::lock_guard<std::mutex> lock(mutex_);
  Statement s(db_, sql);
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::visit([&](const auto& v) { s.bind(static_cast<int>(i + 1), v); }, args[i]);
  }
  std::vector<StoredJob> jobs;
  while (s.step()) jobs.push_back(read_row(s, with_problem));
  return jobs;
}

int SqliteJobStore::execute(const char* sql, const std::vector<Arg>& args) {
  std::lock_guard<std::mutex> lock(mutex_);
  Statement s(db_, sql);
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::visit([&](const auto& v) { s.bind(static_cast<int>(i + 1), v); }, args[i]);
  }
  s.step();
  return sqlite3_changes(db_);
}

std::optional<StoredJob> SqliteJobStore::claim(const std::string& owner, std::int64_t lease_ms) {
  const std::int64_t now = now_ms();
  std::string id;
  {
    // One connection under mutex_: the select and the update cannot interleave with another
    // claim of this process, and no other process opens the file.
    std::lock_guard<std::mutex> lock(mutex_);
    Statement pick(db_,
                   "SELECT id FROM jobs WHERE state = 'queued' OR (state = 'running' AND "
                   "lease_until < ?) ORDER BY seq LIMIT 1");
    pick.bind(1, now);
    if (!pick.step()) return std::nullopt;
    id = pick.text(0);
    Statement take(db_,
                   "UPDATE jobs SET state = 'running', owner = ?, lease_until = ?, attempts = "
                   "attempts + 1, progress = 0, updated_ms = ? WHERE id = ?");
    take.bind(1, owner);
    take.bind(2, now + lease_ms);
    take.bind(3, now);
    take.bind(4, id);
    take.step();
  }
  return find(id);
}

bool SqliteJobStore::renew(const std::string& id, const std::string& owner,
                           std::int64_t lease_ms, double progress) {
  return execute("UPDATE jobs SET lease_until = ?, progress = ? WHERE id = ? AND owner = ? AND "
                 "state = 'running'",
                 {now_ms() + lease_ms, progress, id, owner}) > 0;
}

bool SqliteJobStore::finish(const StoredJob& job, const std::string& owner, const std::string&) {
  return execute("UPDATE jobs SET state = ?, updated_ms = ?, progress = ?, report = ?, error = ?, "
                 "result = ?, lease_until = NULL WHERE id = ? AND owner = ? AND state = 'running'",
                 {std::string(protocol::to_string(job.state)), job.updated_ms, job.progress,
                  job.report.is_null()
                      ? std::string()
                      : job.report.dump(-1, ' ', false, json::error_handler_t::replace),
                  error_text(job.error), job.result, job.id, owner}) > 0;
}

bool SqliteJobStore::cancel(const std::string& id, std::int64_t updated_ms) {
  return execute("UPDATE jobs SET state = 'cancelled', updated_ms = ?, lease_until = NULL WHERE "
                 "id = ? AND state IN ('queued', 'running')",
                 {updated_ms, id}) > 0;
}

bool SqliteJobStore::release(const std::string& id, const std::string& owner) {
  return execute("UPDATE jobs SET state = 'queued', owner = NULL, lease_until = NULL, "
                 "progress = 0 WHERE id = ? AND owner = ? AND state = 'running'",
                 {id, owner}) > 0;
}

int SqliteJobStore::recover_unfinished() {
  execute("UPDATE jobs SET state = 'queued', owner = NULL, lease_until = NULL, progress = 0 "
          "WHERE state = 'running'",
          {});
  return count_by_state()["queued"];
}

std::optional<StoredJob> SqliteJobStore::find(const std::string& id) const {
  const std::string sql = std::string("SELECT ") + kColumns + ", problem FROM jobs WHERE id = ?";
  std::vector<StoredJob> rows = query(sql.c_str(), {id}, true);
  if (rows.empty()) return std::nullopt;
  return std::move(rows.front());
}

std::vector<StoredJob> SqliteJobStore::list(std::optional<protocol::JobState> state, int limit,
                                      int offset) const {
  if (state) {
    const std::string sql = std::string("SELECT ") + kColumns +
                            " FROM jobs WHERE state = ? ORDER BY seq DESC LIMIT ? OFFSET ?";
    return query(sql.c_str(),
                 {std::string(protocol::to_string(*state)), std::int64_t{limit},
                  std::int64_t{offset}},
                 false);
  }
  const std::string sql =
      std::string("SELECT ") + kColumns + " FROM jobs ORDER BY seq DESC LIMIT ? OFFSET ?";
  return query(sql.c_str(), {std::int64_t{limit}, std::int64_t{offset}}, false);
}

std::map<std::string, int> SqliteJobStore::count_by_state() const {
  std::map<std::string, int> counts = zero_state_counts();
  std::lock_guard<std::mutex> lock(mutex_);
  Statement s(db_, "SELECT state, COUNT(*) FROM jobs GROUP BY state");
  while (s.step()) counts[s.text(0)] = static_cast<int>(s.integer(1));
  return counts;
}

bool SqliteJobStore::remove(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  Statement s(db_, "DELETE FROM jobs WHERE id = ?");
  s.bind(1, id);
  s.step();
  return sqlite3_changes(db_) > 0;
}

}  // namespace plateau::server
