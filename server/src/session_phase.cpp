#include "plateau/server/session_phase.hpp"

namespace plateau::server {

const char* to_string(Phase phase) {
  switch (phase) {
    case Phase::Idle: return "idle";
    case Phase::Solving: return "solving";
    case Phase::Paused: return "paused";
    case Phase::Held: return "held";
    case Phase::Done: return "done";
    case Phase::Failed: return "failed";
    case Phase::Closed: return "closed";
  }
  return "unknown";
}

const char* to_string(Request request) {
  switch (request) {
    case Request::Start: return "start";
    case Request::SetControl: return "set_control";
    case Request::SetBoundaries: return "set_boundaries";
    case Request::SetVertices: return "set_vertices";
    case Request::Pause: return "pause";
    case Request::Resume: return "resume";
    case Request::Step: return "step";
    case Request::Stop: return "stop";
    case Request::Export: return "export";
    case Request::Ping: return "ping";
  }
  return "unknown";
}

std::optional<Request> request_of(const std::string& type) {
  for (Request r : {Request::Start, Request::SetControl, Request::SetBoundaries,
                    Request::SetVertices, Request::Pause, Request::Resume, Request::Step,
                    Request::Stop, Request::Export, Request::Ping}) {
    if (type == to_string(r)) return r;
  }
  return std::nullopt;
}

namespace {

Transition refuse(Phase phase, Request request, const char* why) {
  return {Action::Refuse, phase,
          std::string(to_string(request)) + " is refused in phase " + to_string(phase) + ": " + why};
}

}  // namespace

Transition transition(Phase phase, Request request) {
  if (request == Request::Ping) return {Action::Reply, phase, {}};
  if (phase == Phase::Closed) return refuse(phase, request, "the session is closing");
  if (phase == Phase::Idle) {
    if (request == Request::Start) return {Action::Replace, Phase::Solving, {}};
    return refuse(phase, request, "it needs a session that was started (send start first)");
  }
  const bool live = phase == Phase::Solving || phase == Phase::Paused;
  switch (request) {
    case Request::Start:
      // A new problem runs at once, paused or not.
      return {Action::Replace, Phase::Solving, {}};
    case Request::SetControl:
    case Request::SetBoundaries:
    case Request::SetVertices:
      // A change while paused is held until resume or step.
      return {Action::Replace,
              phase == Phase::Paused || phase == Phase::Held ? Phase::Held : Phase::Solving, {}};
    case Request::Pause:
      if (phase == Phase::Solving) return {Action::Park, Phase::Paused, {}};
      // After the run ended, a pause holds the next run (a set_* then waits for resume).
      if (phase == Phase::Done || phase == Phase::Failed) return {Action::Keep, Phase::Held, {}};
      return {Action::Keep, phase, {}};
    case Request::Resume:
    case Request::Step:
      return {live ? Action::Continue : Action::Run, Phase::Solving, {}};
    case Request::Stop:
      if (live) return {Action::EndRun, Phase::Done, {}};
      if (phase == Phase::Held) return {Action::EndHeld, Phase::Done, {}};
      return refuse(phase, request, "nothing is running (the run has ended)");
    case Request::Export:
      return {Action::Reply, phase, {}};
    case Request::Ping:
      break;
  }
  return {Action::Reply, phase, {}};
}

}  // namespace plateau::server
