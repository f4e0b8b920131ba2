#!/usr/bin/env python3
"""Jobs per minute with one `plateau serve` replica and with two sharing one PostgreSQL store.

Each run starts a fresh PostgreSQL (Debian's postgresql, in a temporary directory; as the
postgres user when run as root), the replicas with --workers W each, submits the batch
(alternating between the replicas, as a round-robin proxy would), and times from the first
submission to the last job done. The batch is N catenoids of V vertices with distinct seeds,
like a parametric study.

On one machine the replicas share its cores: with W workers per replica using every core,
two replicas give the same total as one (the solves are CPU-bound); two machines would double
it. Run it on a quiet machine:

  /usr/bin/python3 bench/replicas_bench.py --plateau build/server/plateau \
      [--jobs 40] [--vertices 1000] [--workers 2] [--out bench/results/replicas.md]
"""

import argparse
import datetime
import os
import platform
import shutil
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "deploy"))
import replicas_test as cluster  # noqa: E402  (PostgreSQL and replica processes)


def run(binary, replicas_count, jobs, vertices, workers):
    base = tempfile.mkdtemp(prefix="plateau-bench-")
    pg = cluster.Postgres(base)
    replicas = []
    try:
        dsn = pg.start()
        for i in range(replicas_count):
            r = cluster.Replica(f"r{i + 1}", binary, base, dsn, 0)
            r.extra_args = ["--workers", str(workers)]
            replicas.append(r)
            r.start()
        problems = [cluster.catenoid(vertices, 1000 + k) for k in range(jobs)]
        started = time.monotonic()
        ids = []
        for k, p in enumerate(problems):
            ids += cluster.submit_all(replicas[k % len(replicas)].http_port, [p])
        pending = cluster.wait_finished(replicas[0].http_port, ids, 3600)
        seconds = time.monotonic() - started
        if pending:
            raise RuntimeError(f"{len(pending)} job(s) did not finish")
        states = [cluster.job_state(replicas[0].http_port, i) for i in ids]
        per = [sum(cluster.done_lines(r.log_text(), i) for i in ids) for r in replicas]
        return {"seconds": seconds, "done": states.count("done"), "per_replica": per}
    finally:
        for r in replicas:
            if r.proc and r.proc.poll() is None:
                r.proc.kill()
                r.proc.wait()
        pg.stop()
        shutil.rmtree(base, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plateau", required=True)
    ap.add_argument("--jobs", type=int, default=40)
    ap.add_argument("--vertices", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="workers per replica (default: the core count)")
    ap.add_argument("--out", help="write the markdown table here")
    args = ap.parse_args()
    rows = []
    for n in (1, 2):
        r = run(args.plateau, n, args.jobs, args.vertices, args.workers)
        rate = r["done"] / (r["seconds"] / 60.0)
        rows.append((n, r, rate))
        print(f"{n} replica(s): {r['done']}/{args.jobs} done in {r['seconds']:.1f} s = "
              f"{rate:.1f} jobs/min (per replica {r['per_replica']})", flush=True)
    lines = [
        "# Jobs per minute: one replica and two sharing a PostgreSQL store",
        "",
        f"Taken {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on "
        f"{platform.node()} ({os.cpu_count()} cores), by `bench/replicas_bench.py --jobs "
        f"{args.jobs} --vertices {args.vertices} --workers {args.workers}`: {args.jobs} "
        f"catenoids of {args.vertices} vertices, each replica with {args.workers} worker(s), "
        "from the first submission to the last job done.",
        "",
        "| replicas | jobs done | seconds | jobs per minute | jobs per replica |",
        "|---:|---:|---:|---:|---|",
    ]
    for n, r, rate in rows:
        lines.append(f"| {n} | {r['done']} | {r['seconds']:.1f} | {rate:.1f} | "
                     f"{' / '.join(map(str, r['per_replica']))} |")
    lines += ["",
              "Expected: both replicas run on the same cores here and the solves are CPU-bound, so two "
              "replicas on one machine give the same total as one that uses every core; on two "
              "machines the total doubles (each replica claims from the shared queue)."]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
