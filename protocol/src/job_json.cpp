// Batch job records: the JSON of GET /api/v1/jobs/{id} and its strict inverse.
#include "plateau/protocol/job_json.hpp"

#include "json_read.hpp"

#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <limits>

namespace plateau::protocol {
namespace {

using json = nlohmann::json;
using detail::check_fields;
using detail::fail;
using detail::read_enum;
using detail::read_finite;
using detail::read_int;
using detail::read_number_or_null;
using detail::read_name;
using detail::read_string;
using detail::require_member;
using detail::require_object;

constexpr std::size_t kMaxJobIdLength = 64;

json number(double x) {
  return std::isfinite(x) ? json(x) : json(nullptr);
}

bool valid_job_id(const std::string& id) {
  if (id.empty() || id.size() > kMaxJobIdLength) return false;
  for (char c : id) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') return false;
  }
  return true;
}

// Days since 1970-01-01 of a proleptic Gregorian date (Howard Hinnant's days_from_civil), so
// that parsing does not depend on the process's time zone or on timegm.
std::int64_t days_from_civil(std::int64_t y, unsigned m, unsigned d) {
  y -= m <= 2 ? 1 : 0;
  const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
  const unsigned yoe = static_cast<unsigned>(y - era * 400);
  const unsigned doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + static_cast<std::int64_t>(doe) - 719468;
}

bool leap(int y) { return (y % 4 == 0 && y % 100 != 0) || y % 400 == 0; }

// Reads `n` decimal digits at s[*pos]; false if any is missing.
bool digits(const std::string& s, std::size_t* pos, int n, int* out) {
  int v = 0;
  for (int k = 0; k < n; ++k) {
    if (*pos >= s.size() || !std::isdigit(static_cast<unsigned char>(s[*pos]))) return false;
    v = v * 10 + (s[(*pos)++] - '0');
  }
  *out = v;
  return true;
}

bool expect(const std::string& s, std::size_t* pos, char c) {
  if (*pos >= s.size() || s[*pos] != c) return false;
  ++*pos;
  return true;
}

}  // namespace

const char* to_string(JobState state) {
  switch (state) {
    case JobState::Queued: return "queued";
    case JobState::Running: return "running";
    case JobState::Done: return "done";
    case JobState::Failed: return "failed";
    case JobState::Cancelled: return "cancelled";
  }
  return "queued";
}

JobState parse_job_state(const json& value, const std::string& pointer) {
  static constexpr std::array<JobState, 5> kStates = {
      JobState::Queued, JobState::Running, JobState::Done, JobState::Failed,
      JobState::Cancelled};
  return kStates[read_enum(value, pointer, {"queued", "running", "done", "failed", "cancelled"})];
}

std::string format_time(std::chrono::system_clock::time_point time) {
  using namespace std::chrono;
  const std::int64_t ms = duration_cast<milliseconds>(time.time_since_epoch()).count();
  // Floor division keeps times before 1970 on the right second.
  std::int64_t secs = ms / 1000;
  std::int64_t frac = ms % 1000;
  if (frac < 0) {
    frac += 1000;
    secs -= 1;
  }
  const std::time_t t = static_cast<std::time_t>(secs);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<int>(frac));
  return buf;
}

std::chrono::system_clock::time_point parse_time(const json& value, const std::string& pointer) {
  static const char* const kExpected =
      "expected an RFC 3339 time such as \"2024-05-01T12:00:00.000Z\"";
  if (!value.is_string()) fail(pointer, kExpected);
  const std::string& s = value.get_ref<const std::string&>();
  std::size_t pos = 0;
  int year = 0, month = 0, day = 0, hour = 0, minute = 0, second = 0;
  const bool fields = digits(s, &pos, 4, &year) && expect(s, &pos, '-') &&
                      digits(s, &pos, 2, &month) && expect(s, &pos, '-') &&
                      digits(s, &pos, 2, &day) && pos < s.size() &&
                      (s[pos] == 'T' || s[pos] == 't') && (++pos, true) &&
                      digits(s, &pos, 2, &hour) && expect(s, &pos, ':') &&
                      digits(s, &pos, 2, &minute) && expect(s, &pos, ':') &&
                      digits(s, &pos, 2, &second);
  if (!fields) fail(pointer, kExpected);
  static constexpr int kDays[] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  if (month < 1 || month > 12 || day < 1 ||
      day > kDays[month - 1] + (month == 2 && leap(year) ? 1 : 0) || hour > 23 || minute > 59 ||
      second > 60) {
    fail(pointer, kExpected);
  }
  // Fractions beyond milliseconds are dropped: records carry milliseconds.
  long long nanos = 0;
  if (pos < s.size() && s[pos] == '.') {
    ++pos;
    int count = 0;
    long long scale = 100000000;
    while (pos < s.size() && std::isdigit(static_cast<unsigned char>(s[pos]))) {
      nanos += (s[pos++] - '0') * scale;
      scale /= 10;
      ++count;
    }
    if (count == 0) fail(pointer, kExpected);
  }
  int offset_minutes = 0;
  if (pos < s.size() && (s[pos] == 'Z' || s[pos] == 'z')) {
    ++pos;
  } else if (pos < s.size() && (s[pos] == '+' || s[pos] == '-')) {
    const int sign = s[pos++] == '+' ? 1 : -1;
    int oh = 0, om = 0;
    if (!digits(s, &pos, 2, &oh) || !expect(s, &pos, ':') || !digits(s, &pos, 2, &om) ||
        oh > 23 || om > 59) {
      fail(pointer, kExpected);
    }
    offset_minutes = sign * (oh * 60 + om);
  } else {
    fail(pointer, kExpected);
  }
  if (pos != s.size()) fail(pointer, kExpected);
  // A leap second (:60) folds into the next second, as POSIX time does.
  const std::int64_t secs = days_from_civil(year, static_cast<unsigned>(month),
                                            static_cast<unsigned>(day)) * 86400 +
                            hour * 3600 + minute * 60 + second - offset_minutes * 60;
  using namespace std::chrono;
  return system_clock::time_point(
      duration_cast<system_clock::duration>(seconds(secs) + milliseconds(nanos / 1000000)));
}

json job_record_json(const JobRecord& job) {
  json doc = {{"id", job.id},
              {"state", to_string(job.state)},
              {"progress", std::isfinite(job.progress) ? job.progress : 0.0},
              {"created", format_time(job.created)},
              {"updated", format_time(job.updated)}};
  if (!job.url.empty()) doc["url"] = job.url;
  doc["report"] = job.report.is_object() ? job.report : json(nullptr);
  if (job.error) {
    doc["error"] = {{"code", job.error->code},
                    {"message", job.error->message},
                    {"pointer", job.error->pointer}};
  } else {
    doc["error"] = nullptr;
  }
  if (job.status) {
    const engine::IterationStatus& st = *job.status;
    doc["status"] = {{"iteration", st.iteration}, {"round", st.round},
                     {"energy", number(st.energy)}, {"area", number(st.area)},
                     {"volume", number(st.volume)}, {"t", number(st.t)},
                     {"pressure", number(st.pressure)}, {"grad_norm", number(st.grad_norm)},
                     {"flips", st.flips}, {"vertices", st.vertices},
                     {"faces", st.faces}, {"seconds", number(st.seconds)},
                     {"orientable", st.orientable}};
    if (job.step) doc["status"]["step"] = *job.step;
  } else {
    doc["status"] = nullptr;
  }
  return doc;
}

JobRecord parse_job_record(const json& doc) {
  if (!doc.is_object()) fail("", "expected a JSON object");
  check_fields(doc, "", {"id", "state", "progress", "created", "updated", "url", "report",
                         "error", "status"});
  JobRecord job;
  job.id = read_string(require_member(doc, "", "id", "a job id"), "/id");
  if (!valid_job_id(job.id)) fail("/id", "expected 1 to 64 characters from [A-Za-z0-9_-]");
  job.state = parse_job_state(require_member(doc, "", "state", "a job state"), "/state");
  job.progress = read_finite(require_member(doc, "", "progress", "a number"), "/progress");
  if (job.progress < 0.0 || job.progress > 1.0) fail("/progress", "expected a number in [0, 1]");
  job.created = parse_time(require_member(doc, "", "created", "a time"), "/created");
  job.updated = parse_time(require_member(doc, "", "updated", "a time"), "/updated");
  if (doc.contains("url")) job.url = read_string(doc["url"], "/url");
  const json& report = require_member(doc, "", "report", "a report object or null");
  if (!report.is_null()) job.report = require_object(report, "/report");
  const json& error = require_member(doc, "", "error", "an error object or null");
  if (!error.is_null()) {
    require_object(error, "/error");
    check_fields(error, "/error", {"code", "message", "pointer"});
    ErrorMessage e;
    e.code = read_name(require_member(error, "/error", "code", "an error code"), "/error/code");
    e.message =
        read_string(require_member(error, "/error", "message", "a string"), "/error/message");
    e.pointer =
        read_string(require_member(error, "/error", "pointer", "a string"), "/error/pointer");
    job.error = e;
  }
  if (doc.contains("status") && !doc["status"].is_null()) {
    const json& st = require_object(doc["status"], "/status");
    check_fields(st, "/status",
                 {"iteration", "round", "energy", "area", "volume", "t", "pressure", "grad_norm",
                  "flips", "vertices", "faces", "seconds", "orientable", "step"});
    const auto count = [&st](const char* name) {
      return read_int(require_member(st, "/status", name, "a non-negative integer"),
                      std::string("/status/") + name, 0, std::numeric_limits<int>::max());
    };
    const auto metric = [&st](const char* name) {
      return read_number_or_null(require_member(st, "/status", name, "a number or null"),
                                 std::string("/status/") + name);
    };
    engine::IterationStatus s;
    s.iteration = count("iteration");
    s.round = count("round");
    s.energy = metric("energy");
    s.area = metric("area");
    s.volume = metric("volume");
    s.t = metric("t");
    s.pressure = metric("pressure");
    s.grad_norm = metric("grad_norm");
    s.flips = count("flips");
    s.vertices = count("vertices");
    s.faces = count("faces");
    s.seconds = metric("seconds");
    if (st.contains("orientable")) s.orientable = detail::read_bool(st["orientable"], "/status/orientable");
    if (st.contains("step")) job.step = count("step");
    job.status = s;
  }
  if (job.state == JobState::Done && !job.report.is_object()) {
    fail("/report", "expected a report object for a job that is done");
  }
  if (job.state == JobState::Failed && !job.error) {
    fail("/error", "expected an error object for a job that failed");
  }
  return job;
}

}  // namespace plateau::protocol
