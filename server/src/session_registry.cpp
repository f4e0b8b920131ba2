#include "plateau/server/session_registry.hpp"

#include "plateau/protocol/messages.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>

namespace plateau::server {

// WebSocket close code "going away" (RFC 6455 section 7.4.1).
constexpr std::uint16_t kCloseGoingAway = 1001;

SessionRegistry::SessionRegistry(int max_sessions, SessionLimits limits, Metrics& metrics)
    : max_sessions_(std::max(0, max_sessions)), limits_(limits), metrics_(metrics) {}

SessionRegistry::~SessionRegistry() { stop_all(); }

std::shared_ptr<Session> SessionRegistry::create(std::shared_ptr<SessionSink> sink) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_ || static_cast<int>(live_.size() + stopping_.size()) >= max_sessions_) {
    metrics_.sessions_rejected.fetch_add(1, std::memory_order_relaxed);
    return nullptr;
  }
  const std::string id = "s" + std::to_string(next_id_++);
  auto session = std::make_shared<Session>(id, sink, limits_, metrics_);
  live_[id] = Entry{session, std::move(sink), {}, {}};
  metrics_.sessions_opened.fetch_add(1, std::memory_order_relaxed);
  return session;
}

std::shared_ptr<Session> SessionRegistry::find(const std::string& id) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = live_.find(id);
  return it == live_.end() ? nullptr : it->second.session;
}

void SessionRegistry::remove(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = live_.find(id);
  if (it == live_.end()) return;
  it->second.session->request_stop();
  stopping_.push_back(std::move(it->second));
  live_.erase(it);
}

int SessionRegistry::reap(std::chrono::steady_clock::time_point now,
                          std::chrono::duration<double> idle_timeout) {
  std::vector<Entry> idle;
  std::vector<Entry> joining;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (auto it = live_.begin(); it != live_.end();) {
      const Session& s = *it->second.session;
      if (idle_timeout.count() > 0.0 && !s.solving() && now - s.last_activity() > idle_timeout) {
        it->second.session->request_stop();
        idle.push_back(it->second);
        stopping_.push_back(std::move(it->second));
        it = live_.erase(it);
      } else {
        ++it;
      }
    }
    joining = stopping_;
  }
  for (Entry& e : idle) {
    spdlog::info("session {}: idle for {:.0f} s, closing", e.session->id(), idle_timeout.count());
    metrics_.sessions_idle_closed.fetch_add(1, std::memory_order_relaxed);
    e.sink->close(kCloseGoingAway, "idle timeout");
  }
  // Joining waits for a solver to finish its iteration: done without the lock, so new
  // connections are never held up by a large mesh leaving.
  for (Entry& e : joining) e.session->join();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const Entry& e : joining) {
      const auto it = std::find_if(stopping_.begin(), stopping_.end(),
                                   [&](const Entry& s) { return s.session == e.session; });
      if (it != stopping_.end()) {
        spdlog::info("session {}: freed", e.session->id());
        stopping_.erase(it);
      }
    }
  }
  return static_cast<int>(idle.size());
}

int SessionRegistry::going_away(const std::string& message) {
  std::vector<Entry> live;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
    for (const auto& [id, e] : live_) live.push_back(e);
  }
  const std::string text =
      protocol::to_json(protocol::ServerMessage{protocol::EventMessage{
                            protocol::kEventGoingAway, message, {{"reconnect", true}}}})
          .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  for (Entry& e : live) {
    spdlog::info("session {}: told the server is going away", e.session->id());
    e.sink->send_text(text);
    e.sink->close(kCloseGoingAway, "server going away");
  }
  return static_cast<int>(live.size());
}

void SessionRegistry::stop_all() {
  std::vector<Entry> all;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
    for (auto& [id, e] : live_) all.push_back(std::move(e));
    live_.clear();
    for (Entry& e : stopping_) all.push_back(std::move(e));
    stopping_.clear();
  }
  for (Entry& e : all) e.session->request_stop();
  for (Entry& e : all) e.session->join();
}

void SessionRegistry::sample(std::chrono::steady_clock::time_point now) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto& [id, e] : live_) {
    e.iterations.sample(now, e.session->iterations());
    e.frames.sample(now, e.session->frames());
  }
}

std::vector<SessionRate> SessionRegistry::rates(std::chrono::steady_clock::time_point now) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<SessionRate> out;
  out.reserve(live_.size());
  for (const auto& [id, e] : live_) {
    SessionRate r;
    r.id = id;
    r.iterations = e.session->iterations();
    r.frames = e.session->frames();
    r.iterations_per_second = e.iterations.rate(now, r.iterations);
    r.frames_per_second = e.frames.rate(now, r.frames);
    out.push_back(std::move(r));
  }
  return out;
}

int SessionRegistry::active() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(live_.size());
}

int SessionRegistry::stopping() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(stopping_.size());
}

}  // namespace plateau::server
