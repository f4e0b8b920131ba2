// Batch job records: what GET /api/v1/jobs/{id}
// returns, described by protocol/schema/job.schema.json.
#pragma once
#include "plateau/protocol/messages.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <optional>
#include <string>

namespace plateau::protocol {

enum class JobState { Queued, Running, Done, Failed, Cancelled };
/// "queued" | "running" | "done" | "failed" | "cancelled".
const char* to_string(JobState state);
JobState parse_job_state(const nlohmann::json& value, const std::string& pointer);

/// One batch job as the REST API reports it.
struct JobRecord {
  std::string id;      ///< non-empty, [A-Za-z0-9_-], at most 64 characters
  JobState state = JobState::Queued;
  double progress = 0.0;  ///< in [0, 1]: iterations done over max_iterations, 1 when done
  std::chrono::system_clock::time_point created;
  std::chrono::system_clock::time_point updated;
  std::string url;     ///< the job's own URL ("/api/v1/jobs/ID"); omitted when empty
  nlohmann::json report = nullptr;    ///< make_report's JSON once finished, else null
  std::optional<ErrorMessage> error;  ///< why it failed (state failed), else absent (null)
  /// The solver's latest metrics while the job runs, else absent (null).
  std::optional<engine::IterationStatus> status;
  /// With status, for a boundary process: the step being solved (0 = the first solve).
  std::optional<int> step;
};

/// The record as JSON: {"id", "state", "progress", "created", "updated", ["url"], "report",
/// "error", "status"}; times as RFC 3339 UTC with milliseconds ("2024-05-01T12:00:00.000Z");
/// status is {"iteration", "round", "energy", "area", "volume", "t", "pressure", "grad_norm",
/// "flips", "vertices", "faces", "seconds", "orientable"[, "step"]} (non-finite numbers null)
/// or null.
nlohmann::json job_record_json(const JobRecord& job);
/// The inverse (strict, ProblemError naming the pointer), for clients and tests. "status" is
/// optional, and in it "orientable" (default true) and "step"; a null metric reads back as NaN.
JobRecord parse_job_record(const nlohmann::json& doc);

/// RFC 3339 UTC with milliseconds, and its inverse (accepts any fraction and a "Z" or +hh:mm
/// offset); throws ProblemError(pointer, ...) on a malformed time.
std::string format_time(std::chrono::system_clock::time_point time);
std::chrono::system_clock::time_point parse_time(const nlohmann::json& value,
                                                 const std::string& pointer);

}  // namespace plateau::protocol
