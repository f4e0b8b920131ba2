#include "http_server.hpp"

#include <httplib.h>
#include <sys/socket.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

namespace plateau::server {
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

HttpRequest to_request(const httplib::Request& req) {
  HttpRequest r;
  r.method = req.method;
  r.path = req.path;
  r.query.insert(req.params.begin(), req.params.end());
  for (const auto& [name, value] : req.headers) r.headers.emplace(lower(name), value);
  r.body = req.body;
  return r;
}

void write_response(const HttpResponse& from, httplib::Response& to) {
  to.status = from.status;
  for (const auto& [name, value] : from.headers) to.set_header(name, value);
  if (!from.content_type.empty()) {
    to.set_content(from.body, from.content_type.c_str());
  } else {
    to.body = from.body;
  }
}

std::string header(const httplib::Response& res, const char* name) {
  return res.has_header(name) ? res.get_header_value(name) : std::string();
}

const char* reason_phrase(int status) {
  switch (status) {
    case 400: return "bad request";
    case 404: return "not found";
    case 405: return "method not allowed";
    case 408: return "request timeout";
    case 413: return "the body is larger than this server accepts (--max-message-bytes)";
    case 414: return "the URI is too long";
    case 416: return "range not satisfiable";
    case 431: return "request headers too large";
    default: return "request failed";
  }
}

}  // namespace

HttpServer::HttpServer(const ServerConfig& config, const Api& api)
    : config_(config), api_(api), server_(std::make_unique<httplib::Server>()) {
  httplib::Server& svr = *server_;
  // The Debian build fixes its pool at 8 threads otherwise; keep-alive connections each hold
  // one for up to the keep-alive timeout.
  const int threads = std::max(2, config_.http_threads);
  svr.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  svr.set_payload_max_length(config_.max_message_bytes);
  // httplib's default also sets SO_REUSEPORT, with which a second server binds the same port
  // and silently shares its connections: SO_REUSEADDR alone (quick restarts) keeps it exclusive.
  svr.set_socket_options([](socket_t sock) {
    int yes = 1;
    ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  svr.set_keep_alive_timeout(2);
  svr.set_read_timeout(10);
  svr.set_write_timeout(10);

  if (!config_.web_dir.empty()) {
    std::error_code ec;
    if (std::filesystem::is_directory(config_.web_dir, ec)) {
      svr.set_mount_point("/", config_.web_dir.string());
    } else {
      spdlog::warn("http: web directory {} does not exist; serving the API index at /",
                   config_.web_dir.string());
    }
  }
  // httplib compresses every "text/..." response on the fly, with brotli when the browser
  // accepts it: three.js (1.5 MB) then takes seconds per request. "application/javascript" with
  // a charset is outside httplib's compressible list, so scripts go out as they are (a valid
  // module MIME type), and the rarely changing npm files are cached by the browser.
  svr.set_file_extension_and_mimetype_mapping("mjs", "application/javascript; charset=utf-8");
  svr.set_file_extension_and_mimetype_mapping("js", "application/javascript; charset=utf-8");
  svr.set_file_request_handler([](const httplib::Request& req, httplib::Response& res) {
    const bool vendored = req.path.rfind("/node_modules/", 0) == 0;
    res.set_header("Cache-Control", vendored ? "public, max-age=86400" : "no-cache");
  });
  svr.set_file_extension_and_mimetype_mapping("wasm", "application/wasm");
  svr.set_file_extension_and_mimetype_mapping("glb", "model/gltf-binary");
  svr.set_file_extension_and_mimetype_mapping("map", "application/json");

  svr.set_pre_routing_handler([this](const httplib::Request&, httplib::Response& res) {
    res.set_header("X-Request-Id", "h" + std::to_string(next_request_.fetch_add(1)));
    return httplib::Server::HandlerResponse::Unhandled;
  });
  const auto dispatch = [this](const httplib::Request& req, httplib::Response& res) {
    const auto start = std::chrono::steady_clock::now();
    write_response(api_.handle(to_request(req)), res);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
            .count();
    char timing[48];
    std::snprintf(timing, sizeof timing, "app;dur=%.2f", ms);
    res.set_header("Server-Timing", timing);
  };
  const httplib::Server::Handler handler = dispatch;
  svr.Get(".*", handler);
  svr.Post(".*", handler);
  svr.Put(".*", handler);
  svr.Patch(".*", handler);
  svr.Delete(".*", handler);
  svr.Options(".*", handler);
  // Failures httplib detects itself (413 over the body limit, 400 on a broken request line)
  // arrive without a body: give them the protocol's error body too.
  svr.set_error_handler(httplib::Server::HandlerWithResponse(
      [](const httplib::Request&, httplib::Response& res) {
    if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
    const std::string code = res.status == 413 ? "too_large"
                             : res.status == 404 ? "not_found"
                                                 : "invalid_input";
    const HttpResponse body = error_response(res.status, {code, reason_phrase(res.status), ""});
    res.set_content(body.body, body.content_type.c_str());
    return httplib::Server::HandlerResponse::Handled;
  }));
  svr.set_exception_handler([](const httplib::Request&, httplib::Response& res,
                               std::exception_ptr) {
    const HttpResponse body = error_response(500, {"internal", "internal error", ""});
    res.status = 500;
    res.set_content(body.body, body.content_type.c_str());
  });
  svr.set_logger([](const httplib::Request& req, const httplib::Response& res) {
    const std::string timing = header(res, "Server-Timing");
    spdlog::info("http {} {} {} {} {} B{}{}", header(res, "X-Request-Id"), req.method, req.path,
                 res.status, res.body.size(), timing.empty() ? "" : " ", timing);
  });
}

HttpServer::~HttpServer() { stop(); }

int HttpServer::bind() {
  int port = config_.port;
  if (port == 0) {
    port = server_->bind_to_any_port(config_.host);
    if (port < 0) port = 0;
  } else if (!server_->bind_to_port(config_.host, port)) {
    port = 0;
  }
  if (port <= 0) {
    throw std::runtime_error("cannot listen on " + config_.host + ":" +
                             std::to_string(config_.port) + " (address in use or not local?)");
  }
  return port;
}

void HttpServer::start() {
  thread_ = std::thread([this] {
    if (!server_->listen_after_bind()) spdlog::error("http: the listener stopped with an error");
    listener_exited_.store(true);
  });
  // stop() before the accept loop runs would be lost, leaving the thread to accept forever.
  while (!server_->is_running() && !listener_exited_.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

void HttpServer::stop() {
  if (server_) server_->stop();
  if (thread_.joinable()) thread_.join();
}

}  // namespace plateau::server
