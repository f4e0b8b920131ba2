// The OpenAPI 3.1 document of the REST API. Request and record bodies are the protocol's own
// JSON Schemas (draft 2020-12, which OpenAPI 3.1 adopts), the very files the server embeds and
// serves. Client generators and viewers resolve every reference against the document root, so
// each schema file is flattened into components/schemas: the file's root becomes one component
// (problem.schema.json -> Problem) and each of its $defs another (problem.schema.json#/$defs/vec3
// -> ProblemVec3); $id, $schema and $defs are dropped and every $ref is rewritten to
// #/components/schemas/... A reference the flattening cannot map throws, so a schema change
// that needs a new rule fails the tests instead of publishing a dangling reference.
#include "embedded_schemas.hpp"
#include "plateau/server/http_api.hpp"

#include <cctype>
#include <stdexcept>

namespace plateau::server {
namespace {

using nlohmann::json;

constexpr const char* kSchemaBase = "https://plateau.invalid/schema/1/";
constexpr const char* kComponents = "#/components/schemas/";

json ref(const std::string& component) {
  return {{"$ref", kComponents + component}};
}

json json_content(const json& schema) { return {{"application/json", {{"schema", schema}}}}; }

json error_response_object(const std::string& description) {
  return {{"description", description}, {"content", json_content(ref("Error"))}};
}

// "server_message" -> "ServerMessage", "error_body" -> "ErrorBody", "vec3" -> "Vec3".
std::string camel_case(const std::string& snake) {
  std::string out;
  bool upper = true;
  for (const char c : snake) {
    if (c == '_' || c == '-' || c == '.') {
      upper = true;
      continue;
    }
    out += upper ? static_cast<char>(std::toupper(static_cast<unsigned char>(c))) : c;
    upper = false;
  }
  return out;
}

constexpr const char* kSchemaSuffix = ".schema.json";

bool is_schema_file(const std::string& name) {
  for (const auto& [file, text] : embedded_schemas()) {
    if (file == name) return true;
  }
  return false;
}

// problem.schema.json -> Problem.
std::string file_component(const std::string& file) {
  const std::string suffix = kSchemaSuffix;
  if (file.size() <= suffix.size() || file.compare(file.size() - suffix.size(), suffix.size(),
                                                   suffix) != 0) {
    throw std::logic_error("openapi: schema file " + file + " does not end in " + suffix);
  }
  return camel_case(file.substr(0, file.size() - suffix.size()));
}

// Decodes one JSON pointer reference token (~1 is '/', ~0 is '~').
std::string unescape_token(const std::string& token) {
  std::string out;
  for (std::size_t i = 0; i < token.size(); ++i) {
    if (token[i] == '~' && i + 1 < token.size() && (token[i + 1] == '0' || token[i + 1] == '1')) {
      out += token[i + 1] == '0' ? '~' : '/';
      ++i;
    } else {
      out += token[i];
    }
  }
  return out;
}

// A reference inside `file` ("#/$defs/x", "other.schema.json", "other.schema.json#/$defs/x/...",
// absolute under kSchemaBase, or "#/properties/...") as a reference into components/schemas.
std::string component_ref(const std::string& reference, const std::string& file) {
  std::string target = reference.substr(0, reference.find('#'));
  const std::string fragment =
      reference.find('#') == std::string::npos ? "" : reference.substr(reference.find('#') + 1);
  if (target.rfind(kSchemaBase, 0) == 0) target = target.substr(std::string(kSchemaBase).size());
  if (target.empty()) target = file;
  if (!is_schema_file(target)) {
    throw std::logic_error("openapi: " + file + " refers to " + reference +
                           ", which is not an embedded schema");
  }
  const std::string base = file_component(target);
  if (fragment.empty()) return kComponents + base;
  if (fragment[0] != '/') {
    throw std::logic_error("openapi: " + file + " uses the anchor reference " + reference);
  }
  const std::string defs = "/$defs/";
  if (fragment.rfind(defs, 0) == 0) {
    const std::string rest = fragment.substr(defs.size());
    const std::size_t slash = rest.find('/');
    const std::string name = unescape_token(rest.substr(0, slash));
    return kComponents + base + camel_case(name) +
           (slash == std::string::npos ? "" : rest.substr(slash));
  }
  return kComponents + base + fragment;
}

json rewrite_refs(const json& node, const std::string& file) {
  if (node.is_array()) {
    json out = json::array();
    for (const json& v : node) out.push_back(rewrite_refs(v, file));
    return out;
  }
  if (!node.is_object()) return node;
  json out = json::object();
  for (const auto& [key, value] : node.items()) {
    if ((key == "$ref" || key == "$dynamicRef") && value.is_string()) {
      if (key == "$dynamicRef") {
        throw std::logic_error("openapi: " + file + " uses $dynamicRef, which is not flattened");
      }
      out[key] = component_ref(value.get<std::string>(), file);
    } else if (key == "$defs" || key == "$id" || key == "$anchor") {
      throw std::logic_error("openapi: " + file + " has a nested " + key +
                             ", which is not flattened");
    } else {
      out[key] = rewrite_refs(value, file);
    }
  }
  return out;
}

// Adds one schema file's root and $defs to `schemas`.
void flatten_schema_file(const std::string& file, const std::string& text, json& schemas) {
  json root = json::parse(text);
  const std::string base = file_component(file);
  json defs = root.contains("$defs") ? root["$defs"] : json::object();
  root.erase("$defs");
  root.erase("$id");
  root.erase("$schema");
  auto add = [&](const std::string& name, const json& schema) {
    if (schemas.contains(name)) {
      throw std::logic_error("openapi: two schemas flatten to the component " + name);
    }
    schemas[name] = rewrite_refs(schema, file);
  };
  add(base, root);
  for (const auto& [name, schema] : defs.items()) add(base + camel_case(name), schema);
}

// Examples of the POST /api/v1/jobs body, one per kind of problem and one in the
// {"problem", "format"} form. The offline check validates each against the body's schema and
// submits it to a real server.
json submit_examples() {
  return json::parse(R"json({
  "catenoid": {
    "summary": "A catenoid between two rings (area pi (1.2 + sinh 1.2) = 8.512024)",
    "value": {
      "boundaries": [
        {"type": "circle", "center": [0, 0, 0.6], "normal": [0, 0, 1], "radius": 1.1854652182},
        {"type": "circle", "center": [0, 0, -0.6], "normal": [0, 0, 1], "radius": 1.1854652182}
      ],
      "initial": {"type": "tube"}, "vertices": 1000, "control": {"t": 0},
      "boundary_mode": "slide", "max_iterations": 20000, "tolerance": 1e-7, "seed": 1
    }
  },
  "cap_volume": {
    "summary": "A ring inflated to a cap of volume 0.5",
    "value": {
      "boundaries": [{"type": "circle", "center": [0, 0, 0], "normal": [0, 0, 1], "radius": 1}],
      "initial": {"type": "disk"}, "vertices": 800, "control": {"volume": 0.5}
    }
  },
  "double_bubble": {
    "summary": "Two bubbles of volume 1 and 0.5",
    "value": {"bodies": [{"center": [-0.35, 0, 0], "volume": 1}, {"center": [0.45, 0, 0], "volume": 0.5}],
              "vertices": 1500}
  },
  "bubble_on_table": {
    "summary": "A bubble of volume 2 pi / 3 on the plane z = 0 (the unit hemisphere)",
    "value": {
      "boundaries": [{"type": "on_surface",
                      "surface": {"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]},
                      "center": [0, 0, 0], "radius": 1.3}],
      "control": {"volume": 2.0943951024}, "vertices": 800
    }
  },
  "with_format": {
    "summary": "A job whose result defaults to binary glTF",
    "value": {
      "problem": {
        "boundaries": [
          {"type": "circle", "center": [0, 0, 0.5], "normal": [0, 0, 1], "radius": 1},
          {"type": "circle", "center": [0, 0, -0.5], "normal": [0, 0, 1], "radius": 1}
        ],
        "initial": {"type": "tube"}, "vertices": 500, "control": {"t": 0}
      },
      "format": "glb"
    }
  }
})json");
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
  json schemas = json::object();
  for (const auto& [file, text] : embedded_schemas()) flatten_schema_file(file, text, schemas);
  for (const char* required : {"Problem", "Report", "Job", "ServerMessage", "ClientMessage",
                               "ServerMessageErrorBody"}) {
    if (!schemas.contains(required)) {
      throw std::logic_error(std::string("openapi: no schema flattens to ") + required);
    }
  }
  schemas["Error"] = ref("ServerMessageErrorBody");

  // What GET returns: the protocol's job record plus the live solver metrics. A copy, since the
  // record's schema admits no additional members.
  json view = schemas["Job"];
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
          {"description",
           "Where live sessions connect: /ws on the page's own origin (ws://HOST/ws, the HTTP "
           "port tunnels it to the WebSocket listener), or on --public-url (wss:// for https)."}}},
        {"websocket_path",
         {{"type", "string"},
          {"description", "The path of websocket_url on the page's origin (/ws): a page "
                          "builds its WebSocket URL from its own location with it."}}},
        {"websocket_direct_url",
         {{"type", "string"},
          {"description", "The WebSocket listener's own port (ws://host:ws_port/)."}}},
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
                        {{"status", {{"enum", {"ok", "degraded", "draining"}}}},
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
                             {"last_error", {{"type", "string"}}},
                             {"backend", {{"enum", {"sqlite", "postgresql"}}}}}}}}}}};
  return {{"schemas", schemas}};
}

json paths() {
  json p;
  p["/healthz"]["get"] = {
      {"summary", "Liveness"},
      {"operationId", "health"},
      {"responses",
       {{"200", {{"description", "The server is up."}, {"content", json_content(ref("Health"))}}},
        {"503",
         {{"description",
           "Draining after SIGTERM: running jobs finish, no new ones are claimed; a proxy takes "
           "the replica out of rotation."},
          {"content", json_content(ref("Health"))}}}}}};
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
         {{"application/json",
           {{"schema", {{"oneOf", {ref("Problem"), ref("JobSubmission")}}}},
            {"examples", submit_examples()}}}}}}},
      {"responses",
       {{"202",
         {{"description", "Queued. Location names the job."},
          {"headers", {{"Location", {{"schema", {{"type", "string"}}}}}}},
          {"content",
           {{"application/json",
             {{"schema", ref("JobView")},
              {"examples",
               {{"queued",
                 {{"summary", "A job just queued"},
                  {"value", json::parse(R"json({
  "created": "2026-12-18T12:15:54.168Z", "error": null, "id": "d18d7ca2ab4b5a0f",
  "progress": 0.0, "report": null, "state": "queued", "status": null,
  "updated": "2026-12-18T12:15:54.168Z", "url": "/api/v1/jobs/d18d7ca2ab4b5a0f"})json")}}}}}}}}}}},
        {"400",
         {{"description", "Malformed JSON or an invalid problem (pointer names it)."},
          {"content",
           {{"application/json",
             {{"schema", ref("Error")},
              {"examples",
               {{"negative_radius",
                 {{"summary", "A ring of radius -1"},
                  {"value",
                   {{"code", "invalid_input"},
                    {"message", "expected a positive number"},
                    {"pointer", "/boundaries/0/radius"}}}}}}}}}}}}},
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
