#!/usr/bin/env python3
"""A parametric study with plateau_client: two coaxial rings pulled apart.

Rings of radius R (default 1) at z = +-s/2 span a soap film (t = 0, a minimal surface). The
separation s runs from 0.5 to 1.5 in 20 steps, one batch job of about 500 vertices each, all
submitted at once to a running `plateau serve`. For each step the study records the film's area,
its neck radius (where the film crosses z = 0, measured on the result mesh) and its component
count. Up to s = 1.3255 R a catenoid r(z) = a cosh(z / a) spans the rings, with
a cosh(s / (2 a)) = R; past it no catenoid exists and the film splits into the two flat disks
(area 2 pi R^2). The analytic catenoid's area and neck radius (the stable, wider branch) are
written beside the measured ones.

Writes OUT/parametric_study.csv always, and OUT/parametric_study.png (or .svg) when matplotlib
is importable. Usage:

    plateau serve --workers 2 &
    python3 examples/parametric_study.py --server http://127.0.0.1:8080 --out study/
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time

try:
    from plateau_client import Client, decode_glb
except ImportError:  # run from a checkout without installing the package
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "clients", "python"))
    from plateau_client import Client, decode_glb

COLUMNS = ["separation", "area", "neck_radius", "components", "volume", "vertices", "faces",
           "iterations", "converged", "seconds", "catenoid_area", "catenoid_neck_radius",
           "two_disks_area", "job"]
X_STAR = 1.1996786402577338  # the root of x tanh x = 1: where a cosh(s / 2a) is least over a


def rings_problem(separation: float, radius: float, vertices: int, time_limit: float) -> dict:
    ring = lambda z: {"type": "circle", "center": [0, 0, z], "normal": [0, 0, 1], "radius": radius}
    return {
        "boundaries": [ring(separation / 2), ring(-separation / 2)],
        "initial": {"type": "tube"},
        "vertices": vertices,
        "control": {"t": 0},
        "boundary_mode": "slide",
        "max_iterations": 20000,
        "tolerance": 1e-7,
        "time_limit": time_limit,
        "seed": 1,
    }


def catenoid(separation: float, radius: float):
    """(area, neck radius a) of the stable catenoid between the rings, or None past s = 1.3255 R."""
    a_min = separation / (2 * X_STAR)
    f = lambda a: a * math.cosh(separation / (2 * a)) - radius
    if f(a_min) > 0:
        return None
    lo, hi = a_min, radius  # f(lo) <= 0 <= f(hi): the wider branch
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    a = 0.5 * (lo + hi)
    return math.pi * a * (separation + a * math.sinh(separation / a)), a


def neck_radius(mesh) -> float:
    """Mean distance from the axis of the points where mesh edges cross z = 0 (NaN if none)."""
    positions = mesh.positions.tolist() if hasattr(mesh.positions, "tolist") else mesh.positions
    faces = mesh.faces.tolist() if hasattr(mesh.faces, "tolist") else mesh.faces
    edges = set()
    for f in faces:
        for i, j in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            edges.add((min(i, j), max(i, j)))
    radii = []
    for i, j in edges:
        (xi, yi, zi), (xj, yj, zj) = positions[i], positions[j]
        if (zi < 0) != (zj < 0) and zi != zj:
            u = zi / (zi - zj)
            radii.append(math.hypot(xi + u * (xj - xi), yi + u * (yj - yi)))
    return sum(radii) / len(radii) if radii else float("nan")


def run_study(client: Client, separations, radius: float, vertices: int, time_limit: float,
              log=print):
    jobs = [client.submit(rings_problem(s, radius, vertices, time_limit)) for s in separations]
    log(f"submitted {len(jobs)} jobs")
    rows = []
    for s, job in zip(separations, jobs):
        job.wait(timeout=max(120.0, 10 * time_limit))
        report = job.report()
        mesh = decode_glb(job.result("glb"))
        exact = catenoid(s, radius)
        row = {
            "separation": s,
            "area": report["area"],
            "neck_radius": neck_radius(mesh) if report["components"] == 1 else float("nan"),
            "components": report["components"],
            "volume": report["volume"],
            "vertices": report["vertices"],
            "faces": report["faces"],
            "iterations": report["iterations"],
            "converged": report["converged"],
            "seconds": report["seconds"],
            "catenoid_area": exact[0] if exact else float("nan"),
            "catenoid_neck_radius": exact[1] if exact else float("nan"),
            "two_disks_area": 2 * math.pi * radius ** 2,
            "job": job.id,
        }
        rows.append(row)
        log(f"s = {s:.4f}: area {row['area']:.6f}, neck {row['neck_radius']:.4f}, "
            f"{row['components']} component(s), {row['iterations']} iterations")
    return rows


def write_csv(rows, path: str) -> None:
    def text(v):
        if isinstance(v, float):
            return "" if math.isnan(v) else repr(v)
        return str(v).lower() if isinstance(v, bool) else str(v)
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        for row in rows:
            writer.writerow([text(row[c]) for c in COLUMNS])


def write_plot(rows, path: str) -> bool:
    """Area and neck radius against separation; False when matplotlib is not installed."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    s = [r["separation"] for r in rows]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    ax1.plot(s, [r["area"] for r in rows], "o-", label="Plateau")
    ax1.plot(s, [r["catenoid_area"] for r in rows], "--", label="catenoid (analytic)")
    ax1.plot(s, [r["two_disks_area"] for r in rows], ":", label="two disks")
    ax1.set_xlabel("separation"); ax1.set_ylabel("area"); ax1.legend()
    ax2.plot(s, [r["neck_radius"] for r in rows], "o-", label="Plateau")
    ax2.plot(s, [r["catenoid_neck_radius"] for r in rows], "--", label="catenoid (analytic)")
    ax2.set_xlabel("separation"); ax2.set_ylabel("neck radius"); ax2.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--server", default="http://127.0.0.1:8080", help="the plateau serve URL")
    p.add_argument("--out", default="parametric_study", help="output directory")
    p.add_argument("--radius", type=float, default=1.0)
    p.add_argument("--from", dest="start", type=float, default=0.5, help="first separation")
    p.add_argument("--to", dest="stop", type=float, default=1.5, help="last separation")
    p.add_argument("--steps", type=int, default=20, help="number of separations (jobs)")
    p.add_argument("--vertices", type=int, default=500)
    p.add_argument("--time-limit", type=float, default=60.0, help="seconds per job")
    p.add_argument("--plot-format", choices=["png", "svg"], default="png")
    args = p.parse_args(argv)
    if args.steps < 2:
        p.error("--steps must be at least 2")
    separations = [args.start + (args.stop - args.start) * i / (args.steps - 1)
                   for i in range(args.steps)]
    os.makedirs(args.out, exist_ok=True)
    t0 = time.monotonic()
    rows = run_study(Client(args.server), separations, args.radius, args.vertices, args.time_limit)
    csv_path = os.path.join(args.out, "parametric_study.csv")
    write_csv(rows, csv_path)
    print(f"wrote {csv_path} ({len(rows)} rows) in {time.monotonic() - t0:.1f} s")
    plot_path = os.path.join(args.out, f"parametric_study.{args.plot_format}")
    if write_plot(rows, plot_path):
        print(f"wrote {plot_path}")
    else:
        print("matplotlib is not installed: no plot")
    return 0


if __name__ == "__main__":
    sys.exit(main())
