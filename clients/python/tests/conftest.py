"""Fixtures: a real `plateau serve` on free loopback ports (no fake servers).

The binary comes from --plateau, else $PLATEAU_BINARY, else build/server/plateau in the
repository. --require-passed N fails the run unless at least N tests passed, so a run that
collects nothing (pytest's exit 5) or skips everything cannot pass.
"""

from __future__ import annotations

import os
import pathlib
import re
import shutil
import signal
import subprocess
import tempfile
import threading
import time

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]
PORTS = re.compile(r"http://[^:]+:(\d+)/ and ws://[^:]+:(\d+)/")


def pytest_addoption(parser):
    parser.addoption("--plateau", default=None, help="the plateau binary to serve with")
    parser.addoption("--require-passed", type=int, default=0,
                     help="fail unless at least this many tests passed")


_PASSED = [0]  # tests whose call phase passed


def pytest_runtest_logreport(report):
    if report.when == "call" and report.passed:
        _PASSED[0] += 1


def pytest_sessionfinish(session, exitstatus):
    required = session.config.getoption("--require-passed")
    if required and _PASSED[0] < required:
        print(f"\n--require-passed {required}: only {_PASSED[0]} tests passed")
        session.exitstatus = 1


def plateau_binary(config) -> pathlib.Path:
    path = config.getoption("--plateau") or os.environ.get("PLATEAU_BINARY") or \
        REPO / "build" / "server" / "plateau"
    path = pathlib.Path(path)
    if not path.is_file():
        pytest.fail(f"no plateau binary at {path} (build it, or pass --plateau)")
    return path


class PlateauServer:
    """`plateau serve` on ports picked by the kernel, its data in a temporary directory."""

    def __init__(self, binary: pathlib.Path, *extra: str) -> None:
        self.data = tempfile.mkdtemp(prefix="plateau-pytest-")
        env = dict(os.environ, OMP_NUM_THREADS="1")
        self.proc = subprocess.Popen(
            [str(binary), "serve", "--host", "127.0.0.1", "--port", "0", "--ws-port", "0",
             "--data", os.path.join(self.data, "data"), "--log-level", "info", *extra],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            env=env, text=True)
        self.log: list = []
        self._ready = threading.Event()
        self.http_port = self.ws_port = 0
        threading.Thread(target=self._drain, daemon=True).start()
        if not self._ready.wait(20) or not self.http_port:
            self.stop()
            raise RuntimeError("plateau serve did not start:\n" + "".join(self.log))
        self.url = f"http://127.0.0.1:{self.http_port}"

    def _drain(self) -> None:
        for line in self.proc.stderr:
            self.log.append(line)
            m = PORTS.search(line)
            if m and not self._ready.is_set():
                self.http_port, self.ws_port = int(m.group(1)), int(m.group(2))
                self._ready.set()
        self._ready.set()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        shutil.rmtree(self.data, ignore_errors=True)


@pytest.fixture(scope="session")
def binary(pytestconfig):
    return plateau_binary(pytestconfig)


@pytest.fixture(scope="session")
def server(binary):
    s = PlateauServer(binary, "--workers", "2")
    yield s
    s.stop()


@pytest.fixture
def start_server(binary):
    """Starts servers with extra options; all are stopped after the test."""
    started = []

    def start(*extra: str) -> PlateauServer:
        s = PlateauServer(binary, *extra)
        started.append(s)
        return s

    yield start
    for s in started:
        s.stop()


@pytest.fixture
def client(server):
    from plateau_client import Client
    return Client(server.url)
