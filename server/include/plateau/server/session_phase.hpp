// The session's phases and the one table of their transitions (docs/ARCHITECTURE.md, "Session
// phases"). Session::Impl applies it; the table itself is plain data, tested on its own.
#pragma once
#include <optional>
#include <string>

namespace plateau::server {

/// Where a session is. Idle: no start yet. Solving: a run is live (or about to start). Paused:
/// a run is parked at an observer point, its solver state kept. Held: no run is live and the
/// next one waits for resume or step (a set_* arrived while paused, or a pause after the run
/// ended). Done: the last
/// run ended and done was sent; resume and step continue from its surface. Failed: the last
/// run threw (an error was sent); the surface it started from is kept. Closed: the session is
/// ending and takes no more requests.
enum class Phase { Idle, Solving, Paused, Held, Done, Failed, Closed };

/// A client request, one per message type.
enum class Request { Start, SetControl, SetBoundaries, SetVertices, Pause, Resume, Step, Stop, Export, Ping };

/// What a request does in a phase.
enum class Action {
  Refuse,     ///< bad_state naming the message type and the phase; nothing changes
  Reply,      ///< answered (export, ping); nothing changes
  Replace,    ///< a new problem or surface: a live run ends at this safe point, the next starts
  Park,       ///< the live run stops at this observer point until resume, step or stop
  Continue,   ///< the live or parked run goes on (resume: unbounded; step: for its count)
  Run,        ///< no run is live: a new run starts from the surface held
  Keep,       ///< nothing to do now (pause while paused or held; after the run ended: held)
  EndRun,     ///< stop: the live or parked run ends and done is sent
  EndHeld,    ///< stop while held: done (cancelled) for the run that never started
};

struct Transition {
  Action action = Action::Refuse;
  Phase next = Phase::Idle;  ///< the phase after (Replace: once the change is applied)
  std::string refusal;       ///< Refuse: the error message
};

const char* to_string(Phase phase);    ///< "idle", "solving", ...
const char* to_string(Request request);  ///< the message type: "start", "set_control", ...
std::optional<Request> request_of(const std::string& message_type);

/// The transition table: what `request` does in `phase`, and the phase after it.
Transition transition(Phase phase, Request request);

}  // namespace plateau::server
