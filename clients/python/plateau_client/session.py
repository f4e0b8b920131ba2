"""Live sessions over WebSocket behind a synchronous API.

Debian 12's python3-websockets (10.4) has only an asyncio client, so each Session runs its own
event loop on a background thread: a reader task puts every message the server sends into an
inbox, and the synchronous methods send through the loop and wait on the inbox.

    with client.session(problem) as s:
        for msg in s:                        # Message (a dict) or Frame, in arrival order
            if msg.type == "frame":
                print(msg.vertex_count, msg.status["area"])
            elif msg.type == "done":
                break
"""

from __future__ import annotations

import asyncio
import base64
import collections
import json
import threading
import time
from typing import Any, Callable, Deque, Dict, List, Optional, Union

import websockets
import websockets.exceptions

from .client import ProblemLike, load_problem
from .errors import SessionError, TransportError
from .glb import Mesh, decode_glb

PROTOCOL = 1
EXPORT_FORMATS = ("glb", "obj", "off", "ply", "stl")


class Message(dict):
    """A JSON message from the server (status, event, error, done, export_result)."""

    @property
    def type(self) -> str:
        return self.get("type", "")


class Frame:
    """A binary frame: the surface as a .glb, paired with the status message sent before it.

    positions, faces, curvature -- the decoded arrays (numpy when installed; plain glb frames
    only); mesh -- the decoded Mesh; data -- the raw .glb bytes."""

    type = "frame"

    def __init__(self, data: bytes, status: Optional[Message]) -> None:
        self.data = data
        self.status = status
        self._mesh: Optional[Mesh] = None

    @property
    def mesh(self) -> Mesh:
        if self._mesh is None:
            self._mesh = decode_glb(self.data)
        return self._mesh

    @property
    def positions(self):
        return self.mesh.positions

    @property
    def faces(self):
        return self.mesh.faces

    @property
    def curvature(self):
        return self.mesh.curvature

    @property
    def normals(self):
        return self.mesh.normals

    @property
    def extras(self) -> Dict[str, Any]:
        return self.mesh.extras

    @property
    def vertex_count(self) -> int:
        return self.mesh.vertex_count

    @property
    def face_count(self) -> int:
        return self.mesh.face_count

    def __repr__(self) -> str:
        it = self.status.get("iteration") if self.status else None
        return f"Frame({len(self.data)} bytes, iteration {it})"


Item = Union[Message, Frame]


class Session:
    """One live session: one solver on the server, driven by messages. Use client.session()."""

    def __init__(self, url: str, *, timeout: float = 60.0, raise_errors: bool = True) -> None:
        self.url = url
        self.timeout = timeout
        self.raise_errors = raise_errors
        self.default_options: Dict[str, Any] = {}
        self.last_status: Optional[Message] = None
        self._inbox: Deque[Item] = collections.deque()
        self._cond = threading.Condition()
        self._closed: Optional[str] = None
        self._reader_status: Optional[Message] = None
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever,
                                        name="plateau-session", daemon=True)
        self._thread.start()
        try:
            self._ws = self._call(self._connect(), timeout + 5)
        except BaseException as e:
            self._stop_loop()
            if isinstance(e, (OSError, asyncio.TimeoutError, websockets.exceptions.WebSocketException)):
                raise TransportError(f"cannot open a session at {url}: {e}") from None
            raise
        self._reader = asyncio.run_coroutine_threadsafe(self._read(), self._loop)

    # -- plumbing ----------------------------------------------------------------------------

    async def _connect(self):
        # No size limit on messages: frames and exports can be large.
        return await websockets.connect(self.url, max_size=None, open_timeout=self.timeout)

    def _call(self, coroutine, timeout: Optional[float] = None):
        future = asyncio.run_coroutine_threadsafe(coroutine, self._loop)
        return future.result(self.timeout if timeout is None else timeout)

    async def _read(self) -> None:
        reason = "the connection closed"
        try:
            async for raw in self._ws:
                if isinstance(raw, bytes):
                    item: Item = Frame(raw, self._reader_status)
                else:
                    try:
                        item = Message(json.loads(raw))
                    except json.JSONDecodeError:
                        item = Message({"type": "invalid", "text": raw})
                    if item.type == "status":
                        self._reader_status = item
                with self._cond:
                    self._inbox.append(item)
                    self._cond.notify_all()
        except websockets.exceptions.ConnectionClosed:
            pass
        except Exception as e:  # a broken connection ends the session like a close
            reason = f"the connection failed: {e}"
        finally:
            code = getattr(self._ws, "close_code", None)
            why = getattr(self._ws, "close_reason", "") or ""
            if code is not None:
                reason = f"{reason} (code {code}{': ' + why if why else ''})"
            with self._cond:
                self._closed = reason
                self._cond.notify_all()

    def _stop_loop(self) -> None:
        if self._loop.is_running():
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5)
        if not self._loop.is_running():
            self._loop.close()

    def send(self, message: Dict[str, Any]) -> None:
        """Sends one client message ({"type": ..., ...}; the protocol version is added)."""
        body = dict(message)
        body.setdefault("protocol", PROTOCOL)
        if self._closed is not None:
            raise SessionError("closed", f"the session is closed: {self._closed}", "")
        try:
            self._call(self._ws.send(json.dumps(body)))
        except websockets.exceptions.ConnectionClosed as e:
            raise SessionError("closed", f"the session is closed: {e}", "") from None

    # -- receiving ---------------------------------------------------------------------------

    def __iter__(self) -> "Session":
        return self

    def __next__(self) -> Item:
        return self.next()

    def next(self, timeout: Optional[float] = None) -> Item:
        """The next message or frame. StopIteration once the connection has closed and nothing
        is left; TimeoutError after timeout (default: the session's) seconds of silence; an
        error message raises SessionError (with its pointer) when raise_errors is set."""
        wait = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + wait
        with self._cond:
            while not self._inbox and self._closed is None:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"no message from the session in {wait} s")
                self._cond.wait(left)
            if not self._inbox:
                raise StopIteration
            item = self._inbox.popleft()
        if isinstance(item, Message) and item.type == "status":
            self.last_status = item
        if self.raise_errors and isinstance(item, Message) and item.type == "error":
            raise SessionError(str(item.get("code", "error")), str(item.get("message", "")),
                               str(item.get("pointer", "")))
        return item

    def wait_for(self, kind: Union[str, Callable[[Item], bool]], timeout: Optional[float] = None,
                 on_item: Optional[Callable[[Item], None]] = None) -> Item:
        """Consumes messages until one of type `kind` (or one the predicate accepts) arrives and
        returns it; on_item sees every item consumed on the way, that one included."""
        accept = kind if callable(kind) else (lambda item: item.type == kind)
        wait = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + wait
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no {kind} message from the session in {wait} s")
            try:
                item = self.next(timeout=left)
            except StopIteration:
                raise SessionError("closed", f"the session closed before a {kind} message: "
                                   f"{self._closed}", "") from None
            if on_item is not None:
                on_item(item)
            if accept(item):
                return item

    def wait_done(self, timeout: Optional[float] = None,
                  on_item: Optional[Callable[[Item], None]] = None) -> Message:
        """Consumes messages until the run's done message (reason and report) and returns it."""
        return self.wait_for("done", timeout, on_item)

    # -- commands ----------------------------------------------------------------------------

    def start(self, problem: ProblemLike, *, frame_format: Optional[str] = None,
              max_frame_rate: Optional[float] = None, normals: Optional[bool] = None) -> None:
        """Starts (or restarts) the solver on a problem. normals=True asks for vertex normals in
        the frames (the server leaves them out otherwise)."""
        options: Dict[str, Any] = {}
        frame_format = frame_format or self.default_options.get("frame_format") or "glb"
        if frame_format not in ("glb", "draco"):
            raise ValueError("frame_format must be 'glb' or 'draco'")
        options["frame_format"] = frame_format
        rate = max_frame_rate if max_frame_rate is not None else self.default_options.get("max_frame_rate")
        if rate is not None:
            options["max_frame_rate"] = rate
        if normals is None:
            normals = self.default_options.get("normals")
        if normals:
            options["normals"] = True
        self.send({"type": "start", "problem": load_problem(problem), "options": options})

    def set_control(self, control: Optional[Dict[str, Any]] = None, *, t: Any = None,
                    pressure: Optional[float] = None, volume: Optional[float] = None,
                    bodies: Optional[List[Dict[str, float]]] = None,
                    cables: Optional[List[float]] = None) -> None:
        """Continues from the current surface under new controls: set_control({"volume": 5})
        or set_control(volume=5), t=... (a number or "auto"), pressure=...; a cluster's
        bodies=[{"volume": 1.2}, {"pressure": 3}] (one per body) and cable lengths
        cables=[1.4] (one per cable), alone or with a film's control."""
        given = {k: v for k, v in (("t", t), ("pressure", pressure), ("volume", volume))
                 if v is not None}
        if control is not None and given:
            raise ValueError("give control or one keyword, not both")
        if control is None and given:
            if len(given) != 1:
                raise ValueError("give one of control, t, pressure or volume")
            control = given
        message: Dict[str, Any] = {"type": "set_control"}
        if control is not None:
            message["control"] = control
        if bodies is not None:
            message["bodies"] = list(bodies)
        if cables is not None:
            message["cables"] = [{"length": float(length)} for length in cables]
        if len(message) == 1:
            raise ValueError("give a control (control, t, pressure or volume), bodies or cables")
        self.send(message)

    def set_boundaries(self, boundaries: List[Dict[str, Any]], warm_start: bool = True) -> None:
        """Moves the boundary curves (circles and closed polylines); the surface follows them
        (warm_start) or is rebuilt."""
        self.send({"type": "set_boundaries", "boundaries": boundaries, "warm_start": warm_start})

    def set_vertices(self, vertices: int) -> None:
        """A new initial surface with this many vertices."""
        self.send({"type": "set_vertices", "vertices": int(vertices)})

    def pause(self) -> None:
        self.send({"type": "pause"})

    def resume(self) -> None:
        self.send({"type": "resume"})

    def step(self, count: int = 1) -> None:
        """Runs count iterations, then pauses."""
        self.send({"type": "step", "count": int(count)})

    def stop(self) -> None:
        """Ends the run (answered by done)."""
        self.send({"type": "stop"})

    def export(self, format: str = "obj", timeout: Optional[float] = None) -> Union[bytes, str]:
        """The live surface as a file: str for obj/off/ply, bytes for glb/stl. Messages that
        arrive meanwhile stay queued for the iterator."""
        if format not in EXPORT_FORMATS:
            raise ValueError(f"format must be one of {', '.join(EXPORT_FORMATS)}")
        self.send({"type": "export", "format": format})
        wait = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + wait
        with self._cond:
            while True:
                for item in self._inbox:
                    if isinstance(item, Message) and item.type == "export_result":
                        self._inbox.remove(item)
                        data = item.get("data", "")
                        if item.get("encoding") == "base64":
                            return base64.b64decode(data)
                        return data
                    if (self.raise_errors and isinstance(item, Message) and item.type == "error"
                            and "export" in str(item.get("message", ""))):
                        self._inbox.remove(item)
                        raise SessionError(str(item.get("code")), str(item.get("message", "")),
                                           str(item.get("pointer", "")))
                if self._closed is not None:
                    raise SessionError("closed", f"the session closed before the export: "
                                       f"{self._closed}", "")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"no export_result in {wait} s")
                self._cond.wait(left)

    # -- lifetime ----------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        return self._closed is not None

    def close(self) -> None:
        """Closes the connection (the server frees the session) and the background loop."""
        if not self._loop.is_closed():
            try:
                if self._closed is None:
                    self._call(self._ws.close(), 10)
                self._reader.result(10)
            except Exception:
                pass
            self._stop_loop()

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
