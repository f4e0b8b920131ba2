#include "plateau/server/metrics.hpp"

#include <cstdio>
#include <sstream>

namespace plateau::server {

void Metrics::sample(Clock::time_point now) {
  std::lock_guard<std::mutex> lock(mutex_);
  samples_[next_] = {now, solver_iterations.load(std::memory_order_relaxed)};
  next_ = (next_ + 1) % kSamples;
  if (count_ < kSamples) ++count_;
}

double Metrics::iterations_per_second(Clock::time_point now) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (count_ < 2) return 0.0;
  // Oldest sample in the ring against the live counter: a rate over the whole window, which
  // smooths the per-second jitter of solver rounds and flip passes.
  const std::size_t oldest = count_ < kSamples ? 0 : next_;
  const Sample& s = samples_[oldest];
  const double dt = std::chrono::duration<double>(now - s.time).count();
  if (!(dt > 0.0)) return 0.0;
  const std::uint64_t total = solver_iterations.load(std::memory_order_relaxed);
  return static_cast<double>(total - s.iterations) / dt;
}

void RateWindow::sample(Clock::time_point now, std::uint64_t value) {
  samples_[next_] = {now, value};
  next_ = (next_ + 1) % kSamples;
  if (count_ < kSamples) ++count_;
}

double RateWindow::rate(Clock::time_point now, std::uint64_t value) const {
  if (count_ == 0) return 0.0;
  const auto& [time, old] = samples_[count_ < kSamples ? 0 : next_];
  const double dt = std::chrono::duration<double>(now - time).count();
  if (!(dt > 0.0) || value < old) return 0.0;
  return static_cast<double>(value - old) / dt;
}

namespace {

std::string label_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}

void metric(std::ostringstream& os, const char* name, const char* type, const char* help) {
  os << "# HELP " << name << ' ' << help << "\n# TYPE " << name << ' ' << type << '\n';
}

std::string number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace

std::string render_prometheus(const Metrics& m, const MetricsGauges& g,
                              const std::string& version) {
  std::ostringstream os;
  const auto counter = [&](const char* name, const char* help,
                           const std::atomic<std::uint64_t>& value) {
    metric(os, name, "counter", help);
    os << name << ' ' << value.load(std::memory_order_relaxed) << '\n';
  };
  const auto gauge = [&](const char* name, const char* help, double value) {
    metric(os, name, "gauge", help);
    os << name << ' ' << number(value) << '\n';
  };

  metric(os, "plateau_build_info", "gauge", "Version of the running server.");
  os << "plateau_build_info{version=\"" << version << "\"} 1\n";
  gauge("plateau_sessions", "WebSocket sessions holding an engine thread (active or stopping).",
        g.sessions);
  gauge("plateau_sessions_stopping", "Sessions whose client left and whose threads are joining.",
        g.sessions_stopping);
  gauge("plateau_sessions_max", "Cap on concurrent sessions (--max-sessions).", g.max_sessions);
  counter("plateau_sessions_opened_total", "Sessions accepted.", m.sessions_opened);
  counter("plateau_sessions_rejected_total", "Connections refused: session cap or Origin.",
          m.sessions_rejected);
  counter("plateau_sessions_idle_closed_total", "Sessions closed by the idle timeout.",
          m.sessions_idle_closed);
  counter("plateau_ws_messages_received_total", "Client messages received over WebSocket.",
          m.ws_messages_received);
  counter("plateau_frames_sent_total", "Mesh frames sent to session clients.", m.frames_sent);
  counter("plateau_frames_skipped_total",
          "Frames replaced in a session mailbox by a newer one before they could be sent.",
          m.frames_skipped);
  counter("plateau_frame_bytes_sent_total", "Bytes of mesh frames sent.", m.frame_bytes_sent);

  metric(os, "plateau_jobs", "gauge", "Batch jobs by state.");
  for (const auto& [state, count] : g.jobs_by_state) {
    os << "plateau_jobs{state=\"" << state << "\"} " << count << '\n';
  }
  gauge("plateau_jobs_queue_max", "Cap on queued jobs (--max-queued-jobs).", g.max_queued_jobs);
  gauge("plateau_job_workers", "Worker threads running batch jobs (--workers).", g.workers);
  gauge("plateau_orphan_results", "Result files in DATA/results of no job row, found at start.",
        g.orphan_results);
  gauge("plateau_unsaved_jobs",
        "Finished jobs the job database could not record (storage fault), held in memory.",
        g.unsaved_jobs);
  counter("plateau_jobs_submitted_total", "Jobs accepted by POST /api/v1/jobs.", m.jobs_submitted);
  counter("plateau_jobs_rejected_total", "Jobs refused with 429 because the queue was full.",
          m.jobs_rejected);

  counter("plateau_solver_iterations_total", "L-BFGS iterations over all sessions and jobs.",
          m.solver_iterations);
  gauge("plateau_solver_iterations_per_second",
        "Solver iterations per second over all sessions and jobs, last ~10 s.",
        m.iterations_per_second(Metrics::Clock::now()));
  metric(os, "plateau_session_iterations_per_second", "gauge",
         "Solver iterations per second of each live session, last ~5 s.");
  for (const SessionRate& r : g.session_rates) {
    os << "plateau_session_iterations_per_second{session=\"" << label_escape(r.id) << "\"} "
       << number(r.iterations_per_second) << '\n';
  }
  metric(os, "plateau_session_frames_per_second", "gauge",
         "Frames sent per second to each live session's client, last ~5 s.");
  for (const SessionRate& r : g.session_rates) {
    os << "plateau_session_frames_per_second{session=\"" << label_escape(r.id) << "\"} "
       << number(r.frames_per_second) << '\n';
  }
  metric(os, "plateau_session_iterations_total", "counter", "Solver iterations of each live session.");
  for (const SessionRate& r : g.session_rates) {
    os << "plateau_session_iterations_total{session=\"" << label_escape(r.id) << "\"} "
       << r.iterations << '\n';
  }
  metric(os, "plateau_session_frames_total", "counter", "Frames sent to each live session's client.");
  for (const SessionRate& r : g.session_rates) {
    os << "plateau_session_frames_total{session=\"" << label_escape(r.id) << "\"} " << r.frames
       << '\n';
  }
  if (g.scheduler.present) {
    gauge("plateau_engine_slots", "Engine slots: solver threads that may iterate at once (cores).",
          g.scheduler.slots);
    gauge("plateau_engine_threads", "Solver threads iterating now, extra OpenMP threads included.",
          g.scheduler.threads_in_use);
    gauge("plateau_engine_threads_peak", "The most solver threads ever iterating at once.",
          g.scheduler.threads_peak);
    metric(os, "plateau_engine_waiting", "gauge", "Solver threads waiting for an engine slot.");
    os << "plateau_engine_waiting{priority=\"frame\"} " << g.scheduler.waiting_frames << '\n';
    os << "plateau_engine_waiting{priority=\"interactive\"} " << g.scheduler.waiting_interactive
       << '\n';
    os << "plateau_engine_waiting{priority=\"batch\"} " << g.scheduler.waiting_batch << '\n';
    metric(os, "plateau_engine_handoffs_total", "counter",
           "Engine slots passed on to a waiting solver at the end of a time slice.");
    os << "plateau_engine_handoffs_total " << g.scheduler.handoffs << '\n';
  }
  counter("plateau_http_requests_total", "HTTP requests answered.", m.http_requests);
  return os.str();
}

}  // namespace plateau::server
