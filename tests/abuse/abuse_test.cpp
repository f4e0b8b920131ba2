// The standing abuse suite: a real `plateau serve` process on loopback, tried as an attacker
// and a careless client would try it. Every loop is bounded, memory is the server's VmRSS /
// VmHWM from /proc/PID/status, and /healthz is probed while slow clients and floods run.
// Each case prints what it measured ("abuse: ..." lines) so the figures can be quoted.
#include "server/server_harness.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>
#include <vector>

namespace {

using namespace plateau::test;
using nlohmann::json;
namespace fs = std::filesystem;

constexpr long kMiB = 1024;  // /proc reports kB

// ---------------------------------------------------------------------------------------------
// The server under test: `plateau serve` on free ports, its log in the temp dir.

class ServeProcess {
 public:
  ServeProcess(const TempDir& dir, const std::vector<std::string>& extra = {}) : dir_(dir) {
    fs::create_directories(dir / "web");
    std::vector<std::string> args = {PLATEAU_BINARY, "serve", "--port", "0", "--ws-port", "0",
                                     "--data", (dir / "data").string(), "--web",
                                     (dir / "web").string()};
    args.insert(args.end(), extra.begin(), extra.end());
    log_path_ = dir / "serve.log";
    pid_ = ::fork();
    REQUIRE(pid_ >= 0);
    if (pid_ == 0) {
      const int log = ::open(log_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int null = ::open("/dev/null", O_RDWR);
      ::dup2(log, 2);
      ::dup2(null, 1);
      ::dup2(null, 0);
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    static const std::regex ready(R"(http://[^ ]+:(\d+)/ and ws://[^ ]+:(\d+)/)");
    std::smatch m;
    const bool up = wait_until(
        [&] {
          const std::string text = log();
          return std::regex_search(text, m, ready);
        },
        std::chrono::milliseconds(20000));
    REQUIRE_MESSAGE(up, "plateau serve did not start:\n" << log());
    http_port = std::stoi(m[1]);
    ws_port = std::stoi(m[2]);
  }

  ~ServeProcess() {
    ::kill(pid_, SIGTERM);
    for (int i = 0; i < 200; ++i) {
      if (::waitpid(pid_, nullptr, WNOHANG) == pid_) return;
      std::this_thread::sleep_for(50ms);
    }
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }

  std::string log() const { return read_file(log_path_); }

  // A field of /proc/PID/status in kB (VmRSS, VmHWM).
  long status_kb(const std::string& field) const {
    std::ifstream in("/proc/" + std::to_string(pid_) + "/status");
    for (std::string line; std::getline(in, line);) {
      if (line.rfind(field + ":", 0) == 0) return std::stol(line.substr(field.size() + 1));
    }
    FAIL("no " << field << " in /proc/" << pid_ << "/status");
    return 0;
  }
  long rss_kb() const { return status_kb("VmRSS"); }
  long hwm_kb() const { return status_kb("VmHWM"); }
  // Resets VmHWM to the current RSS (Linux clear_refs 5); false when the kernel refuses.
  bool reset_hwm() const {
    std::ofstream out("/proc/" + std::to_string(pid_) + "/clear_refs");
    out << "5";
    out.flush();
    return static_cast<bool>(out);
  }
  // User + system CPU seconds used so far.
  double cpu_seconds() const {
    std::ifstream in("/proc/" + std::to_string(pid_) + "/stat");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::istringstream rest(text.substr(text.rfind(')') + 2));
    std::vector<std::string> f;
    for (std::string s; rest >> s;) f.push_back(s);
    REQUIRE(f.size() > 13);
    return (std::stod(f[11]) + std::stod(f[12])) / static_cast<double>(::sysconf(_SC_CLK_TCK));
  }
  pid_t pid() const { return pid_; }

  int http_port = 0;
  int ws_port = 0;

 private:
  const TempDir& dir_;
  fs::path log_path_;
  pid_t pid_ = -1;
};

// Samples the server's VmRSS every 10 ms on a thread of its own; the largest value seen.
class RssSampler {
 public:
  explicit RssSampler(const ServeProcess& p) : p_(p), max_(p.rss_kb()) {
    thread_ = std::thread([this] {
      while (!stop_.load()) {
        max_.store(std::max(max_.load(), p_.rss_kb()));
        std::this_thread::sleep_for(10ms);
      }
    });
  }
  ~RssSampler() { stop(); }
  long stop() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
    return max_.load();
  }

 private:
  const ServeProcess& p_;
  std::atomic<long> max_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// ---------------------------------------------------------------------------------------------
// Raw sockets: requests exactly as written, with deadlines.

int connect_to(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  REQUIRE(fd >= 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

bool send_all(int fd, const std::string& bytes, Clock::time_point deadline) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    pollfd p{fd, POLLOUT, 0};
    const int wait = static_cast<int>(std::max<long>(
        0, std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count()));
    if (::poll(&p, 1, wait) <= 0) return false;
    const ssize_t n = ::send(fd, bytes.data() + done, bytes.size() - done,
                             MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

struct RawResponse {
  int status = 0;  // 0: none
  std::string head;
  std::string body;
  std::size_t bytes = 0;  // everything received
  bool reset = false;     // ECONNRESET or EPIPE
};

// Reads one response (Content-Length bodies, or until the server closes).
RawResponse read_response(int fd, std::chrono::milliseconds timeout) {
  RawResponse r;
  std::string in;
  const Clock::time_point deadline = Clock::now() + timeout;
  std::size_t need = std::string::npos;
  while (Clock::now() < deadline) {
    if (need == std::string::npos) {
      const std::size_t end = in.find("\r\n\r\n");
      if (end != std::string::npos) {
        r.head = in.substr(0, end);
        std::smatch m;
        static const std::regex length(R"(\r\ncontent-length: *(\d+))", std::regex::icase);
        if (std::regex_search(r.head, m, length)) need = end + 4 + std::stoul(m[1]);
        if (r.head.rfind("HTTP/1.1 100", 0) == 0) {
          in.erase(0, end + 4);
          r.head.clear();
          continue;
        }
      }
    }
    if (need != std::string::npos && in.size() >= need) break;
    pollfd p{fd, POLLIN, 0};
    const int wait = static_cast<int>(std::max<long>(
        0, std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count()));
    if (::poll(&p, 1, wait) <= 0) break;
    char buf[65536];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      r.reset = errno == ECONNRESET;
      break;
    }
    if (n == 0) break;
    in.append(buf, static_cast<std::size_t>(n));
    r.bytes += static_cast<std::size_t>(n);
  }
  const std::size_t end = in.find("\r\n\r\n");
  if (end != std::string::npos) {
    r.head = in.substr(0, end);
    r.body = in.substr(end + 4, need == std::string::npos ? std::string::npos : need - end - 4);
    if (r.head.rfind("HTTP/1.", 0) == 0 && r.head.size() > 12) r.status = std::stoi(r.head.substr(9, 3));
  }
  return r;
}

RawResponse raw_request(int port, const std::string& request,
                        std::chrono::milliseconds timeout = 10s) {
  const int fd = connect_to(port);
  if (fd < 0) return {};
  RawResponse r;
  if (send_all(fd, request, Clock::now() + timeout)) {
    r = read_response(fd, timeout);
  } else {
    r.reset = true;
  }
  ::close(fd);
  return r;
}

std::string get(const std::string& path, const std::string& extra_headers = "") {
  return "GET " + path + " HTTP/1.1\r\nHost: 127.0.0.1\r\n" + extra_headers +
         "Connection: close\r\n\r\n";
}

// /healthz answered 200, and how long it took (ms); -1 when it was not answered in `timeout`.
double probe_healthz(int port, std::chrono::milliseconds timeout = 2s) {
  const Clock::time_point t0 = Clock::now();
  const RawResponse r = raw_request(port, get("/healthz"), timeout);
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return r.status == 200 ? ms : -1;
}

// Probes /healthz every 250 ms on a thread until stopped: the worst latency and the failures.
class HealthProber {
 public:
  explicit HealthProber(int port) {
    thread_ = std::thread([this, port] {
      while (!stop_.load()) {
        const double ms = probe_healthz(port);
        std::lock_guard<std::mutex> lock(mutex_);
        ++probes_;
        if (ms < 0 || ms > 2000) ++failures_;
        worst_ = std::max(worst_, ms < 0 ? 2000.0 : ms);
        for (int i = 0; i < 5 && !stop_.load(); ++i) std::this_thread::sleep_for(50ms);
      }
    });
  }
  ~HealthProber() { stop(); }
  void stop() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
  }
  int probes() {
    std::lock_guard<std::mutex> lock(mutex_);
    return probes_;
  }
  int failures() {
    std::lock_guard<std::mutex> lock(mutex_);
    return failures_;
  }
  double worst_ms() {
    std::lock_guard<std::mutex> lock(mutex_);
    return worst_;
  }

 private:
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  int probes_ = 0;
  int failures_ = 0;
  double worst_ = 0;
};

// A job that ran to its end; its id.
std::string finished_job(int port) {
  const RawResponse r = raw_request(
      port, [] {
        const std::string body = catenoid_problem(200).dump();
        return "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
               "Content-Length: " + std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" +
               body;
      }());
  REQUIRE(r.status == 202);
  const std::string id = json::parse(r.body)["id"];
  REQUIRE(wait_until([&] {
    const json j = json::parse(raw_request(port, get("/api/v1/jobs/" + id)).body);
    return j["state"] == "done";
  }));
  return id;
}

// A client WebSocket frame (masked).
std::string ws_frame(int opcode, const std::string& payload) {
  std::string f;
  f += static_cast<char>(0x80 | opcode);
  const std::size_t n = payload.size();
  if (n < 126) {
    f += static_cast<char>(0x80 | n);
  } else {
    f += static_cast<char>(0x80 | 126);
    f += static_cast<char>((n >> 8) & 0xff);
    f += static_cast<char>(n & 0xff);
  }
  const char mask[4] = {0x11, 0x22, 0x33, 0x44};
  f.append(mask, 4);
  for (std::size_t i = 0; i < n; ++i) f += static_cast<char>(payload[i] ^ mask[i % 4]);
  return f;
}

// Opens a WebSocket on `port` and reads the handshake response head; the fd (-1 on failure)
// and the status.
int ws_open(int port, int& status, const std::string& extra_headers = "") {
  const int fd = connect_to(port);
  REQUIRE(fd >= 0);
  const std::string hs =
      "GET / HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) +
      "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
      "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n" +
      extra_headers + "\r\n";
  REQUIRE(send_all(fd, hs, Clock::now() + 5s));
  std::string head;
  const Clock::time_point deadline = Clock::now() + 10s;
  while (head.find("\r\n\r\n") == std::string::npos && Clock::now() < deadline) {
    char c;
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    if (::recv(fd, &c, 1, 0) != 1) break;
    head += c;
  }
  status = head.size() > 12 ? std::stoi(head.substr(9, 3)) : 0;
  return fd;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

TEST_CASE("abuse: many overlapping ranges cost one body at most, for static files and results") {
  TempDir dir;
  ServeProcess server(dir);
  // A 1 MiB static file (deterministic bytes).
  std::string file(1 << 20, '\0');
  for (std::size_t i = 0; i < file.size(); ++i) file[i] = static_cast<char>('a' + i % 26);
  write_file(dir / "web" / "big.bin", file);
  const std::string id = finished_job(server.http_port);
  const std::string result = "/api/v1/jobs/" + id + "/result?format=obj";
  const RawResponse whole = raw_request(server.http_port, get(result));
  REQUIRE(whole.status == 200);
  const std::size_t result_size = whole.body.size();
  REQUIRE(result_size > 1000);

  std::string ranges = "bytes=0-";
  for (int i = 1; i < 30; ++i) ranges += ",0-";
  for (const auto& [path, size] : {std::pair<std::string, std::size_t>{"/big.bin", file.size()},
                                   {result, result_size}}) {
    CAPTURE(path);
    const RawResponse r = raw_request(server.http_port, get(path, "Range: " + ranges + "\r\n"));
    std::printf("abuse: 30 overlapping ranges on %s (%zu B): status %d, body %zu B, %zu B on "
                "the wire\n",
                path.c_str(), size, r.status, r.body.size(), r.bytes);
    CHECK((r.status == 200 || r.status == 416));
    CHECK(r.body.size() <= size);
    CHECK(r.bytes <= size + 1024);
    const RawResponse twice = raw_request(
        server.http_port, get(path, "Range: bytes=0-9\r\nRange: bytes=0-19\r\n"));
    CHECK(twice.body.size() <= size);
    // One range is still served as one (static files; results are sent whole).
    const RawResponse one = raw_request(server.http_port, get(path, "Range: bytes=10-19\r\n"));
    if (path == "/big.bin") {
      CHECK(one.status == 206);
      CHECK(one.body == file.substr(10, 10));
    } else {
      CHECK(one.body.size() <= size);
    }
  }
}

TEST_CASE("abuse: a 64 MB chunked POST is refused while it streams, without buffering it") {
  TempDir dir;
  ServeProcess server(dir);
  const long rss0 = server.rss_kb();
  const bool hwm_reset = server.reset_hwm();
  RssSampler sampler(server);
  const int fd = connect_to(server.http_port);
  REQUIRE(fd >= 0);
  REQUIRE(send_all(fd,
                   "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: "
                   "application/json\r\nTransfer-Encoding: chunked\r\n\r\n",
                   Clock::now() + 5s));
  // 64 MiB in 64 KiB chunks; the server may refuse (and close) long before the end.
  const std::string chunk = "10000\r\n" + std::string(65536, ' ') + "\r\n";
  std::size_t sent = 0;
  const Clock::time_point deadline = Clock::now() + 20s;
  while (sent < (std::size_t{64} << 20) && Clock::now() < deadline) {
    if (!send_all(fd, chunk, Clock::now() + 2s)) break;
    sent += 65536;
  }
  if (sent == (std::size_t{64} << 20)) send_all(fd, "0\r\n\r\n", Clock::now() + 2s);
  const RawResponse r = read_response(fd, 10s);
  ::close(fd);
  const long peak = std::max(sampler.stop(), hwm_reset ? server.hwm_kb() : 0L);
  const double growth = static_cast<double>(peak - rss0) / kMiB;
  std::printf("abuse: 64 MB chunked POST: %.1f MiB sent before the server stopped it, status %d, "
              "peak RSS growth %.1f MiB (%ld -> %ld kB; VmHWM %s)\n",
              static_cast<double>(sent) / (1 << 20), r.status, growth, rss0, peak,
              hwm_reset ? "reset" : "not resettable, sampled");
  CHECK(growth < 48.0);
  // The refusal is a 413 (a client that stops at once reads it; one that keeps sending may
  // see only the close).
  if (r.status != 0) CHECK(r.status == 413);
  // It came once the decoded body passed --max-message-bytes (16 MiB), not at the end: the
  // rest was read and dropped.
  CHECK(server.log().find("refused with 413: the body is larger than 16777216") !=
        std::string::npos);
  CHECK(probe_healthz(server.http_port) >= 0);
}

TEST_CASE("abuse: 64 slow-header clients for 15 s do not starve /healthz") {
  TempDir dir;
  ServeProcess server(dir);
  constexpr int kSlow = 64;
  std::vector<int> fds(kSlow, -1);
  std::vector<Clock::time_point> opened(kSlow);
  int reconnects = 0;
  std::vector<double> lifetimes;  // seconds from connect to the server's 408 / close
  const auto open = [&](int i) {
    fds[i] = connect_to(server.http_port);
    REQUIRE(fds[i] >= 0);
    opened[i] = Clock::now();
    REQUIRE(send_all(fds[i], "GET /healthz HTTP/1.1\r\n", Clock::now() + 2s));
  };
  for (int i = 0; i < kSlow; ++i) open(i);
  HealthProber prober(server.http_port);
  int refused_408 = 0;
  const Clock::time_point end = Clock::now() + 15s;
  int line = 0;
  while (Clock::now() < end) {
    // One header line per connection per second, as the abuse run did (it used 2 s).
    for (int i = 0; i < kSlow; ++i) {
      char buf[512];
      const ssize_t n = ::recv(fds[i], buf, sizeof buf, MSG_DONTWAIT);
      const bool closed = n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK);
      if (n > 0 && std::string(buf, static_cast<std::size_t>(n)).find(" 408 ") != std::string::npos) {
        ++refused_408;
      }
      if (n >= 0 || closed) {
        if (n > 0) {
          // Read on to the close.
          while (::recv(fds[i], buf, sizeof buf, MSG_DONTWAIT) > 0) {
          }
        }
        lifetimes.push_back(std::chrono::duration<double>(Clock::now() - opened[i]).count());
        ::close(fds[i]);
        ++reconnects;
        open(i);
        continue;
      }
      const std::string header = "X-Slow-" + std::to_string(line) + ": 1\r\n";
      send_all(fds[i], header, Clock::now() + 1s);
    }
    ++line;
    std::this_thread::sleep_for(1s);
  }
  prober.stop();
  for (int fd : fds) ::close(fd);
  const double first = lifetimes.empty() ? 0 : *std::min_element(lifetimes.begin(), lifetimes.end());
  std::printf("abuse: 64 slow-header clients for 15 s: /healthz %d probes, %d over 2 s, worst "
              "%.0f ms; %d slow connections ended by the server (%d with 408), the first after "
              "%.1f s\n",
              prober.probes(), prober.failures(), prober.worst_ms(), reconnects, refused_408,
              first);
  CHECK(prober.probes() >= 20);
  CHECK(prober.failures() == 0);
  CHECK(prober.worst_ms() < 2000);
  // The header deadline (10 s) ends every slow connection once.
  CHECK(reconnects >= kSlow);
  CHECK(refused_408 >= kSlow / 2);
  CHECK(first >= 8.0);
}

TEST_CASE("abuse: the HTTP listen backlog is at least 128") {
  TempDir dir;
  ServeProcess server(dir);
  const std::string command = "ss -ltnH 'sport = :" + std::to_string(server.http_port) + "'";
  FILE* p = ::popen(command.c_str(), "r");
  REQUIRE(p);
  char buf[512] = {};
  const std::size_t n = std::fread(buf, 1, sizeof buf - 1, p);
  const int rc = ::pclose(p);
  REQUIRE_MESSAGE(rc == 0, "ss (iproute2, docker/install-deps.sh) failed");
  std::istringstream line(std::string(buf, n));
  std::string state, recv_q;
  long backlog = 0;
  line >> state >> recv_q >> backlog;
  std::printf("abuse: ss -ltn: %s", buf);
  CHECK(state == "LISTEN");
  CHECK(backlog >= 128);
}

TEST_CASE("abuse: 60 concurrent POSTs while 8 sessions keep both cores busy all get an answer") {
  TempDir dir;
  ServeProcess server(dir, {"--max-queued-jobs", "32"});
  std::vector<std::unique_ptr<SessionClient>> sessions;
  json problem = catenoid_problem(4000);
  problem["tolerance"] = 1e-14;  // runs on for the whole case
  for (int i = 0; i < 8; ++i) {
    sessions.push_back(std::make_unique<SessionClient>(
        "ws://127.0.0.1:" + std::to_string(server.ws_port) + "/"));
    sessions.back()->start(problem, {{"max_frame_rate", 2}});
  }
  for (auto& s : sessions) REQUIRE(s->wait_type("status", 30s));
  const double cpu0 = server.cpu_seconds();

  const Clock::time_point t0 = Clock::now();
  std::this_thread::sleep_for(1s);
  const std::string body = catenoid_problem(100).dump();
  const std::string post = "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: "
                           "application/json\r\nContent-Length: " +
                           std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body;
  constexpr int kPosts = 60;
  std::vector<RawResponse> answers(kPosts);
  std::vector<int> connected(kPosts, 0);
  {
    std::vector<std::thread> threads;
    std::atomic<int> ready{0};
    for (int i = 0; i < kPosts; ++i) {
      threads.emplace_back([&, i] {
        ready.fetch_add(1);
        while (ready.load() < kPosts) std::this_thread::yield();
        const int fd = connect_to(server.http_port);
        connected[i] = fd >= 0;
        if (fd < 0) return;
        if (send_all(fd, post, Clock::now() + 30s)) {
          answers[i] = read_response(fd, 30s);
        } else {
          answers[i].reset = true;
        }
        ::close(fd);
      });
    }
    for (std::thread& t : threads) t.join();
  }
  const double busy = (server.cpu_seconds() - cpu0) /
                      std::chrono::duration<double>(Clock::now() - t0).count();
  int accepted = 0, limited = 0, other = 0, resets = 0;
  for (int i = 0; i < kPosts; ++i) {
    if (answers[i].status == 202) ++accepted;
    else if (answers[i].status == 429) ++limited;
    else ++other;
    if (answers[i].reset || !connected[i]) ++resets;
  }
  std::printf("abuse: 60 concurrent POSTs under 8 solving sessions (server at %.2f cores): %d "
              "202, %d 429, %d other, %d resets\n",
              busy, accepted, limited, other, resets);
  CHECK(accepted + limited == kPosts);
  CHECK(resets == 0);
  CHECK(accepted >= 1);
  for (auto& s : sessions) CHECK(s->ws().is_open());
}

TEST_CASE("abuse: a WebSocket client flooding binary frames and never reading is closed") {
  TempDir dir;
  ServeProcess server(dir);
  const long rss0 = server.rss_kb();
  int status = 0;
  const int fd = ws_open(server.ws_port, status);
  REQUIRE(status == 101);
  // From here on the client never reads.
  RssSampler sampler(server);
  HealthProber prober(server.http_port);
  std::string batch;
  for (int i = 0; i < 4096; ++i) batch += ws_frame(0x2, "x");
  const Clock::time_point t0 = Clock::now();
  std::size_t frames = 0;
  std::size_t offset = 0;  // into batch
  bool closed = false;
  double closed_after = -1;
  while (Clock::now() - t0 < 15s) {
    const ssize_t n = ::send(fd, batch.data() + offset, batch.size() - offset,
                             MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n > 0) {
      offset += static_cast<std::size_t>(n);
      if (offset == batch.size()) {
        offset = 0;
        frames += 4096;
      }
      continue;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) {
      pollfd p{fd, POLLOUT, 0};
      ::poll(&p, 1, 100);
      if (!(p.revents & (POLLERR | POLLHUP))) continue;
    }
    closed = true;  // EPIPE, ECONNRESET or a hang-up: the server closed the connection
    closed_after = std::chrono::duration<double>(Clock::now() - t0).count();
    break;
  }
  prober.stop();
  const long peak = sampler.stop();
  ::close(fd);
  const double growth = static_cast<double>(peak - rss0) / kMiB;
  std::printf("abuse: WebSocket flood of 1-byte binary frames, never read: %zu frames sent, "
              "closed %s after %.2f s, peak RSS growth %.1f MiB; /healthz %d probes, worst %.0f "
              "ms\n",
              frames, closed ? "by the server" : "NOT", closed_after, growth, prober.probes(),
              prober.worst_ms());
  CHECK(closed);
  CHECK(closed_after < 5.0);
  CHECK(growth < 64.0);
  CHECK(prober.failures() == 0);
  const std::string log = server.log();
  CHECK(log.find("not reading its messages") != std::string::npos);
}

TEST_CASE("abuse: broken requests get the right refusal and what held before still holds") {
  TempDir dir;
  ServeProcess server(dir);
  const int port = server.http_port;
  write_file(dir / "web" / "index.html", "<!doctype html><title>t</title>");
  write_file(dir / "secret.txt", "root:secret");

  SUBCASE("header limits: too many fields and too large a head give 431") {
    std::string many;
    for (int i = 0; i < 150; ++i) many += "X-" + std::to_string(i) + ": a\r\n";
    CHECK(raw_request(port, get("/healthz", many)).status == 431);
    CHECK(raw_request(port, get("/healthz", "X-Big: " + std::string(20000, 'a') + "\r\n")).status ==
          431);
    CHECK(raw_request(port, get("/" + std::string(9000, 'a'))).status == 414);
  }
  SUBCASE("conflicting or smuggling lengths give 400") {
    const std::string head = "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: "
                             "application/json\r\n";
    CHECK(raw_request(port, head + "Content-Length: 2\r\nContent-Length: 3\r\n\r\n{}x").status ==
          400);
    CHECK(raw_request(port, head + "Content-Length: 2, 3\r\n\r\n{}x").status == 400);
    CHECK(raw_request(port, head + "Content-Length: 2\r\nTransfer-Encoding: chunked\r\n\r\n{}")
              .status == 400);
    CHECK(raw_request(port, head + "Content-Length: -1\r\n\r\n").status == 400);
    CHECK(raw_request(port, head + "Transfer-Encoding: gzip\r\n\r\n").status == 501);
    CHECK(raw_request(port, head + "Transfer-Encoding: chunked\r\n\r\nzz\r\n").status == 400);
    CHECK(raw_request(port, head + "Expect: teapot\r\nContent-Length: 2\r\n\r\n{}").status == 417);
    // A declared body over --max-message-bytes is refused before it is sent.
    CHECK(raw_request(port, head + "Content-Length: 999999999\r\n\r\n").status == 413);
  }
  SUBCASE("a small chunked POST still works, and so does 100-continue") {
    const std::string body = catenoid_problem(100).dump();
    std::string chunked;
    for (std::size_t i = 0; i < body.size(); i += 100) {
      const std::string part = body.substr(i, 100);
      char size[16];
      std::snprintf(size, sizeof size, "%zx", part.size());
      chunked += std::string(size) + "\r\n" + part + "\r\n";
    }
    chunked += "0\r\n\r\n";
    const RawResponse r = raw_request(
        port, "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
              "Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n" + chunked);
    CHECK(r.status == 202);
    const int fd = connect_to(port);
    REQUIRE(send_all(fd,
                     "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: "
                     "application/json\r\nExpect: 100-continue\r\nConnection: close\r\n"
                     "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n",
                     Clock::now() + 5s));
    char buf[64] = {};
    pollfd p{fd, POLLIN, 0};
    REQUIRE(::poll(&p, 1, 5000) == 1);
    const ssize_t n = ::recv(fd, buf, sizeof buf - 1, 0);
    CHECK(std::string(buf, static_cast<std::size_t>(std::max<ssize_t>(n, 0))).rfind("HTTP/1.1 100", 0) == 0);
    REQUIRE(send_all(fd, body, Clock::now() + 5s));
    CHECK(read_response(fd, 10s).status == 202);
    ::close(fd);
  }
  SUBCASE("a foreign Host (DNS rebinding) is refused, on REST and WebSocket alike") {
    const RawResponse r = raw_request(
        port, "GET /api/v1/jobs HTTP/1.1\r\nHost: evil.example:" + std::to_string(port) +
                  "\r\nConnection: close\r\n\r\n");
    CHECK(r.status == 403);
    CHECK(r.body.find("forbidden_host") != std::string::npos);
    CHECK(raw_request(port, "GET /healthz HTTP/1.1\r\nHost: localhost:" + std::to_string(port) +
                                "\r\nConnection: close\r\n\r\n")
              .status == 200);
    // The Origin matching the (foreign) Host no longer passes.
    int status = 0;
    const std::string evil = "evil.example:" + std::to_string(port);
    int fd = ws_open(server.ws_port, status, "Origin: http://" + evil + "\r\n");
    ::close(fd);
    CHECK(status == 403);
    fd = ws_open(server.ws_port, status, "Origin: http://127.0.0.1:" + std::to_string(port) + "\r\n");
    ::close(fd);
    CHECK(status == 101);
    // A page elsewhere may not submit jobs.
    const std::string body = catenoid_problem(100).dump();
    CHECK(raw_request(port, "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nOrigin: "
                            "https://evil.example\r\nContent-Type: application/json\r\n"
                            "Content-Length: " + std::to_string(body.size()) +
                                "\r\nConnection: close\r\n\r\n" + body)
              .status == 403);
  }
  SUBCASE("bad problems are answered with pointers") {
    for (const auto& [text, pointer] : std::vector<std::pair<std::string, std::string>>{
             {R"({"boundaries": 3})", "/boundaries"},
             {R"({"boundaries": [], "vertices": "many"})", "/vertices"},
             {"{", ""}}) {
      CAPTURE(text);
      const RawResponse r = raw_request(
          port, "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: "
                "application/json\r\nContent-Length: " + std::to_string(text.size()) +
                    "\r\nConnection: close\r\n\r\n" + text);
      CHECK(r.status == 400);
      const json e = json::parse(r.body);
      CHECK(e["code"] == "invalid_input");
      if (!pointer.empty()) CHECK(e["pointer"].get<std::string>().rfind(pointer, 0) == 0);
    }
  }
  SUBCASE("bad WebSocket messages are answered with pointers and the session lives on") {
    SessionClient c("ws://127.0.0.1:" + std::to_string(server.ws_port) + "/");
    c.send({{"protocol", 1}, {"type", "warp"}});
    const std::optional<WsMessage> e = c.wait_type("error", 20s);
    REQUIRE(e);
    CHECK(e->doc["pointer"] == "/type");
    c.start(catenoid_problem(100));
    CHECK(c.wait_type("done", 60s));
  }
  SUBCASE("path traversal is refused") {
    for (const char* path : {"/../secret.txt", "/%2e%2e/secret.txt", "/..%2fsecret.txt",
                             "/web/../../secret.txt", "//../secret.txt"}) {
      CAPTURE(path);
      const RawResponse r = raw_request(port, get(path));
      CHECK(r.status >= 400);
      CHECK(r.body.find("root:secret") == std::string::npos);
    }
    CHECK(raw_request(port, get("/index.html")).status == 200);
  }
}
