"""plateau_client: drive a Plateau form-finding server from Python.

    from plateau_client import Client
    client = Client("http://127.0.0.1:8080")
    job = client.submit("examples/catenoid.json").wait()
    print(job.report()["area"])
    with client.session("examples/catenoid.json") as s: ...

REST batch jobs need only the standard library; live sessions use websockets (asyncio, behind a
synchronous API); frames decode to numpy arrays when numpy is installed.
"""

from .client import Client, Job, load_problem
from .errors import (ApiError, FrameDecodeError, JobFailed, PlateauError, SessionError,
                     TransportError)
from .glb import Mesh, decode_glb, numpy_available

__all__ = [
    "ApiError", "Client", "Frame", "FrameDecodeError", "Job", "JobFailed", "Mesh", "Message",
    "PlateauError", "Session", "SessionError", "TransportError", "decode_glb", "load_problem",
    "numpy_available",
]
__version__ = "0.1.0"


def __getattr__(name):
    # The session module imports websockets; load it only when a session is used, so the REST
    # client works where websockets is missing.
    if name in ("Session", "Frame", "Message"):
        from . import session
        return getattr(session, name)
    raise AttributeError(f"module 'plateau_client' has no attribute {name!r}")
