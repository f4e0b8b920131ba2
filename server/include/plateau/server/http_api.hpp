// The REST API as plain functions from request to response: no sockets, so every route is
// testable in-process; http_server.cpp adapts them to cpp-httplib.
#pragma once
#include "plateau/server/config.hpp"
#include "plateau/server/jobs.hpp"
#include "plateau/server/metrics.hpp"
#include "plateau/server/session_registry.hpp"

#include <nlohmann/json.hpp>

#include <map>
#include <string>
#include <utility>
#include <vector>

namespace plateau::server {

struct HttpRequest {
  std::string method;  ///< "GET", "POST", ...
  std::string path;    ///< without the query string
  std::multimap<std::string, std::string> query;
  std::map<std::string, std::string> headers;  ///< names in lower case
  std::string body;
};

struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
};

/// Where the server can be reached, known once the listeners are bound.
struct Endpoints {
  int http_port = 0;
  int ws_port = 0;
};

/// Routes: GET / (built-in index when there is no web client), GET /healthz,
/// GET /api/v1/config, GET /api/v1/openapi.json, GET /metrics, POST/GET /api/v1/jobs,
/// GET/DELETE /api/v1/jobs/{id}, GET /api/v1/jobs/{id}/result. Errors are the protocol's
/// {code, message, pointer} with the HTTP status.
/// Where live sessions open on the HTTP port (and behind a proxy on the public URL).
inline constexpr const char* kWsPath = "/ws";

class Api {
 public:
  Api(const ServerConfig& config, JobManager& jobs, SessionRegistry& sessions, Metrics& metrics);

  /// Records the bound ports (for /api/v1/config and the index page).
  void set_endpoints(Endpoints endpoints) { endpoints_ = endpoints; }
  /// The engine scheduler /metrics reports on (may stay null).
  void set_scheduler(const EngineScheduler* scheduler) { scheduler_ = scheduler; }

  /// Answers one request. Never throws: failures become 4xx/5xx error bodies.
  HttpResponse handle(const HttpRequest& request) const;

 private:
  HttpResponse route(const HttpRequest& request) const;
  HttpResponse index(const HttpRequest& request) const;
  HttpResponse healthz() const;
  HttpResponse config(const HttpRequest& request) const;
  HttpResponse metrics() const;
  HttpResponse submit_job(const HttpRequest& request) const;
  HttpResponse list_jobs(const HttpRequest& request) const;
  HttpResponse get_job(const std::string& id) const;
  HttpResponse delete_job(const HttpRequest& request, const std::string& id) const;
  HttpResponse job_result(const HttpRequest& request, const std::string& id) const;
  // The page's own origin (or --public-url) with kWsPath: sessions through the HTTP port.
  std::string ws_url(const HttpRequest& request) const;
  // The WebSocket listener's own port (--ws-port).
  std::string ws_direct_url(const HttpRequest& request) const;

  const ServerConfig& config_;
  JobManager& jobs_;
  SessionRegistry& sessions_;
  Metrics& metrics_;
  Endpoints endpoints_;
  const EngineScheduler* scheduler_ = nullptr;
};

/// The JSON of a job as GET returns it: the protocol's job record (job_record_json) plus
/// "format" (the default result format), "result_url" (null without a result) and "status"
/// (the solver's latest metrics while it runs, else null).
nlohmann::json job_json(const JobView& view);

/// The OpenAPI 3.1 document of the REST API.
nlohmann::json openapi_document(const std::string& version);

/// The protocol error body {code, message, pointer} with its status.
HttpResponse error_response(int status, const protocol::ErrorMessage& error);

}  // namespace plateau::server
