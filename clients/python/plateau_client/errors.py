"""Exceptions of plateau_client. Every error the server reports carries its code, its message
and the JSON pointer of the offending value in the request ("" for the request as a whole)."""

from __future__ import annotations

from typing import Optional


class PlateauError(Exception):
    """Base class: an error reported by the Plateau server or met while talking to it.

    code     -- the server's error code (invalid_input, bad_state, too_large, limit, not_found,
                internal, ...), or a client-side code (transport, timeout, decode, job_failed)
    message  -- a message for people
    pointer  -- JSON pointer of the offending value in the request ("" = the whole request)
    """

    def __init__(self, code: str, message: str, pointer: str = "") -> None:
        self.code = code
        self.message = message
        self.pointer = pointer
        where = f" at {pointer}" if pointer else ""
        super().__init__(f"{code}{where}: {message}")


class ApiError(PlateauError):
    """An error answer of the REST API: status is the HTTP status code; retry_after the
    Retry-After header in seconds when the server sent one (429)."""

    def __init__(self, status: int, code: str, message: str, pointer: str = "",
                 retry_after: Optional[float] = None) -> None:
        self.status = status
        self.retry_after = retry_after
        super().__init__(code, message, pointer)

    def __str__(self) -> str:
        return f"HTTP {self.status} {super().__str__()}"


class SessionError(PlateauError):
    """An error message of a live session (the session lives on), or its connection failing."""


class JobFailed(PlateauError):
    """A batch job ended failed or cancelled; job is the plateau_client.Job."""

    def __init__(self, job, code: str, message: str, pointer: str = "") -> None:
        self.job = job
        super().__init__(code, message, pointer)


class TransportError(PlateauError):
    """The server could not be reached, or answered something that is not the protocol."""

    def __init__(self, message: str) -> None:
        super().__init__("transport", message, "")


class FrameDecodeError(PlateauError):
    """A binary frame that is not a decodable glTF 2.0 binary (.glb)."""

    def __init__(self, message: str) -> None:
        super().__init__("decode", message, "")
