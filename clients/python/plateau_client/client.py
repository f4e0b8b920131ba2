"""The REST client: batch jobs (submit, wait, result, report, list, cancel) with retries on 429."""

from __future__ import annotations

import json
import os
import random
import socket
import time
import urllib.error
import urllib.parse
import urllib.request
from typing import Any, Callable, Dict, List, Optional, Union

from .errors import ApiError, JobFailed, TransportError

ProblemLike = Union[Dict[str, Any], str, "os.PathLike[str]"]
RESULT_FORMATS = ("glb", "obj", "off", "ply", "stl")
FINISHED_STATES = ("done", "failed", "cancelled")


def load_problem(problem: ProblemLike) -> Dict[str, Any]:
    """A problem as a dict: a dict is returned as is; a path names a JSON problem file."""
    if isinstance(problem, dict):
        return problem
    if isinstance(problem, (str, os.PathLike)):
        with open(problem, encoding="utf-8") as f:
            return json.load(f)
    raise TypeError(f"a problem is a dict or the path of a JSON file, not {type(problem).__name__}")


def _retry_after_seconds(value: Optional[str]) -> Optional[float]:
    """Retry-After in seconds (delta-seconds or an HTTP date), None when absent or unreadable."""
    if not value:
        return None
    value = value.strip()
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        from email.utils import parsedate_to_datetime
        when = parsedate_to_datetime(value)
        return max(0.0, when.timestamp() - time.time())
    except (TypeError, ValueError, IndexError, OverflowError):
        return None


class Client:
    """A client of one Plateau server.

    url          -- the server's HTTP address, e.g. "http://127.0.0.1:8080"
    timeout      -- seconds per HTTP request
    retries      -- how often a request answered 429 (the job queue is full) is retried
    backoff      -- first retry delay in seconds, doubled on each further retry up to max_backoff;
                    a retry never comes sooner than the server's Retry-After
    on_retry     -- optional callback(attempt, delay_seconds, error) called before each retry
    """

    def __init__(self, url: str = "http://127.0.0.1:8080", *, timeout: float = 30.0,
                 retries: int = 8, backoff: float = 0.5, max_backoff: float = 30.0,
                 on_retry: Optional[Callable[[int, float, ApiError], None]] = None,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        parsed = urllib.parse.urlsplit(url)
        if parsed.scheme not in ("http", "https") or not parsed.netloc:
            raise ValueError(f"url must be http://host:port, got {url!r}")
        self.url = url.rstrip("/")
        self.timeout = timeout
        self.retries = retries
        self.backoff = backoff
        self.max_backoff = max_backoff
        self.on_retry = on_retry
        self._sleep = sleep

    # -- HTTP --------------------------------------------------------------------------------

    def request(self, method: str, path: str, *, body: Optional[Any] = None,
                query: Optional[Dict[str, Any]] = None, expect_json: bool = True):
        """One API call with 429 retries. Returns (status, headers, parsed JSON or bytes)."""
        url = self.url + path
        if query:
            query = {k: v for k, v in query.items() if v is not None}
            if query:
                url += "?" + urllib.parse.urlencode(query)
        data = None
        headers = {"Accept": "application/json"}
        if body is not None:
            data = json.dumps(body).encode("utf-8")
            headers["Content-Type"] = "application/json"
        attempt = 0
        while True:
            try:
                return self._once(method, url, data, headers, expect_json)
            except ApiError as e:
                if e.status != 429 or attempt >= self.retries:
                    raise
                delay = min(self.max_backoff, self.backoff * (2 ** attempt))
                delay *= 1.0 + 0.1 * random.random()  # a little jitter spreads many clients
                if e.retry_after is not None:
                    delay = max(delay, e.retry_after)
                attempt += 1
                if self.on_retry is not None:
                    self.on_retry(attempt, delay, e)
                self._sleep(delay)

    def _once(self, method: str, url: str, data: Optional[bytes], headers: Dict[str, str],
              expect_json: bool):
        req = urllib.request.Request(url, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as response:
                payload = response.read()
                status = response.status
                response_headers = dict(response.headers.items())
        except urllib.error.HTTPError as e:
            payload = e.read()
            raise self._api_error(e.code, dict(e.headers.items()), payload) from None
        except (urllib.error.URLError, socket.timeout, ConnectionError) as e:
            reason = getattr(e, "reason", e)
            raise TransportError(f"{method} {url}: {reason}") from None
        if not expect_json:
            return status, response_headers, payload
        if not payload:
            return status, response_headers, None
        try:
            return status, response_headers, json.loads(payload.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise TransportError(f"{method} {url}: the answer is not JSON") from None

    @staticmethod
    def _api_error(status: int, headers: Dict[str, str], payload: bytes) -> ApiError:
        retry_after = None
        for key, value in headers.items():
            if key.lower() == "retry-after":
                retry_after = _retry_after_seconds(value)
        try:
            body = json.loads(payload.decode("utf-8"))
            if isinstance(body, dict) and "code" in body:
                return ApiError(status, str(body.get("code")), str(body.get("message", "")),
                                str(body.get("pointer", "")), retry_after)
        except (UnicodeDecodeError, json.JSONDecodeError):
            pass
        text = payload.decode("utf-8", "replace").strip()[:200]
        return ApiError(status, "http_error", text or f"HTTP {status}", "", retry_after)

    # -- server ------------------------------------------------------------------------------

    def health(self) -> Dict[str, Any]:
        """GET /healthz: {"status": "ok", "version"}."""
        return self.request("GET", "/healthz")[2]

    def config(self) -> Dict[str, Any]:
        """GET /api/v1/config: websocket_url, limits, version, formats."""
        return self.request("GET", "/api/v1/config")[2]

    def openapi(self) -> Dict[str, Any]:
        """GET /api/v1/openapi.json: the OpenAPI 3.1 document."""
        return self.request("GET", "/api/v1/openapi.json")[2]

    # -- jobs --------------------------------------------------------------------------------

    def submit(self, problem: ProblemLike, format: Optional[str] = None) -> "Job":
        """Submits a batch job. format: the result format GET .../result gives by default.

        Raises ApiError (pointer names the bad field, e.g. /boundaries/0/radius; under /problem
        when a format was given) for an invalid problem; retries while the queue is full."""
        doc = load_problem(problem)
        body: Any = doc if format is None else {"problem": doc, "format": format}
        return Job(self, self.request("POST", "/api/v1/jobs", body=body)[2])

    def job(self, job_id: str) -> "Job":
        """The job with this id (GET /api/v1/jobs/{id})."""
        return Job(self, self._get_record(job_id))

    def jobs(self, state: Optional[str] = None, limit: int = 100, offset: int = 0) -> List["Job"]:
        """Jobs, newest first, optionally only those in one state."""
        doc = self.request("GET", "/api/v1/jobs",
                           query={"state": state, "limit": limit, "offset": offset})[2]
        return [Job(self, record) for record in doc["jobs"]]

    def cancel(self, job_id: str) -> "Job":
        """Cancels a queued or running job; returns it (state cancelled)."""
        return Job(self, self.request("DELETE", f"/api/v1/jobs/{_quote(job_id)}")[2])

    def delete(self, job_id: str) -> None:
        """Deletes a finished job's record and files (DELETE ...?purge=true)."""
        self.request("DELETE", f"/api/v1/jobs/{_quote(job_id)}", query={"purge": "true"})

    def _get_record(self, job_id: str) -> Dict[str, Any]:
        return self.request("GET", f"/api/v1/jobs/{_quote(job_id)}")[2]

    # -- sessions ----------------------------------------------------------------------------

    def session(self, problem: Optional[ProblemLike] = None, *, frame_format: str = "glb",
                max_frame_rate: Optional[float] = None, timeout: float = 60.0,
                raise_errors: bool = True, normals: bool = False) -> "Session":
        """A live session over WebSocket (a context manager; iterate it for messages and frames).

        problem         -- started at once when given (else call session.start(problem))
        frame_format    -- "glb" (decodable here) or "draco"
        max_frame_rate  -- frames per second at most (the server caps it too)
        normals         -- frames carry vertex normals (else Frame.normals is None)
        timeout         -- seconds to wait for a message before TimeoutError
        raise_errors    -- an error message raises SessionError from the iterator (else yielded)
        """
        from .session import Session
        url = self.config()["websocket_url"]
        session = Session(url, timeout=timeout, raise_errors=raise_errors)
        if problem is not None:
            try:
                session.start(problem, frame_format=frame_format, max_frame_rate=max_frame_rate,
                              normals=normals)
            except BaseException:
                session.close()
                raise
        else:
            session.default_options = {"frame_format": frame_format,
                                       "max_frame_rate": max_frame_rate, "normals": normals}
        return session


def _quote(job_id: str) -> str:
    return urllib.parse.quote(job_id, safe="")


class Job:
    """A batch job. record is the server's job record (state, progress, report, status, error)."""

    def __init__(self, client: Client, record: Dict[str, Any]) -> None:
        self.client = client
        self.record = record

    @property
    def id(self) -> str:
        return self.record["id"]

    @property
    def state(self) -> str:
        return self.record["state"]

    @property
    def progress(self) -> float:
        return float(self.record.get("progress") or 0.0)

    @property
    def status(self) -> Optional[Dict[str, Any]]:
        """The solver's latest metrics while the job runs, else None."""
        return self.record.get("status")

    @property
    def finished(self) -> bool:
        return self.state in FINISHED_STATES

    def refresh(self) -> "Job":
        self.record = self.client._get_record(self.id)
        return self

    def wait(self, progress: Optional[Callable[["Job"], None]] = None, *, poll: float = 0.2,
             timeout: Optional[float] = None) -> "Job":
        """Polls until the job is done; progress(job) is called after each poll.

        Raises JobFailed for a failed or cancelled job (its pointer from the job's error),
        TimeoutError when timeout seconds pass first."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            self.refresh()
            if progress is not None:
                progress(self)
            if self.finished:
                break
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(f"job {self.id} is still {self.state} after {timeout} s")
            time.sleep(poll)
        if self.state != "done":
            error = self.record.get("error") or {}
            raise JobFailed(self, str(error.get("code", self.state)),
                            str(error.get("message", f"the job ended {self.state}")),
                            str(error.get("pointer", "")))
        return self

    def report(self) -> Dict[str, Any]:
        """The job's report (area, volume, components, ...): refreshes until the job has one."""
        if self.record.get("report") is None:
            self.refresh()
        report = self.record.get("report")
        if report is None:
            raise JobFailed(self, "bad_state", f"job {self.id} is {self.state} and has no report")
        return report

    def result(self, format: Optional[str] = None) -> bytes:
        """The mesh file's bytes (glb, obj, off, ply or stl; default: the submission's format)."""
        if format is not None and format not in RESULT_FORMATS:
            raise ValueError(f"format must be one of {', '.join(RESULT_FORMATS)}")
        return self.client.request("GET", f"/api/v1/jobs/{_quote(self.id)}/result",
                                   query={"format": format}, expect_json=False)[2]

    def mesh(self):
        """The result as a decoded glb Mesh (positions and faces)."""
        from .glb import decode_glb
        return decode_glb(self.result("glb"))

    def cancel(self) -> "Job":
        self.record = self.client.cancel(self.id).record
        return self

    def delete(self) -> None:
        self.client.delete(self.id)

    def __repr__(self) -> str:
        return f"Job({self.id!r}, state={self.state!r}, progress={self.progress:.2f})"
