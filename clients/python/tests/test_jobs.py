"""Batch jobs through plateau_client against a real `plateau serve`."""

from __future__ import annotations

import math
import time

import pytest

from plateau_client import ApiError, Client, JobFailed, decode_glb

# The catenoid of examples/catenoid.json: rings of radius cosh 0.6 at z = +-0.6, neck radius 1,
# area pi (1.2 + sinh 1.2) = 8.512024 (docs/METHOD.md section 8). 500 vertices keep the test short;
# the engine lands well inside 0.1 % there (about +1e-4).
CATENOID_AREA = math.pi * (1.2 + math.sinh(1.2))
R = math.cosh(0.6)


def catenoid(vertices=500, **extra):
    problem = {
        "boundaries": [
            {"type": "circle", "center": [0, 0, 0.6], "normal": [0, 0, 1], "radius": R},
            {"type": "circle", "center": [0, 0, -0.6], "normal": [0, 0, 1], "radius": R},
        ],
        "initial": {"type": "tube"}, "vertices": vertices, "control": {"t": 0},
        "tolerance": 1e-7, "seed": 1,
    }
    problem.update(extra)
    return problem


def test_submit_wait_result_report_round_trip(client):
    job = client.submit(catenoid())
    assert job.state in ("queued", "running")
    seen = []
    job.wait(progress=lambda j: seen.append((j.state, j.progress)), timeout=120)
    assert job.state == "done"
    assert seen and seen[-1] == ("done", 1.0)
    report = job.report()
    assert report["converged"] is True
    assert report["components"] == 1
    assert abs(report["area"] - CATENOID_AREA) / CATENOID_AREA < 1e-3, report["area"]
    # The result in two formats: OBJ text with the report's vertex count, and glb decoded here.
    obj = job.result("obj").decode("ascii")
    assert sum(1 for line in obj.splitlines() if line.startswith("v ")) == report["vertices"]
    mesh = decode_glb(job.result("glb"))
    assert mesh.vertex_count == report["vertices"]
    assert mesh.face_count == report["faces"]
    # Every vertex lies between the rings, at most R from the axis.
    for x, y, z in (mesh.positions.tolist() if hasattr(mesh.positions, "tolist") else mesh.positions):
        assert -0.6 - 1e-6 <= z <= 0.6 + 1e-6
        assert math.hypot(x, y) <= R + 1e-6
    # The listing has it; the same job fetched by id agrees.
    assert job.id in [j.id for j in client.jobs(state="done")]
    assert client.job(job.id).report()["area"] == report["area"]


def test_a_bad_problem_raises_with_the_servers_pointer(client):
    bad = catenoid()
    bad["boundaries"][0]["radius"] = -1
    with pytest.raises(ApiError) as e:
        client.submit(bad)
    assert e.value.status == 400
    assert e.value.code == "invalid_input"
    assert e.value.pointer == "/boundaries/0/radius"
    # In the {"problem", "format"} form the server names it under /problem.
    with pytest.raises(ApiError) as e:
        client.submit(bad, format="glb")
    assert e.value.pointer == "/problem/boundaries/0/radius"
    # Not a problem at all: the pointer names the field.
    with pytest.raises(ApiError) as e:
        client.submit({"vertices": "many"})
    assert e.value.pointer == "/vertices"


def test_missing_job_and_cancel(client):
    with pytest.raises(ApiError) as e:
        client.job("no-such-job")
    assert e.value.status == 404 and e.value.code == "not_found"
    job = client.submit(catenoid(vertices=2000, max_iterations=200000))
    cancelled = job.cancel()
    assert cancelled.state == "cancelled"
    with pytest.raises(JobFailed) as failed:
        job.wait(timeout=30)
    assert failed.value.job.state == "cancelled"
    # A running solver stops after its current iteration; until then purging answers 409.
    deadline = time.monotonic() + 20
    while True:
        try:
            job.delete()
            break
        except ApiError as e:
            assert e.status == 409 and e.code == "bad_state"
            assert time.monotonic() < deadline, "the cancelled job never stopped"
            time.sleep(0.1)
    with pytest.raises(ApiError) as e:
        client.job(job.id)
    assert e.value.status == 404


def test_429_is_retried_honouring_retry_after(start_server):
    # One worker and one queue slot: a running job and a queued one fill the server, so a
    # third submission is answered 429 with Retry-After until the running job ends.
    server = start_server("--workers", "1", "--max-queued-jobs", "1")
    # A first short job gives the server a mean job time, so Retry-After is about 1 s.
    warm = Client(server.url)
    warm.submit(catenoid(vertices=100)).wait(timeout=60)
    retries = []
    client = Client(server.url, backoff=0.2,
                    on_retry=lambda attempt, delay, error: retries.append((attempt, delay, error)))
    # The blocker runs 3 s (its time_limit) once a worker took it; the queued job is small.
    blocker = client.submit(catenoid(vertices=2000, max_iterations=200000, time_limit=3))
    deadline = time.monotonic() + 20
    while blocker.refresh().state == "queued" and time.monotonic() < deadline:
        time.sleep(0.05)
    assert blocker.state == "running"
    client.submit(catenoid(vertices=100))
    del retries[:]
    # Without retries the third is refused: 429 with a Retry-After the client reads.
    with pytest.raises(ApiError) as e:
        Client(server.url, retries=0).submit(catenoid(vertices=100))
    assert e.value.status == 429 and e.value.code == "limit"
    assert e.value.retry_after is not None and e.value.retry_after >= 1
    t0 = time.monotonic()
    job = client.submit(catenoid(vertices=100))
    elapsed = time.monotonic() - t0
    assert retries, "the submission was never retried"
    assert all(error.status == 429 for _, _, error in retries)
    # Each wait honoured the server's Retry-After, and the client did wait that long.
    assert all(delay >= error.retry_after for _, delay, error in retries)
    assert elapsed >= sum(delay for _, delay, _ in retries) * 0.95
    assert job.wait(timeout=60).state == "done"
