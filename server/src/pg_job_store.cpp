// The job store in PostgreSQL (libpq): the rows, their leases and the result files, shared by
// every replica that names the same database with --store.
#include "plateau/server/job_store.hpp"

#include <libpq-fe.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <thread>
#include <utility>

namespace plateau::server {
namespace {

using nlohmann::json;

// The database's own clock in milliseconds: leases are compared on one clock, whichever
// replica writes them, so clock skew between machines cannot expire a live lease.
#define PLATEAU_PG_NOW "(extract(epoch from clock_timestamp()) * 1000)::bigint"

constexpr const char* kColumns =
    "id, state, format, created_ms, updated_ms, progress, report, error, result, seq, owner, "
    "attempts";

// Versioned migrations, applied in order at start-up under an advisory lock (two replicas
// starting together run each one once). Never edit one that shipped: add the next.
struct Migration {
  int version;
  const char* name;
  const char* sql;
};
constexpr Migration kMigrations[] = {
    {1, "jobs, results and leases", R"sql(
CREATE TABLE plateau_jobs (
  seq         BIGSERIAL PRIMARY KEY,
  id          TEXT NOT NULL UNIQUE,
  state       TEXT NOT NULL,
  problem     TEXT NOT NULL,
  format      TEXT NOT NULL,
  created_ms  BIGINT NOT NULL,
  updated_ms  BIGINT NOT NULL,
  progress    DOUBLE PRECISION NOT NULL DEFAULT 0,
  report      TEXT,
  error       TEXT,
  result      TEXT,
  owner       TEXT,
  lease_until BIGINT,
  attempts    INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX plateau_jobs_by_state ON plateau_jobs (state, seq);
CREATE TABLE plateau_results (
  id    TEXT PRIMARY KEY REFERENCES plateau_jobs (id) ON DELETE CASCADE,
  name  TEXT NOT NULL,
  bytes BYTEA NOT NULL
);
)sql"},
};
constexpr int kLatestVersion = 1;
// pg_advisory_xact_lock key of the migrations ("plateau" in ASCII, as an integer).
constexpr const char* kMigrationLock = "112108097116101097";

struct ResultDeleter {
  void operator()(PGresult* r) const { PQclear(r); }
};
using Result = std::unique_ptr<PGresult, ResultDeleter>;


std::string report_text(const json& report) {
  return report.is_null() ? std::string()
                          : report.dump(-1, ' ', false, json::error_handler_t::replace);
}

// A parameter: text, or SQL NULL for an empty optional.
using Param = std::optional<std::string>;
Param text_or_null(const std::string& s) { return s.empty() ? Param() : Param(s); }

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

class PgJobStore final : public JobStore {
 public:
  PgJobStore(const std::string& dsn, int attempts) : dsn_(dsn), shown_(redact_dsn(dsn)) {
    connect(std::max(1, attempts));
    migrate();
  }
  ~PgJobStore() override {
    if (conn_) PQfinish(conn_);
  }

  std::int64_t insert(const StoredJob& job) override {
    std::lock_guard<std::mutex> lock(mutex_);
    Result r = run("insert a job",
                   "INSERT INTO plateau_jobs (id, state, problem, format, created_ms, updated_ms, "
                   "progress, report, error, result) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, "
                   "$10) RETURNING seq",
                   {job.id, std::string(protocol::to_string(job.state)), job.problem, job.format,
                    std::to_string(job.created_ms), std::to_string(job.updated_ms),
                    std::to_string(job.progress), text_or_null(report_text(job.report)),
                    text_or_null(error_text(job.error)), text_or_null(job.result)});
    return std::stoll(PQgetvalue(r.get(), 0, 0));
  }

  void update(const StoredJob& job) override {
    std::lock_guard<std::mutex> lock(mutex_);
    run("update a job",
        "UPDATE plateau_jobs SET state = $1, updated_ms = $2, progress = $3, report = $4, "
        "error = $5, result = $6 WHERE id = $7",
        {std::string(protocol::to_string(job.state)), std::to_string(job.updated_ms),
         std::to_string(job.progress), text_or_null(report_text(job.report)),
         text_or_null(error_text(job.error)), text_or_null(job.result), job.id});
  }

  std::optional<StoredJob> find(const std::string& id) const override {
    std::lock_guard<std::mutex> lock(mutex_);
    Result r = run("read a job",
                   std::string("SELECT ") + kColumns + ", problem FROM plateau_jobs WHERE id = $1",
                   {id});
    if (PQntuples(r.get()) == 0) return std::nullopt;
    return read_row(r.get(), 0, true);
  }

  std::vector<StoredJob> list(std::optional<protocol::JobState> state, int limit,
                              int offset) const override {
    std::lock_guard<std::mutex> lock(mutex_);
    Result r = state ? run("list jobs",
                           std::string("SELECT ") + kColumns +
                               " FROM plateau_jobs WHERE state = $1 ORDER BY seq DESC LIMIT $2 "
                               "OFFSET $3",
                           {std::string(protocol::to_string(*state)), std::to_string(limit),
                            std::to_string(offset)})
                     : run("list jobs",
                           std::string("SELECT ") + kColumns +
                               " FROM plateau_jobs ORDER BY seq DESC LIMIT $1 OFFSET $2",
                           {std::to_string(limit), std::to_string(offset)});
    std::vector<StoredJob> jobs;
    for (int i = 0; i < PQntuples(r.get()); ++i) jobs.push_back(read_row(r.get(), i, false));
    return jobs;
  }

  std::map<std::string, int> count_by_state() const override {
    std::map<std::string, int> counts = zero_state_counts();
    std::lock_guard<std::mutex> lock(mutex_);
    Result r = run("count jobs", "SELECT state, COUNT(*) FROM plateau_jobs GROUP BY state", {});
    for (int i = 0; i < PQntuples(r.get()); ++i) {
      counts[PQgetvalue(r.get(), i, 0)] = std::stoi(PQgetvalue(r.get(), i, 1));
    }
    return counts;
  }

  bool remove(const std::string& id) override {
    std::lock_guard<std::mutex> lock(mutex_);
    Result r = run("delete a job", "DELETE FROM plateau_jobs WHERE id = $1", {id});
    return std::string(PQcmdTuples(r.get())) != "0";
  }

  std::set<std::string> ids() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    Result r = run("list job ids", "SELECT id FROM plateau_jobs", {});
    std::set<std::string> out;
    for (int i = 0; i < PQntuples(r.get()); ++i) out.insert(PQgetvalue(r.get(), i, 0));
    return out;
  }

  std::optional<StoredJob> claim(const std::string& owner, std::int64_t lease_ms) override {
    std::lock_guard<std::mutex> lock(mutex_);
    // One statement: the row lock of FOR UPDATE SKIP LOCKED makes two replicas claiming at
    // once take different jobs, and the update commits with it.
    Result r = run("claim a job",
                   std::string("UPDATE plateau_jobs SET state = 'running', owner = $1, "
                               "lease_until = " PLATEAU_PG_NOW " + $2, attempts = attempts + 1, "
                               "progress = 0, updated_ms = " PLATEAU_PG_NOW
                               " WHERE seq = (SELECT seq FROM plateau_jobs WHERE state = 'queued' "
                               "OR (state = 'running' AND lease_until < " PLATEAU_PG_NOW
                               ") ORDER BY seq LIMIT 1 FOR UPDATE SKIP LOCKED) RETURNING ") +
                       kColumns + ", problem",
                   {owner, std::to_string(lease_ms)});
    if (PQntuples(r.get()) == 0) return std::nullopt;
    return read_row(r.get(), 0, true);
  }

  bool renew(const std::string& id, const std::string& owner, std::int64_t lease_ms,
             double progress) override {
    std::lock_guard<std::mutex> lock(mutex_);
    Result r = run("renew a lease",
                   "UPDATE plateau_jobs SET lease_until = " PLATEAU_PG_NOW
                   " + $1, progress = $2 WHERE id = $3 AND owner = $4 AND state = 'running'",
                   {std::to_string(lease_ms), std::to_string(progress), id, owner});
    return std::string(PQcmdTuples(r.get())) == "1";
  }

  bool finish(const StoredJob& job, const std::string& owner,
              const std::string& result_bytes) override {
    std::lock_guard<std::mutex> lock(mutex_);
    run("begin a transaction", "BEGIN", {});
    const InTransaction guard(in_transaction_);
    try {
      // The result first, then the row: a reader that sees "done" finds the file.
      Result r = run("record a finished job",
                     "UPDATE plateau_jobs SET state = $1, updated_ms = $2, progress = $3, "
                     "report = $4, error = $5, result = $6, lease_until = NULL WHERE id = $7 AND "
                     "owner = $8 AND state = 'running'",
                     {std::string(protocol::to_string(job.state)), std::to_string(job.updated_ms),
                      std::to_string(job.progress), text_or_null(report_text(job.report)),
                      text_or_null(error_text(job.error)), text_or_null(job.result), job.id,
                      owner});
      if (std::string(PQcmdTuples(r.get())) != "1") {
        run("roll back", "ROLLBACK", {});
        return false;
      }
      if (!job.result.empty()) {
        run("store a result file",
            "INSERT INTO plateau_results (id, name, bytes) VALUES ($1, $2, $3) ON CONFLICT (id) "
            "DO UPDATE SET name = EXCLUDED.name, bytes = EXCLUDED.bytes",
            {job.id, job.result, result_bytes}, 2);
      }
      run("commit a finished job", "COMMIT", {});
      return true;
    } catch (const StoreError&) {
      if (conn_ && PQstatus(conn_) == CONNECTION_OK) {
        PGresult* rollback = PQexec(conn_, "ROLLBACK");
        PQclear(rollback);
      }
      throw;
    }
  }

  bool cancel(const std::string& id, std::int64_t updated_ms) override {
    std::lock_guard<std::mutex> lock(mutex_);
    Result r = run("cancel a job",
                   "UPDATE plateau_jobs SET state = 'cancelled', updated_ms = $1, lease_until = "
                   "NULL WHERE id = $2 AND state IN ('queued', 'running')",
                   {std::to_string(updated_ms), id});
    return std::string(PQcmdTuples(r.get())) == "1";
  }

  bool release(const std::string& id, const std::string& owner) override {
    std::lock_guard<std::mutex> lock(mutex_);
    Result r = run("release a lease",
                   "UPDATE plateau_jobs SET state = 'queued', owner = NULL, lease_until = NULL, "
                   "progress = 0 WHERE id = $1 AND owner = $2 AND state = 'running'",
                   {id, owner});
    return std::string(PQcmdTuples(r.get())) == "1";
  }

  int recover_unfinished() override {
    // Other replicas may be running these: their leases decide, not this start.
    return count_by_state()["queued"];
  }

  bool holds_results() const override { return true; }

  std::optional<std::string> load_result(const std::string& id) const override {
    std::lock_guard<std::mutex> lock(mutex_);
    Result r = run("read a result file", "SELECT bytes FROM plateau_results WHERE id = $1", {id},
                   -1, true);
    if (PQntuples(r.get()) == 0) return std::nullopt;
    return std::string(PQgetvalue(r.get(), 0, 0),
                       static_cast<std::size_t>(PQgetlength(r.get(), 0, 0)));
  }

  bool had_jobs_table() const override { return had_jobs_table_; }
  std::string describe() const override { return "PostgreSQL " + shown_; }

 private:
  [[noreturn]] void fail(const std::string& what, const std::string& detail) const {
    throw StoreError("job store " + shown_ + " (--store): cannot " + what + ": " + trim(detail));
  }

  void connect(int attempts) {
    std::string last;
    for (int attempt = 1; attempt <= attempts; ++attempt) {
      conn_ = PQconnectdb(dsn_.c_str());
      if (conn_ && PQstatus(conn_) == CONNECTION_OK) return;
      last = conn_ ? PQerrorMessage(conn_) : "out of memory";
      if (conn_) PQfinish(conn_);
      conn_ = nullptr;
      if (attempt < attempts) {
        spdlog::warn("job store {}: connection attempt {} of {} failed: {}; retrying", shown_,
                     attempt, attempts, trim(last));
        std::this_thread::sleep_for(std::chrono::milliseconds(std::min(1000 * attempt, 5000)));
      }
    }
    fail("connect after " + std::to_string(attempts) + " attempt(s)", last);
  }

  // Runs one statement with text parameters (parameter `binary_param` as bytes) and returns a
  // result that succeeded; throws StoreError saying what could not be done. A connection that
  // broke (the server restarted, a network cut) is reset once before the statement is sent:
  // nothing is sent twice, so nothing is recorded twice. Needs mutex_.
  Result run(const std::string& what, const std::string& sql, const std::vector<Param>& params,
             int binary_param = -1, bool binary_result = false) const {
    if (!conn_) fail(what, "no connection");
    // A server that restarted or closed an idle connection has left an EOF on the socket:
    // reading it marks the connection bad, so it is reset before anything is sent on it.
    if (PQstatus(conn_) == CONNECTION_OK && !in_transaction_) PQconsumeInput(conn_);
    if (PQstatus(conn_) != CONNECTION_OK) {
      if (in_transaction_) fail(what, PQerrorMessage(conn_));
      PQreset(conn_);
      if (PQstatus(conn_) != CONNECTION_OK) fail(what, PQerrorMessage(conn_));
      spdlog::info("job store {}: reconnected", shown_);
    }
    std::vector<const char*> values;
    std::vector<int> lengths;
    std::vector<int> formats;
    for (std::size_t i = 0; i < params.size(); ++i) {
      values.push_back(params[i] ? params[i]->data() : nullptr);
      lengths.push_back(params[i] ? static_cast<int>(params[i]->size()) : 0);
      formats.push_back(static_cast<int>(i) == binary_param ? 1 : 0);
    }
    Result r(PQexecParams(conn_, sql.c_str(), static_cast<int>(params.size()), nullptr,
                          values.data(), lengths.data(), formats.data(), binary_result ? 1 : 0));
    ExecStatusType status = r ? PQresultStatus(r.get()) : PGRES_FATAL_ERROR;
    // A read that met a connection broken mid-way is safe to send again once, on a new one.
    if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK && !in_transaction_ &&
        PQstatus(conn_) != CONNECTION_OK && sql.rfind("SELECT", 0) == 0) {
      PQreset(conn_);
      if (PQstatus(conn_) == CONNECTION_OK) {
        spdlog::info("job store {}: reconnected", shown_);
        r.reset(PQexecParams(conn_, sql.c_str(), static_cast<int>(params.size()), nullptr,
                             values.data(), lengths.data(), formats.data(),
                             binary_result ? 1 : 0));
        status = r ? PQresultStatus(r.get()) : PGRES_FATAL_ERROR;
      }
    }
    if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK) {
      fail(what, r ? PQresultErrorMessage(r.get()) : PQerrorMessage(conn_));
    }
    return r;
  }

  void migrate() {
    std::lock_guard<std::mutex> lock(mutex_);
    run("begin the migrations", "BEGIN", {});
    const InTransaction guard(in_transaction_);
    try {
      run("lock the migrations", std::string("SELECT pg_advisory_xact_lock(") + kMigrationLock + ")",
          {});
      Result exists = run("read the schema version",
                          "SELECT to_regclass('plateau_migrations') IS NOT NULL", {});
      had_jobs_table_ = std::string(PQgetvalue(exists.get(), 0, 0)) == "t";
      run("create the migrations table",
          "CREATE TABLE IF NOT EXISTS plateau_migrations (version INTEGER PRIMARY KEY, name TEXT "
          "NOT NULL, applied_at TIMESTAMPTZ NOT NULL DEFAULT now())",
          {});
      Result v = run("read the schema version",
                     "SELECT COALESCE(MAX(version), 0) FROM plateau_migrations", {});
      const int found = std::stoi(PQgetvalue(v.get(), 0, 0));
      if (found > kLatestVersion) {
        fail("use the database",
             "its schema version " + std::to_string(found) + " is newer than this server's (" +
                 std::to_string(kLatestVersion) + "): upgrade this replica");
      }
      for (const Migration& m : kMigrations) {
        if (m.version <= found) continue;
        PGresult* applied = PQexec(conn_, m.sql);  // several statements: simple protocol
        const bool ok = applied && PQresultStatus(applied) == PGRES_COMMAND_OK;
        const std::string message = applied ? PQresultErrorMessage(applied) : "";
        PQclear(applied);
        if (!ok) fail("apply migration " + std::to_string(m.version) + " (" + m.name + ")", message);
        run("record a migration", "INSERT INTO plateau_migrations (version, name) VALUES ($1, $2)",
            {std::to_string(m.version), std::string(m.name)});
        spdlog::info("job store {}: migration {} applied ({})", shown_, m.version, m.name);
      }
      run("commit the migrations", "COMMIT", {});
    } catch (const StoreError&) {
      PGresult* rollback = PQexec(conn_, "ROLLBACK");
      PQclear(rollback);
      throw;
    }
  }

  static StoredJob read_row(const PGresult* r, int row, bool with_problem) {
    const auto text = [&](int c) { return std::string(PQgetvalue(r, row, c)); };
    StoredJob job;
    job.id = text(0);
    job.state = protocol::parse_job_state(json(text(1)), "/state");
    job.format = text(2);
    job.created_ms = std::stoll(text(3));
    job.updated_ms = std::stoll(text(4));
    job.progress = std::stod(text(5));
    if (!PQgetisnull(r, row, 6)) job.report = json::parse(text(6), nullptr, false);
    if (job.report.is_discarded()) job.report = nullptr;
    job.error = parse_error_text(text(7));
    job.result = text(8);
    job.seq = std::stoll(text(9));
    job.owner = text(10);
    job.attempts = std::stoi(text(11));
    if (with_problem) job.problem = text(12);
    return job;
  }

  // Marks the statements between BEGIN and COMMIT: a broken connection there fails the whole
  // transaction (the server rolled it back), never a reset and a statement outside it.
  struct InTransaction {
    explicit InTransaction(bool& flag) : flag_(flag) { flag_ = true; }
    ~InTransaction() { flag_ = false; }
    InTransaction(const InTransaction&) = delete;
    InTransaction& operator=(const InTransaction&) = delete;
    bool& flag_;
  };

  const std::string dsn_;
  const std::string shown_;
  mutable std::mutex mutex_;
  mutable PGconn* conn_ = nullptr;
  bool in_transaction_ = false;
  bool had_jobs_table_ = false;
};

}  // namespace

std::string redact_dsn(const std::string& dsn) {
  const std::size_t scheme = dsn.find("://");
  if (scheme == std::string::npos) return dsn;
  const std::size_t at = dsn.find('@', scheme + 3);
  if (at == std::string::npos) return dsn;
  const std::size_t colon = dsn.find(':', scheme + 3);
  if (colon == std::string::npos || colon > at) return dsn;
  return dsn.substr(0, colon + 1) + "***" + dsn.substr(at);
}

std::unique_ptr<JobStore> open_job_store(const std::string& spec,
                                         const std::filesystem::path& data_dir,
                                         int connect_attempts) {
  if (spec.empty()) return std::make_unique<SqliteJobStore>(data_dir / "jobs.sqlite");
  if (spec.rfind("sqlite:", 0) == 0) return std::make_unique<SqliteJobStore>(spec.substr(7));
  if (spec.rfind("postgresql://", 0) == 0 || spec.rfind("postgres://", 0) == 0) {
    return std::make_unique<PgJobStore>(spec, connect_attempts);
  }
  throw StoreError("--store: expected postgresql://USER@HOST:PORT/DB or sqlite:PATH, got '" +
                   redact_dsn(spec) + "'");
}

}  // namespace plateau::server
