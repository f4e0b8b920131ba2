// The OpenAPI 3.1 document of the REST API. Request and record bodies are the protocol's own
// JSON Schemas (draft 2020-12, which OpenAPI 3.1 adopts), embedded as components with their
// $id so their relative references resolve inside this document.
#include "embedded_schemas.hpp"
#include "plateau/server/http_api.hpp"

namespace plateau::server {
namespace {

using nlohmann::json;

constexpr const char* kSchemaBase = "https://plateau.invalid/schema/1/";

json ref(const std::string& component) {
  return {{"$ref", "#/components/schemas/" + component}};
}

json json_content(const json& schema) { return {{"application/json", {{"schema", schema}}}}; }

json error_response_object(const std::string& description) {
  return {{"description", description}, {"content", json_content(ref("Error"))}};
}

json embedded(const std::string& file) {
  for (const auto& [name, text] : embedded_schemas()) {
    if (name == file) return json::parse(text);
  }
  return {{"description", file + " is not available in this build"}};
}

json id_parameter() {
  return {{"name", "id"},
          {"in", "path"},
          {"required", true},
          {"description", "Job id from POST /api/v1/jobs."},
          {"schema", {{"type", "string"}, {"pattern", "^[A-Za-z0-9_-]{1,64}$"}}}};
}

json format_schema() {
  return {{"enum", {"glb", "obj", "off", "ply", "stl"}}};
}

json components() {
  json schemas;
  schemas["Problem"] = embedded("problem.schema.json");
  schemas["Report"] = embedded("report.schema.json");
  schemas["Job"] = embedded("job.schema.json");
  schemas["ServerMessage"] = embedded("server_message.schema.json");
  schemas["ClientMessage"] = embedded("client_message.schema.json");
  schemas["Error"] = {{"$ref", std::string(kSchemaBase) + "server_message.schema.json#/$defs/error_body"}};

  // What GET returns: the protocol's job record plus the live solver metrics. A copy under its
  // own $id, since the record's schema admits no additional members.
  json view = schemas["Job"];
  view["$id"] = std::string(kSchemaBase) + "job_view.schema.json";
  view.erase("$schema");
  view["title"] = "Plateau batch job as the REST API returns it";
  view["description"] =
      "The job record (job.schema.json) plus status: the solver's latest metrics while the job "
      "runs, null otherwise.";
  view["required"].push_back("status");
  view["properties"]["status"] = {
      {"oneOf",
       {{{"type", "object"},
         {"additionalProperties", false},
         {"required",
          {"iteration", "round", "energy", "area", "volume", "t", "pressure", "grad_norm", "flips",
           "vertices", "faces", "seconds"}},
         {"properties",
          {{"iteration", {{"type", "integer"}, {"minimum", 0}}},
           {"round", {{"type", "integer"}, {"minimum", 0}}},
           {"energy", {{"type", {"number", "null"}}}},
           {"area", {{"type", {"number", "null"}}}},
           {"volume", {{"type", {"number", "null"}}}},
           {"t", {{"type", {"number", "null"}}}},
           {"pressure", {{"type", {"number", "null"}}}},
           {"grad_norm",
            {{"type", {"number", "null"}},
             {"description", "Scaled max projected gradient; the run converges below tolerance."}}},
           {"flips", {{"type", "integer"}, {"minimum", 0}}},
           {"vertices", {{"type", "integer"}, {"minimum", 0}}},
           {"faces", {{"type", "integer"}, {"minimum", 0}}},
           {"seconds", {{"type", "number"}, {"minimum", 0}}},
           {"orientable",
            {{"type", "boolean"}, {"description", "false while the film is one-sided."}}},
           {"step",
            {{"type", "integer"},
             {"minimum", 0},
             {"description", "A boundary process's step being solved (0 = the first solve)."}}}}}},
        {{"type", "null"}}}}};
  schemas["JobView"] = view;

  schemas["JobSubmission"] = {
      {"type", "object"},
      {"additionalProperties", false},
      {"required", {"problem"}},
      {"properties",
       {{"problem", ref("Problem")},
        {"format",
         {{"description", "Format of GET .../result when it names none."},
          {"default", "obj"},
          {"enum", {"glb", "obj", "off", "ply", "stl"}}}}}}};
  schemas["JobList"] = {{"type", "object"},
                        {"additionalProperties", false},
                        {"required", {"jobs", "limit", "offset"}},
                        {"properties",
                         {{"jobs", {{"type", "array"}, {"items", ref("JobView")}}},
                          {"limit", {{"type", "integer"}}},
                          {"offset", {{"type", "integer"}}}}}};
  schemas["Config"] = {
      {"type", "object"},
      {"required",
       {"version", "protocol", "websocket_url", "http_port", "ws_port", "frame_formats",
        "result_formats", "limits"}},
      {"properties",
       {{"version", {{"type", "string"}}},
        {"protocol", {{"const", 1}}},
        {"websocket_url",
         {{"type", "string"},
          {"description", "Where live sessions connect (ws://host:ws_port/)."}}},
        {"http_port", {{"type", "integer"}}},
        {"ws_port", {{"type", "integer"}}},
        {"frame_formats", {{"type", "array"}, {"items", {{"enum", {"draco", "glb"}}}}}},
        {"result_formats", {{"type", "array"}, {"items", format_schema()}}},
        {"limits",
         {{"type", "object"},
          {"properties",
           {{"max_sessions", {{"type", "integer"}}},
            {"max_queued_jobs", {{"type", "integer"}}},
            {"max_vertices", {{"type", "integer"}}},
            {"max_message_bytes", {{"type", "integer"}}},
            {"idle_timeout_seconds", {{"type", "number"}}},
            {"workers", {{"type", "integer"}}},
            {"max_frame_rate", {{"type", "number"}}}}}}}}}};
  schemas["Health"] = {{"type", "object"},
                       {"required", {"status", "version"}},
                       {"properties",
                        {{"status", {{"enum", {"ok", "degraded"}}}},
                         {"version", {{"type", "string"}}},
                         {"store",
                          {{"type", "object"},
                           {"description",
                            "The data directory: result files of no job found at start "
                            "(orphans), whether the database file was empty, finished jobs the "
                            "database could not record (storage fault), the last storage error. "
                            "Any orphan or unsaved job makes the status \"degraded\"."},
                           {"properties",
                            {{"orphan_results", {{"type", "integer"}}},
                             {"orphans", {{"type", "array"}, {"items", {{"type", "string"}}}}},
                             {"database_was_empty", {{"type", "boolean"}}},
                             {"unsaved_jobs", {{"type", "integer"}}},
                             {"last_error", {{"type", "string"}}}}}}}}}};
  return {{"schemas", schemas}};
}

json paths() {
  json p;
  p["/healthz"]["get"] = {
      {"summary", "Liveness"},
      {"operationId", "health"},
      {"responses",
       {{"200", {{"description", "The server is up."}, {"content", json_content(ref("Health"))}}}}}};
  p["/metrics"]["get"] = {
      {"summary", "Prometheus metrics"},
      {"operationId", "metrics"},
      {"description",
       "Sessions, jobs by state, frames sent and skipped, solver iterations (total and per "
       "second), in the Prometheus text format 0.0.4."},
      {"responses",
       {{"200",
         {{"description", "Metrics."},
          {"content", {{"text/plain", {{"schema", {{"type", "string"}}}}}}}}}}}};
  p["/api/v1/config"]["get"] = {
      {"summary", "Server settings for clients"},
      {"operationId", "getConfig"},
      {"responses",
       {{"200", {{"description", "WebSocket URL, limits and version."},
                 {"content", json_content(ref("Config"))}}}}}};
  p["/api/v1/openapi.json"]["get"] = {
      {"summary", "This document"},
      {"operationId", "getOpenApi"},
      {"responses", {{"200", {{"description", "OpenAPI 3.1."},
                              {"content", json_content({{"type", "object"}})}}}}}};
  p["/api/v1/schemas/{name}"]["get"] = {
      {"summary", "A JSON Schema of the protocol"},
      {"operationId", "getSchema"},
      {"parameters",
       {{{"name", "name"},
         {"in", "path"},
         {"required", true},
         {"schema",
          {{"enum",
            {"client_message.schema.json", "job.schema.json", "problem.schema.json",
             "report.schema.json", "server_message.schema.json"}}}}}}},
      {"responses",
       {{"200", {{"description", "The schema (draft 2020-12)."},
                 {"content", {{"application/schema+json", {{"schema", {{"type", "object"}}}}}}}}},
        {"404", error_response_object("No such schema.")}}}};

  p["/api/v1/jobs"]["post"] = {
      {"summary", "Submit a batch job"},
      {"operationId", "submitJob"},
      {"description",
       "The body is a problem document, or {\"problem\": ..., \"format\": ...} to choose the "
       "default result format. The problem is validated before it is queued; errors name the "
       "offending field by JSON pointer (under /problem in the second form). The submitted "
       "problem is stored with the job, so a restart runs unfinished jobs again."},
      {"requestBody",
       {{"required", true},
        {"content",
         json_content({{"oneOf", {ref("Problem"), ref("JobSubmission")}}})}}},
      {"responses",
       {{"202",
         {{"description", "Queued. Location names the job."},
          {"headers", {{"Location", {{"schema", {{"type", "string"}}}}}}},
          {"content", json_content(ref("JobView"))}}},
        {"400", error_response_object("Malformed JSON or an invalid problem (pointer names it).")},
        {"413", error_response_object("Body or vertex count over the server's limit.")},
        {"429",
         {{"description", "The job queue is full."},
          {"headers",
           {{"Retry-After",
             {{"description", "Seconds until a queue slot is expected to free."},
              {"schema", {{"type", "integer"}, {"minimum", 1}}}}}}},
          {"content", json_content(ref("Error"))}}},
        {"503", error_response_object("Shutting down, or the job database is unavailable.")}}}};
  p["/api/v1/jobs"]["get"] = {
      {"summary", "List jobs, newest first"},
      {"operationId", "listJobs"},
      {"parameters",
       {{{"name", "state"},
         {"in", "query"},
         {"schema", {{"enum", {"queued", "running", "done", "failed", "cancelled"}}}}},
        {{"name", "limit"},
         {"in", "query"},
         {"schema", {{"type", "integer"}, {"minimum", 1}, {"maximum", 1000}, {"default", 100}}}},
        {{"name", "offset"},
         {"in", "query"},
         {"schema", {{"type", "integer"}, {"minimum", 0}, {"default", 0}}}}}},
      {"responses",
       {{"200", {{"description", "Jobs."}, {"content", json_content(ref("JobList"))}}},
        {"400", error_response_object("A bad query parameter.")}}}};

  const std::string job_path = "/api/v1/jobs/{id}";
  p[job_path]["parameters"] = {id_parameter()};
  p[job_path]["get"] = {
      {"summary", "A job's state, progress and report"},
      {"operationId", "getJob"},
      {"responses",
       {{"200", {{"description", "The job."}, {"content", json_content(ref("JobView"))}}},
        {"404", error_response_object("No such job.")}}}};
  p[job_path]["delete"] = {
      {"summary", "Cancel a job, or remove a finished one"},
      {"operationId", "cancelJob"},
      {"description",
       "Without purge: a queued or running job is cancelled (a running solver stops after its "
       "current iteration) and returned; cancelling a cancelled job returns it unchanged. With "
       "purge=true: a finished or cancelled job's record and result files are deleted."},
      {"parameters",
       {{{"name", "purge"}, {"in", "query"}, {"schema", {{"type", "boolean"}, {"default", false}}}}}},
      {"responses",
       {{"200", {{"description", "Cancelled."}, {"content", json_content(ref("JobView"))}}},
        {"204", {{"description", "Removed (purge)."}}},
        {"404", error_response_object("No such job.")},
        {"409", error_response_object("Already finished (without purge), or still running "
                                      "(with purge).")}}}};
  const std::string result_path = "/api/v1/jobs/{id}/result";
  p[result_path]["parameters"] = {id_parameter()};
  p[result_path]["get"] = {
      {"summary", "The job's mesh"},
      {"operationId", "getJobResult"},
      {"description",
       "Available once the job is done (and for a numerical failure, its last good state). "
       "Formats other than the stored OBJ are converted on first request and kept."},
      {"parameters",
       {{{"name", "format"},
         {"in", "query"},
         {"description", "Default: the format given at submission, else obj."},
         {"schema", format_schema()}}}},
      {"responses",
       {{"200",
         {{"description", "The mesh file (glb: binary glTF 2.0 without compression)."},
          {"content",
           {{"model/gltf-binary", {{"schema", {{"type", "string"}, {"format", "binary"}}}}},
            {"model/obj", {{"schema", {{"type", "string"}}}}},
            {"model/stl", {{"schema", {{"type", "string"}, {"format", "binary"}}}}},
            {"application/octet-stream",
             {{"schema", {{"type", "string"}, {"format", "binary"}}}}}}}}},
        {"400", error_response_object("Unknown format.")},
        {"404", error_response_object("No such job.")},
        {"409", error_response_object("The job has no result (queued, running, failed before "
                                      "solving, or cancelled).")}}}};
  return p;
}

}  // namespace

json openapi_document(const std::string& version) {
  return {
      {"openapi", "3.1.0"},
      {"info",
       {{"title", "Plateau"},
        {"version", version},
        {"summary", "CVT-CMC form finding: batch jobs over REST, live sessions over WebSocket."},
        {"description",
         "Batch jobs run on a bounded worker pool and persist in SQLite. Live sessions are not "
         "REST: connect a WebSocket to websocket_url from /api/v1/config and exchange the "
         "messages of client_message.schema.json and server_message.schema.json (binary "
         "messages are .glb frames). Every error body is {code, message, pointer}."}}},
      {"jsonSchemaDialect", "https://json-schema.org/draft/2020-12/schema"},
      {"servers", {{{"url", "/"}}}},
      {"paths", paths()},
      {"components", components()},
  };
}

}  // namespace plateau::server
