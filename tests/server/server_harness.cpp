#include "server/server_harness.hpp"

#include "plateau/engine/io.hpp"
#include "plateau/protocol/frame.hpp"

#include <doctest/doctest.h>
#include <httplib.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/spdlog.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <regex>
#include <set>
#include <thread>

namespace plateau::test {

namespace fs = std::filesystem;
using nlohmann::json;

// ---------------------------------------------------------------------------------------------

bool wait_until(const std::function<bool()>& done, std::chrono::milliseconds timeout,
                std::chrono::milliseconds poll) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    if (done()) return true;
    if (Clock::now() >= deadline) return done();
    std::this_thread::sleep_for(poll);
  }
}

int process_threads() {
  int n = 0;
  std::error_code ec;
  for (auto it = fs::directory_iterator("/proc/self/task", ec);
       !ec && it != fs::directory_iterator(); it.increment(ec)) {
    ++n;
  }
  return n;
}

// ---------------------------------------------------------------------------------------------

namespace {

// Keeps every formatted line; text() reads under the sink's own mutex, so reading while the
// server logs from its threads is race-free.
class MemorySink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  std::string text() {
    std::lock_guard<std::mutex> lock(mutex_);
    return text_;
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    spdlog::memory_buf_t formatted;
    formatter_->format(msg, formatted);
    text_.append(formatted.data(), formatted.size());
  }
  void flush_() override {}

 private:
  std::string text_;
};

}  // namespace

struct LogCapture::Impl {
  std::shared_ptr<spdlog::logger> previous;
  std::shared_ptr<MemorySink> sink;
  std::shared_ptr<spdlog::logger> logger;
};

LogCapture::LogCapture() : impl_(std::make_unique<Impl>()) {
  impl_->previous = spdlog::default_logger();
  impl_->sink = std::make_shared<MemorySink>();
  impl_->logger = std::make_shared<spdlog::logger>("capture", impl_->sink);
  impl_->logger->set_level(spdlog::level::debug);
  impl_->logger->set_pattern("%l %v");
  spdlog::set_default_logger(impl_->logger);
}

LogCapture::~LogCapture() {
  spdlog::set_default_logger(impl_->previous);
}

std::string LogCapture::text() const {
  return impl_->sink->text();
}

std::vector<std::string> LogCapture::lines_with(const std::vector<std::string>& parts) const {
  std::vector<std::string> out;
  std::istringstream in(text());
  for (std::string line; std::getline(in, line);) {
    bool all = true;
    for (const std::string& p : parts) all = all && line.find(p) != std::string::npos;
    if (all) out.push_back(line);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------

server::ServerConfig test_config(const fs::path& data_dir) {
  server::ServerConfig c;
  c.host = "127.0.0.1";
  c.port = 0;
  c.ws_port = 0;
  c.data_dir = data_dir;
  c.web_dir.clear();
  c.max_sessions = 12;
  c.max_queued_jobs = 16;
  c.max_vertices = 5000;
  c.max_message_bytes = std::size_t{1} << 20;
  c.idle_timeout_seconds = 120;
  c.workers = 1;
  c.frame_rate = 60;
  c.http_threads = 4;
  c.job_omp_threads = 1;
  return c;
}

TestServer::TestServer(server::ServerConfig config)
    : server_(std::make_unique<server::Server>(std::move(config))) {
  server_->start();
  REQUIRE(server_->http_port() > 0);
  REQUIRE(server_->ws_port() > 0);
}

TestServer::~TestServer() {
  server_->stop();
}

std::string HttpResult::header(const std::string& name) const {
  for (const auto& [k, v] : headers) {
    if (strcasecmp(k.c_str(), name.c_str()) == 0) return v;
  }
  return {};
}

json HttpResult::json() const {
  const nlohmann::json doc = nlohmann::json::parse(body, nullptr, false);
  INFO("body: " << body.substr(0, 400));
  REQUIRE_FALSE(doc.is_discarded());
  return doc;
}

HttpResult http_request(int port, const std::string& method, const std::string& path,
                        const std::string& body, const std::string& content_type) {
  httplib::Client client("127.0.0.1", port);
  client.set_connection_timeout(5, 0);
  client.set_read_timeout(30, 0);
  client.set_write_timeout(30, 0);
  client.set_keep_alive(false);
  const auto send = [&]() -> httplib::Result {
    if (method == "POST") return client.Post(path.c_str(), body, content_type.c_str());
    if (method == "PUT") return client.Put(path.c_str(), body, content_type.c_str());
    if (method == "DELETE") return client.Delete(path.c_str());
    REQUIRE(method == "GET");
    return client.Get(path.c_str());
  };
  const httplib::Result r = send();
  HttpResult out;
  if (!r) return out;
  out.status = r->status;
  out.body = r->body;
  for (const auto& [k, v] : r->headers) out.headers.emplace(k, v);
  return out;
}

std::map<std::string, double> parse_prometheus(const std::string& text) {
  static const std::regex sample(
      R"(^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[a-zA-Z_][a-zA-Z0-9_]*="[^"\\]*"(,[a-zA-Z_][a-zA-Z0-9_]*="[^"\\]*")*\})? (\S+)$)");
  static const std::regex help(R"(^# HELP [a-zA-Z_:][a-zA-Z0-9_:]* .+$)");
  static const std::regex type(R"(^# TYPE ([a-zA-Z_:][a-zA-Z0-9_:]*) (counter|gauge)$)");
  std::map<std::string, double> values;
  std::set<std::string> typed;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    INFO("line: " << line);
    if (line.empty()) continue;
    std::smatch m;
    if (line.rfind("# HELP ", 0) == 0) {
      CHECK(std::regex_match(line, help));
      continue;
    }
    if (line.rfind("# TYPE ", 0) == 0) {
      REQUIRE(std::regex_match(line, m, type));
      typed.insert(m[1]);
      continue;
    }
    REQUIRE(std::regex_match(line, m, sample));
    CHECK(typed.count(m[1]) == 1);
    char* end = nullptr;
    const std::string number = m[4];
    const double v = std::strtod(number.c_str(), &end);
    CHECK(end == number.c_str() + number.size());
    values[std::string(m[1]) + std::string(m[2])] = v;
  }
  return values;
}

double metric(int port, const std::string& name) {
  const HttpResult r = http_get(port, "/metrics");
  REQUIRE(r.status == 200);
  const std::map<std::string, double> values = parse_prometheus(r.body);
  const auto it = values.find(name);
  return it == values.end() ? 0.0 : it->second;
}

json catenoid_rings(double top_z, double bottom_z) {
  return json::array({
      {{"type", "circle"},
       {"center", {0, 0, top_z}},
       {"normal", {0, 0, 1}},
       {"radius", 1.1854652182}},
      {{"type", "circle"},
       {"center", {0, 0, bottom_z}},
       {"normal", {0, 0, 1}},
       {"radius", 1.1854652182}},
  });
}

json catenoid_problem(int vertices, std::uint64_t seed) {
  return {{"boundaries", catenoid_rings()},
          {"initial", {{"type", "tube"}}},
          {"vertices", vertices},
          {"control", {{"t", 0}}},
          {"boundary_mode", "slide"},
          {"max_iterations", 20000},
          {"tolerance", 1e-7},
          {"seed", seed}};
}

// ---------------------------------------------------------------------------------------------

std::string WsMessage::type() const {
  if (binary || !doc.is_object() || !doc.contains("type") || !doc["type"].is_string()) return {};
  return doc["type"].get<std::string>();
}

SessionClient::SessionClient(const std::string& url, const std::string& origin) {
  connected_ = ws_.connect(url, origin, std::chrono::seconds(10));
  REQUIRE_MESSAGE(connected_, "WebSocket handshake with " << url << " failed (status "
                                                          << ws_.handshake_status() << ")");
}

void SessionClient::send(const json& message) {
  REQUIRE(ws_.send_text(message.dump()));
}

void SessionClient::start(const json& problem, const json& options) {
  json m = {{"protocol", 1}, {"type", "start"}, {"problem", problem}};
  if (!options.empty()) m["options"] = options;
  send(m);
}

std::optional<WsMessage> SessionClient::next(std::chrono::milliseconds timeout) {
  std::optional<server::WsClient::Message> m = ws_.next(timeout);
  if (!m) return std::nullopt;
  WsMessage out;
  out.binary = m->binary;
  out.bytes = std::move(m->data);
  if (!out.binary) {
    out.doc = json::parse(out.bytes, nullptr, false);
    INFO("text message: " << out.bytes.substr(0, 300));
    REQUIRE_FALSE(out.doc.is_discarded());
  }
  received_.push_back(out);
  return out;
}

std::optional<WsMessage> SessionClient::wait_for(const std::function<bool(const WsMessage&)>& match,
                                                 std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) return std::nullopt;
    std::optional<WsMessage> m = next(left);
    if (!m) return std::nullopt;
    if (!m->binary && match(*m)) return m;
  }
}

std::optional<WsMessage> SessionClient::wait_type(const std::string& type,
                                                  std::chrono::milliseconds timeout) {
  return wait_for([&](const WsMessage& m) { return m.type() == type; }, timeout);
}

std::vector<std::string> SessionClient::frames(std::size_t from) const {
  std::vector<std::string> out;
  for (std::size_t i = from; i < received_.size(); ++i) {
    if (received_[i].binary) out.push_back(received_[i].bytes);
  }
  return out;
}

std::vector<json> SessionClient::texts(const std::string& type, std::size_t from) const {
  std::vector<json> out;
  for (std::size_t i = from; i < received_.size(); ++i) {
    if (received_[i].type() == type) out.push_back(received_[i].doc);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------

RawWs::RawWs(int port, int receive_buffer) {
  fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
  REQUIRE(fd_ >= 0);
  if (receive_buffer > 0) {
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof receive_buffer);
  }
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0);
  const int one = 1;
  ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
}

RawWs::~RawWs() {
  if (fd_ >= 0) ::close(fd_);
}

bool RawWs::send_raw(const std::string& bytes) {
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n = ::send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    sent += static_cast<std::size_t>(n);
  }
  return true;
}

bool RawWs::read_exact(std::string& out, std::size_t n, Clock::time_point deadline) {
  while (buffer_.size() < n) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) return false;
    pollfd p{fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, static_cast<int>(left));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    char chunk[65536];
    const ssize_t got = ::recv(fd_, chunk, sizeof chunk, 0);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return false;
    buffer_.append(chunk, static_cast<std::size_t>(got));
  }
  out = buffer_.substr(0, n);
  buffer_.erase(0, n);
  return true;
}

int RawWs::handshake(const std::string& origin, const std::string& path) {
  std::string request =
      "GET " + path +
      " HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
      "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n";
  if (!origin.empty()) request += "Origin: " + origin + "\r\n";
  request += "\r\n";
  if (!send_raw(request)) return 0;
  const auto deadline = Clock::now() + std::chrono::seconds(10);
  std::string head;
  while (head.find("\r\n\r\n") == std::string::npos) {
    std::string byte;
    if (!read_exact(byte, 1, deadline)) return 0;
    head += byte;
    if (head.size() > 65536) return 0;
  }
  if (head.rfind("HTTP/1.1 ", 0) != 0) return 0;
  return std::atoi(head.c_str() + 9);
}

bool RawWs::send_frame(int opcode, const std::string& payload, bool fin, bool mask) {
  std::string f;
  f += static_cast<char>((fin ? 0x80 : 0x00) | (opcode & 0x0f));
  const std::uint8_t mask_bit = mask ? 0x80 : 0x00;
  const std::size_t n = payload.size();
  if (n < 126) {
    f += static_cast<char>(mask_bit | n);
  } else if (n <= 0xffff) {
    f += static_cast<char>(mask_bit | 126);
    f += static_cast<char>((n >> 8) & 0xff);
    f += static_cast<char>(n & 0xff);
  } else {
    f += static_cast<char>(mask_bit | 127);
    for (int i = 7; i >= 0; --i)
      f += static_cast<char>((static_cast<std::uint64_t>(n) >> (8 * i)) & 0xff);
  }
  const char key[4] = {0x12, 0x34, 0x56, 0x78};
  if (mask) f.append(key, 4);
  for (std::size_t i = 0; i < n; ++i)
    f += mask ? static_cast<char>(payload[i] ^ key[i % 4]) : payload[i];
  return send_raw(f);
}

RawWs::Frame RawWs::read_frame(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  Frame frame;
  std::string head;
  if (!read_exact(head, 2, deadline)) return frame;
  const int opcode = static_cast<unsigned char>(head[0]) & 0x0f;
  std::uint64_t n = static_cast<unsigned char>(head[1]) & 0x7f;
  std::string ext;
  if (n == 126) {
    if (!read_exact(ext, 2, deadline)) return frame;
    n = (static_cast<std::uint64_t>(static_cast<unsigned char>(ext[0])) << 8) |
        static_cast<unsigned char>(ext[1]);
  } else if (n == 127) {
    if (!read_exact(ext, 8, deadline)) return frame;
    n = 0;
    for (int i = 0; i < 8; ++i) n = (n << 8) | static_cast<unsigned char>(ext[i]);
  }
  if (n > (std::uint64_t{1} << 30)) return frame;
  std::string payload;
  if (!read_exact(payload, static_cast<std::size_t>(n), deadline)) return frame;
  frame.opcode = opcode;
  frame.payload = std::move(payload);
  return frame;
}

int RawWs::read_until_closed(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) return -1;
    const Frame f = read_frame(left);
    if (f.opcode < 0) return Clock::now() >= deadline ? -1 : 0;
    if (f.opcode == 0x8) {
      if (f.payload.size() < 2) return 1005;
      return (static_cast<unsigned char>(f.payload[0]) << 8) |
             static_cast<unsigned char>(f.payload[1]);
    }
  }
}

void RawWs::drop() {
  if (fd_ < 0) return;
  linger l{1, 0};
  ::setsockopt(fd_, SOL_SOCKET, SO_LINGER, &l, sizeof l);
  ::close(fd_);
  fd_ = -1;
}

int check_frame(const std::string& glb) {
  const protocol::DecodedFrame frame = protocol::decode_frame_glb(glb);
  const std::size_t n = frame.positions.size() / 3;
  REQUIRE(n > 0);
  REQUIRE(frame.positions.size() == 3 * n);
  REQUIRE((frame.normals.empty() || frame.normals.size() == 3 * n));  // normals only on request
  REQUIRE(frame.curvature.size() == n);
  REQUIRE(frame.indices.size() % 3 == 0);
  REQUIRE(frame.indices.size() > 0);
  for (std::uint32_t i : frame.indices) REQUIRE(i < n);
  return static_cast<int>(n);
}

nlohmann::json msg(const std::string& type, nlohmann::json fields) {
  fields["protocol"] = 1;
  fields["type"] = type;
  return fields;
}

WsMessage solve_to_done(SessionClient& c, const nlohmann::json& problem,
                        const nlohmann::json& options) {
  c.start(problem, options);
  const std::optional<WsMessage> done = c.wait_type("done");
  REQUIRE(done);
  REQUIRE(done->doc["reason"] == "converged");
  return *done;
}

engine::Mesh export_obj(SessionClient& c) {
  c.send(msg("export", {{"format", "obj"}}));
  const std::optional<WsMessage> r = c.wait_type("export_result");
  REQUIRE(r);
  REQUIRE(r->doc["format"] == "obj");
  REQUIRE(r->doc["encoding"] == "utf8");
  return engine::read_mesh_string(r->doc["data"].get<std::string>(), engine::MeshFormat::Obj,
                                  "export");
}

}  // namespace plateau::test
