"""examples/parametric_study.py runs to its end against a real server (two workers)."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

from conftest import REPO


def test_the_parametric_study_runs_and_its_csv_is_right(server, tmp_path):
    out = tmp_path / "study"
    run = subprocess.run(
        [sys.executable, str(REPO / "examples" / "parametric_study.py"), "--server", server.url,
         "--out", str(out), "--radius", "1", "--from", "0.5", "--to", "1.5", "--steps", "20"],
        capture_output=True, text=True, timeout=300)
    print(run.stdout, run.stderr)
    assert run.returncode == 0
    with open(out / "parametric_study.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 20
    s = [float(r["separation"]) for r in rows]
    assert abs(s[0] - 0.5) < 1e-12 and abs(s[-1] - 1.5) < 1e-12
    assert all(b > a for a, b in zip(s, s[1:]))
    area = [float(r["area"]) for r in rows]
    components = [int(r["components"]) for r in rows]
    for r in rows:
        assert r["converged"] == "true", r
        assert 400 <= int(r["vertices"]) <= 600, r
    # While the film is one catenoid, its area rises with the separation and its neck shrinks.
    catenoids = [i for i, c in enumerate(components) if c == 1]
    assert len(catenoids) >= 10  # up to about s = 1.3 (the critical 1.3255)
    for i, j in zip(catenoids, catenoids[1:]):
        if j == i + 1:
            assert area[j] > area[i], (s[i], area[i], s[j], area[j])
            assert float(rows[j]["neck_radius"]) < float(rows[i]["neck_radius"])
    for i in catenoids:
        exact = rows[i]["catenoid_area"]
        # Away from the fold (s = 1.3255) the mesh tracks the analytic catenoid: measured
        # +0.8e-4 to +2.0e-4 in area and +0.0001 to +0.0019 in neck radius up to s = 1.29.
        if exact and s[i] < 1.3:
            assert abs(area[i] - float(exact)) / float(exact) < 1e-3, rows[i]
            assert abs(float(rows[i]["neck_radius"]) - float(rows[i]["catenoid_neck_radius"])) < 0.01
    # Past the critical separation the film is the two disks: area 2 pi (radius 1).
    beyond = [i for i in range(20) if s[i] >= 1.42]
    assert len(beyond) == 2
    for i in beyond:
        assert components[i] == 2, rows[i]
        assert abs(area[i] - 2 * math.pi) / (2 * math.pi) < 5e-3, rows[i]
        assert rows[i]["neck_radius"] == ""
