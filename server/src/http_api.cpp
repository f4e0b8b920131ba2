#include "plateau/server/http_api.hpp"

#include "embedded_schemas.hpp"
#include "plateau/protocol/job_json.hpp"
#include "plateau/protocol/problem_json.hpp"
#include "plateau/server/api_error.hpp"
#include "plateau/server/cli.hpp"

#include <spdlog/spdlog.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

namespace plateau::server {
namespace {

using nlohmann::json;
using protocol::ExportFormat;

constexpr const char* kJobsPath = "/api/v1/jobs";
constexpr const char* kSchemasPath = "/api/v1/schemas/";

HttpResponse json_response(int status, const json& body) {
  HttpResponse r;
  r.status = status;
  r.body = dump_json(body);
  return r;
}

HttpResponse method_not_allowed(const char* allow) {
  HttpResponse r = error_response(
      405, {"method_not_allowed", std::string("this resource allows ") + allow, ""});
  r.headers.emplace_back("Allow", allow);
  return r;
}

std::optional<std::string> query_value(const HttpRequest& request, const std::string& name) {
  const auto it = request.query.find(name);
  if (it == request.query.end()) return std::nullopt;
  return it->second;
}

int query_int(const HttpRequest& request, const std::string& name, int fallback, int lo,
              int hi) {
  const std::optional<std::string> text = query_value(request, name);
  if (!text) return fallback;
  int value = 0;
  const char* end = text->data() + text->size();
  const auto [ptr, ec] = std::from_chars(text->data(), end, value);
  if (text->empty() || ec != std::errc() || ptr != end || value < lo || value > hi) {
    throw ApiError(400, protocol::kErrorInvalidInput,
                   "query parameter " + name + ": expected an integer in [" + std::to_string(lo) +
                       ", " + std::to_string(hi) + "], got '" + *text + "'");
  }
  return value;
}

ExportFormat parse_format_text(const std::string& text, const std::string& where) {
  try {
    return protocol::parse_export_format(json(text), "");
  } catch (const protocol::ProblemError& e) {
    throw ApiError(400, protocol::kErrorInvalidInput, where + ": " + e.message(), "");
  }
}

const char* content_type_of(ExportFormat format) {
  switch (format) {
    case ExportFormat::Glb: return "model/gltf-binary";
    case ExportFormat::Obj: return "model/obj";
    case ExportFormat::Stl: return "model/stl";
    case ExportFormat::Off:
    case ExportFormat::Ply: return "application/octet-stream";
  }
  return "application/octet-stream";
}

std::string read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path.string());
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

std::chrono::system_clock::time_point from_ms(std::int64_t ms) {
  return std::chrono::system_clock::time_point(std::chrono::milliseconds(ms));
}

std::string html_escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

}  // namespace

HttpResponse error_response(int status, const protocol::ErrorMessage& error) {
  return json_response(status,
                       {{"code", error.code}, {"message", error.message}, {"pointer", error.pointer}});
}

json job_json(const JobView& view) {
  const StoredJob& job = view.job;
  protocol::JobRecord record;
  record.id = job.id;
  record.state = job.state;
  record.progress = job.progress;
  record.created = from_ms(job.created_ms);
  record.updated = from_ms(job.updated_ms);
  record.url = std::string(kJobsPath) + "/" + job.id;
  record.report = job.report;
  record.error = job.error;
  record.status = view.live;
  record.step = view.live_step;
  return protocol::job_record_json(record);
}

Api::Api(const ServerConfig& config, JobManager& jobs, SessionRegistry& sessions,
         Metrics& metrics)
    : config_(config), jobs_(jobs), sessions_(sessions), metrics_(metrics) {}

HttpResponse Api::handle(const HttpRequest& request) const {
  metrics_.http_requests.fetch_add(1, std::memory_order_relaxed);
  try {
    return route(request);
  } catch (const ApiError& e) {
    return error_response(e.status(), e.error());
  } catch (const engine::InvalidInput& e) {
    return error_response(400, protocol::make_error(e));
  } catch (const StoreError& e) {
    spdlog::error("http {} {}: {}", request.method, request.path, e.what());
    return error_response(
        503, {protocol::kErrorStorage, std::string("the job database is unavailable: ") + e.what(),
              ""});
  } catch (const std::exception& e) {
    spdlog::error("http {} {}: {}", request.method, request.path, e.what());
    return error_response(500, {protocol::kErrorInternal, e.what(), ""});
  }
}

HttpResponse Api::route(const HttpRequest& request) const {
  const std::string& path = request.path;
  const std::string& method = request.method;
  const bool get = method == "GET" || method == "HEAD";
  if (path == "/" || path == "/index.html") return get ? index(request) : method_not_allowed("GET");
  if (path == "/healthz") return get ? healthz() : method_not_allowed("GET");
  if (path == "/metrics") return get ? metrics() : method_not_allowed("GET");
  if (path == "/api/v1/config") return get ? config(request) : method_not_allowed("GET");
  if (path == "/api/v1/openapi.json") {
    return get ? json_response(200, openapi_document(version())) : method_not_allowed("GET");
  }
  if (path.rfind(kSchemasPath, 0) == 0) {
    if (!get) return method_not_allowed("GET");
    const std::string name = path.substr(std::string(kSchemasPath).size());
    for (const auto& [file, text] : embedded_schemas()) {
      if (file == name) {
        HttpResponse r;
        r.content_type = "application/schema+json";
        r.body = text;
        return r;
      }
    }
    throw ApiError(404, protocol::kErrorNotFound, "no schema '" + name + "'");
  }
  if (path == kJobsPath) {
    if (method == "POST") return submit_job(request);
    return get ? list_jobs(request) : method_not_allowed("GET, POST");
  }
  const std::string prefix = std::string(kJobsPath) + "/";
  if (path.rfind(prefix, 0) == 0) {
    std::string rest = path.substr(prefix.size());
    const std::size_t slash = rest.find('/');
    const std::string id = rest.substr(0, slash);
    const std::string tail = slash == std::string::npos ? "" : rest.substr(slash);
    if (!id.empty() && tail.empty()) {
      if (get) return get_job(id);
      if (method == "DELETE") return delete_job(request, id);
      return method_not_allowed("GET, DELETE");
    }
    if (!id.empty() && tail == "/result") {
      return get ? job_result(request, id) : method_not_allowed("GET");
    }
  }
  throw ApiError(404, protocol::kErrorNotFound, "no such resource: " + path);
}

std::string Api::ws_direct_url(const HttpRequest& request) const {
  // The host the browser used (Host header) reaches the WebSocket port too; the bind address
  // may be 0.0.0.0, which no browser can connect to.
  std::string host = config_.host == "0.0.0.0" || config_.host == "::" ? "localhost" : config_.host;
  const auto it = request.headers.find("host");
  if (it != request.headers.end() && !it->second.empty()) {
    const std::string& h = it->second;
    if (h[0] == '[') {
      host = h.substr(0, h.find(']') + 1);
    } else {
      host = h.substr(0, h.find(':'));
    }
  } else if (host.find(':') != std::string::npos) {
    host = "[" + host + "]";
  }
  return "ws://" + host + ":" + std::to_string(endpoints_.ws_port) + "/";
}

std::string Api::ws_url(const HttpRequest& request) const {
  if (!config_.public_url.empty()) {
    // The proxy's URL: https pages get wss, and a path prefix (a sub-directory) is kept.
    std::string base = config_.public_url;
    const std::size_t scheme_end = base.find("://");
    const std::string scheme = base.substr(0, scheme_end);
    std::string rest = base.substr(scheme_end + 3);
    while (!rest.empty() && rest.back() == '/') rest.pop_back();
    return (scheme == "https" ? "wss://" : "ws://") + rest + kWsPath;
  }
  // The page's own origin: the HTTP port tunnels /ws to the WebSocket listener.
  const auto it = request.headers.find("host");
  if (it != request.headers.end() && !it->second.empty()) return "ws://" + it->second + kWsPath;
  std::string host = config_.host == "0.0.0.0" || config_.host == "::" ? "localhost" : config_.host;
  if (host.find(':') != std::string::npos) host = "[" + host + "]";
  return "ws://" + host + ":" + std::to_string(endpoints_.http_port) + kWsPath;
}

HttpResponse Api::index(const HttpRequest& request) const {
  struct Row {
    const char* method;
    const char* path;
    const char* what;
  };
  static const Row kRows[] = {
      {"GET", "/healthz", "liveness: {\"status\": \"ok\"}"},
      {"GET", "/api/v1/config", "WebSocket URL, limits and version"},
      {"GET", "/api/v1/openapi.json", "OpenAPI 3.1 description of this API"},
      {"GET", "/metrics", "Prometheus metrics"},
      {"POST", "/api/v1/jobs", "submit a problem (JSON body) as a batch job: 202 {id, url}"},
      {"GET", "/api/v1/jobs", "list jobs, newest first (?state=&limit=&offset=)"},
      {"GET", "/api/v1/jobs/{id}", "a job's state, progress and report"},
      {"GET", "/api/v1/jobs/{id}/result", "the mesh (?format=glb|obj|off|ply|stl)"},
      {"DELETE", "/api/v1/jobs/{id}", "cancel a job (?purge=true removes a finished one)"},
      {"GET", "/api/v1/schemas/{name}", "the protocol's JSON Schemas"},
  };
  std::ostringstream html;
  html << "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
          "<title>Plateau " << version() << "</title>\n"
          "<style>body{font:15px/1.45 system-ui,sans-serif;max-width:56rem;margin:2rem auto;"
          "padding:0 1rem}code{font-size:90%}td{padding:.2rem .8rem .2rem 0;vertical-align:top}"
          "</style>\n</head>\n<body>\n<h1>Plateau " << version() << "</h1>\n"
          "<p>CVT-CMC form finding: minimal and constant-mean-curvature surfaces. The web client "
          "is not installed on this server; the API below is.</p>\n<h2>REST</h2>\n<table>\n";
  for (const Row& row : kRows) {
    const std::string path = row.path;
    html << "<tr><td><code>" << row.method << "</code></td><td><code>";
    if (std::string(row.method) == "GET" && path.find('{') == std::string::npos) {
      html << "<a href=\"" << path << "\">" << path << "</a>";
    } else {
      html << html_escape(path);
    }
    html << "</code></td><td>" << html_escape(row.what) << "</td></tr>\n";
  }
  html << "</table>\n<h2>Live sessions</h2>\n<p>WebSocket at <code>" << html_escape(ws_url(request))
       << "</code>: send <code>{\"protocol\": 1, \"type\": \"start\", \"problem\": {...}}</code>, "
          "receive status messages and binary .glb frames (Draco), then done. Messages: start, "
          "set_control, set_boundaries, set_vertices, pause, resume, step, stop, export "
          "(<a href=\"" << kSchemasPath << "client_message.schema.json\">schema</a>).</p>\n"
          "<p>Example: <code>curl -d @examples/catenoid.json http://HOST:PORT/api/v1/jobs</code>"
          "</p>\n</body>\n</html>\n";
  HttpResponse r;
  r.content_type = "text/html; charset=utf-8";
  r.body = html.str();
  return r;
}

HttpResponse Api::healthz() const {
  // "degraded": the server answers, but its data directory needs an operator: finished jobs the
  // database could not record, or result files of no job (an emptied or replaced database).
  const StoreHealth h = jobs_.store_health();
  json store = {{"orphan_results", h.orphan_results},
                {"database_was_empty", h.database_was_empty},
                {"unsaved_jobs", h.unsaved_jobs}};
  if (!h.orphans.empty()) store["orphans"] = h.orphans;
  if (!h.last_storage_error.empty()) store["last_error"] = h.last_storage_error;
  store["backend"] = jobs_.store_description().rfind("PostgreSQL", 0) == 0 ? "postgresql" : "sqlite";
  const bool degraded = h.unsaved_jobs > 0 || h.orphan_results > 0;
  // Draining (SIGTERM): 503 takes this replica out of a proxy's or Kubernetes' rotation while
  // its running jobs finish.
  if (jobs_.draining()) {
    return json_response(503, {{"status", "draining"}, {"version", version()}, {"store", store}});
  }
  return json_response(200, {{"status", degraded ? "degraded" : "ok"},
                             {"version", version()},
                             {"store", store}});
}

HttpResponse Api::config(const HttpRequest& request) const {
  json doc = {
      {"version", version()},
      {"protocol", protocol::kProtocolVersion},
      {"websocket_url", ws_url(request)},
      {"websocket_path", kWsPath},
      {"websocket_direct_url", ws_direct_url(request)},
      {"http_port", endpoints_.http_port},
      {"ws_port", endpoints_.ws_port},
      {"frame_formats", {"draco", "glb"}},
      {"result_formats", {"glb", "obj", "off", "ply", "stl"}},
      {"limits",
       {{"max_sessions", config_.max_sessions},
        {"max_queued_jobs", config_.max_queued_jobs},
        {"max_vertices", config_.max_vertices},
        {"max_message_bytes", config_.max_message_bytes},
        {"idle_timeout_seconds", config_.idle_timeout_seconds},
        {"workers", config_.workers},
        {"max_frame_rate", config_.frame_rate}}},
  };
  return json_response(200, doc);
}

HttpResponse Api::metrics() const {
  MetricsGauges g;
  g.sessions_stopping = sessions_.stopping();
  g.sessions = sessions_.active() + g.sessions_stopping;
  g.max_sessions = sessions_.max_sessions();
  g.jobs_by_state = jobs_.counts();
  g.max_queued_jobs = jobs_.limits().max_queued;
  g.workers = jobs_.limits().workers;
  const StoreHealth h = jobs_.store_health();
  g.orphan_results = h.orphan_results;
  g.unsaved_jobs = h.unsaved_jobs;
  g.session_rates = sessions_.rates(std::chrono::steady_clock::now());
  if (scheduler_) {
    const EngineScheduler::Stats s = scheduler_->stats();
    g.scheduler.present = true;
    g.scheduler.slots = s.slots;
    g.scheduler.threads_in_use = s.threads_in_use;
    g.scheduler.threads_peak = s.threads_peak;
    g.scheduler.waiting_frames = s.waiting_frames;
    g.scheduler.waiting_interactive = s.waiting_interactive;
    g.scheduler.waiting_batch = s.waiting_batch;
    g.scheduler.handoffs = s.handoffs;
  }
  HttpResponse r;
  r.content_type = "text/plain; version=0.0.4; charset=utf-8";
  r.body = render_prometheus(metrics_, g, version());
  return r;
}

HttpResponse Api::submit_job(const HttpRequest& request) const {
  if (request.body.size() > config_.max_message_bytes) {
    throw ApiError(413, protocol::kErrorTooLarge,
                   "the body has " + std::to_string(request.body.size()) +
                       " bytes; this server accepts at most " +
                       std::to_string(config_.max_message_bytes));
  }
  const json doc = protocol::parse_json_strict(request.body);
  // Either a bare problem document, or {"problem": {...}, "format": "obj"}: a problem has no
  // "problem" member (unknown fields are rejected), so the two cannot be confused.
  std::string prefix;
  const json* problem_doc = &doc;
  ExportFormat format = ExportFormat::Obj;
  if (doc.is_object() && doc.contains("problem")) {
    prefix = "/problem";
    problem_doc = &doc["problem"];
    for (const auto& [key, value] : doc.items()) {
      if (key == "problem") continue;
      if (key != "format") {
        throw ApiError(400, protocol::kErrorInvalidInput,
                       "unknown field (a job is {\"problem\": ..., \"format\": ...})", "/" + key);
      }
      format = protocol::parse_export_format(value, "/format");
    }
  }
  engine::Problem problem;
  try {
    problem = protocol::parse_problem(*problem_doc);
  } catch (const engine::InvalidInput& e) {
    const protocol::ErrorMessage error = prefixed(protocol::make_error(e), prefix);
    throw ApiError(400, error.code, error.message, error.pointer);
  }
  check_vertex_limit(problem, config_.max_vertices, prefix);
  StoredJob job;
  try {
    job = jobs_.submit(prefix.empty() ? request.body : dump_json(*problem_doc), problem, format);
  } catch (const ApiError& e) {
    if (e.status() != 429) throw;
    HttpResponse r = error_response(429, e.error());
    r.headers.emplace_back("Retry-After", std::to_string(jobs_.retry_after_seconds()));
    return r;
  }
  HttpResponse r = json_response(202, job_json({job, std::nullopt, std::nullopt}));
  r.headers.emplace_back("Location", std::string(kJobsPath) + "/" + job.id);
  return r;
}

HttpResponse Api::list_jobs(const HttpRequest& request) const {
  std::optional<protocol::JobState> state;
  if (const std::optional<std::string> s = query_value(request, "state")) {
    try {
      state = protocol::parse_job_state(json(*s), "");
    } catch (const protocol::ProblemError& e) {
      throw ApiError(400, protocol::kErrorInvalidInput, "query parameter state: " + e.message());
    }
  }
  const int limit = query_int(request, "limit", 100, 1, 1000);
  const int offset = query_int(request, "offset", 0, 0, 1 << 30);
  json jobs = json::array();
  for (const JobView& v : jobs_.list(state, limit, offset)) jobs.push_back(job_json(v));
  return json_response(200, {{"jobs", std::move(jobs)}, {"limit", limit}, {"offset", offset}});
}

HttpResponse Api::get_job(const std::string& id) const {
  const std::optional<JobView> view = jobs_.get(id);
  if (!view) throw ApiError(404, protocol::kErrorNotFound, "no job '" + id + "'");
  return json_response(200, job_json(*view));
}

HttpResponse Api::delete_job(const HttpRequest& request, const std::string& id) const {
  const std::optional<std::string> purge = query_value(request, "purge");
  if (purge && (*purge == "true" || *purge == "1")) {
    jobs_.remove(id);
    HttpResponse r;
    r.status = 204;
    r.content_type.clear();
    return r;
  }
  return json_response(200, job_json({jobs_.cancel(id), std::nullopt, std::nullopt}));
}

HttpResponse Api::job_result(const HttpRequest& request, const std::string& id) const {
  const std::optional<JobView> view = jobs_.get(id);
  if (!view) throw ApiError(404, protocol::kErrorNotFound, "no job '" + id + "'");
  const std::optional<std::string> requested = query_value(request, "format");
  const ExportFormat format = parse_format_text(requested ? *requested : view->job.format,
                                                requested ? "query parameter format" : "format");
  const std::filesystem::path file = jobs_.result_file(id, format);
  HttpResponse r;
  r.content_type = content_type_of(format);
  r.body = read_file(file);
  r.headers.emplace_back("Content-Disposition", "attachment; filename=\"" + id + "." +
                                                    protocol::to_string(format) + "\"");
  return r;
}

}  // namespace plateau::server
