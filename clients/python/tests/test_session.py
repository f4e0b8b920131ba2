"""Live sessions through plateau_client against a real `plateau serve`."""

from __future__ import annotations

import math

import pytest

from plateau_client import SessionError, numpy_available
from plateau_client.session import Frame

from test_jobs import CATENOID_AREA, catenoid


def as_list(values):
    return values.tolist() if hasattr(values, "tolist") else list(values)


def test_a_session_yields_decoded_frames_matching_their_statuses(client):
    frames = []
    with client.session(catenoid(vertices=1000), max_frame_rate=60) as s:
        for msg in s:
            if msg.type == "frame":
                frames.append(msg)
            elif msg.type == "done":
                done = msg
                break
    assert len(frames) >= 10, f"{len(frames)} frames"
    for frame in frames:
        assert isinstance(frame, Frame) and frame.status is not None
        status = frame.status
        # The frame is the surface its status describes.
        assert frame.vertex_count == status["vertices"]
        assert frame.face_count == status["faces"]
        assert len(frame.curvature) == status["vertices"]
        assert frame.extras["iteration"] == status["iteration"]
        if numpy_available():
            assert frame.positions.shape == (status["vertices"], 3)
            assert frame.faces.shape == (status["faces"], 3)
            assert int(frame.faces.max()) < status["vertices"]
        else:
            assert all(len(p) == 3 for p in frame.positions)
            assert max(max(f) for f in frame.faces) < status["vertices"]
    # Iterations advance frame by frame, and the run converged onto the catenoid.
    iterations = [f.status["iteration"] for f in frames]
    assert iterations == sorted(iterations)
    assert done["reason"] == "converged"
    assert abs(done["report"]["area"] - CATENOID_AREA) / CATENOID_AREA < 1e-3
    # The last frame's mean curvature is that of a minimal surface: its median |H| is small
    # next to the rings' curvature 1/R (the cotangent estimate is noisy at single vertices).
    h = sorted(abs(v) for v in as_list(frames[-1].curvature))
    assert h[len(h) // 2] < 0.1


def test_set_control_changes_the_volume(client):
    with client.session(catenoid(vertices=500)) as s:
        first = s.wait_done(timeout=60)
        v0 = first["report"]["volume"]
        # The catenoid encloses about 4.27 (the cones closing it off included); ask for 5.
        s.set_control(volume=5.0)
        second = s.wait_done(timeout=60)
    v1 = second["report"]["volume"]
    assert abs(v0 - 5.0) > 0.5
    assert abs(v1 - 5.0) < 1e-3, v1
    assert second["report"]["area"] > first["report"]["area"]


def test_set_control_changes_a_cable_length(client):
    frame = {
        "boundaries": [
            {"type": "polyline", "closed": False,
             "points": [[0, 1, 0], [0, 0, 0], [1, 0, 0], [1, 1, 0]]},
            {"type": "cable", "from": [1, 1, 0], "to": [0, 1, 0], "length": 1.2},
        ],
        "vertices": 300, "control": {"t": 0}, "seed": 1,
    }
    with client.session(frame) as s:
        first = s.wait_done(timeout=60)
        s.set_control(cables=[1.4])
        second = s.wait_done(timeout=60)
    assert abs(first["report"]["cables"][0]["length"] - 1.2) < 1e-6
    assert abs(second["report"]["cables"][0]["length"] - 1.4) < 1e-6
    # The longer cable sags further into the square: less film.
    assert second["report"]["area"] < first["report"]["area"]
    with pytest.raises(ValueError):
        s.set_control()


def test_pause_step_resume_export_and_errors(client):
    with client.session(catenoid(vertices=500)) as s:
        s.wait_for("status")
        s.pause()
        paused = s.wait_for(lambda m: m.type == "status" and m["state"] == "paused", timeout=30)
        # step runs that many iterations and pauses again.
        s.step(5)
        stepped = s.wait_for(lambda m: m.type == "status" and m["state"] == "paused"
                             and m["iteration"] >= paused["iteration"] + 5, timeout=30)
        assert stepped["iteration"] == paused["iteration"] + 5
        obj = s.export("obj")
        assert isinstance(obj, str) and obj.count("\nv ") + obj.startswith("v ") > 100
        glb = s.export("glb")
        assert isinstance(glb, bytes) and glb[:4] == b"glTF"
        # A bad control: the session answers with an error naming the field and lives on.
        s.set_control({"t": "much"})
        with pytest.raises(SessionError) as e:
            s.wait_for("never")
        assert e.value.pointer.startswith("/control")
        s.resume()
        done = s.wait_done(timeout=60)
        assert done["reason"] == "converged"
        # Boundaries move with a warm start; the film follows them to a new catenoid.
        s.set_boundaries([
            {"type": "circle", "center": [0, 0, 0.5], "normal": [0, 0, 1], "radius": math.cosh(0.6)},
            {"type": "circle", "center": [0, 0, -0.5], "normal": [0, 0, 1], "radius": math.cosh(0.6)},
        ])
        again = s.wait_done(timeout=60)
        assert again["reason"] == "converged"
        assert again["report"]["area"] < done["report"]["area"]
