#!/usr/bin/env python3
"""Two `plateau serve` replicas sharing one PostgreSQL job store behind HAProxy, all real
processes on loopback: PostgreSQL from Debian's postgresql package in a temporary directory,
HAProxy started with the repository's docker/haproxy.cfg.

1. 40 jobs submitted through HAProxy all complete, each exactly once, on both replicas, and
   every result is served through HAProxy whichever replica ran the job.
2. SIGTERM to the replica that holds a session opened through HAProxy: the client gets the
   going_away event and a 1001 close, reconnects through HAProxy and lands on the other
   replica; the drained replica exits 0.
3. kill -9 of a replica while its jobs run: every job still completes, the killed replica's
   job is claimed again after its lease expired, and no job runs twice to completion.
4. PostgreSQL restarts while jobs run: a submission meanwhile gets 503 naming the store, and
   every job accepted before completes once it is back.

Usage: replicas_test.py PLATEAU_BINARY SOURCE_DIR
Ends with the line "N passed, M failed".
"""

import asyncio
import datetime
import json
import os
import pwd
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

import websockets

PG_BIN = "/usr/lib/postgresql/15/bin"
LEASE = 2.0  # seconds: short, so a dead replica's job is claimed again within the test
PASSED = []
FAILED = []


def check(condition, what):
    (PASSED if condition else FAILED).append(what)
    print(("ok    " if condition else "FAIL  ") + what, flush=True)
    return condition


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def http(port, method, path, body=None, timeout=10):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=data, method=method)
    if data is not None:
        req.add_header("Content-Type", "application/json")
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()
    except (urllib.error.URLError, ConnectionError, socket.timeout):
        return 0, b""


def wait_until(predicate, seconds, step=0.1):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


def catenoid(vertices, seed, **extra):
    radius = 1.1854652182
    doc = {
        "boundaries": [
            {"type": "circle", "center": [0, 0, 0.6], "normal": [0, 0, 1], "radius": radius},
            {"type": "circle", "center": [0, 0, -0.6], "normal": [0, 0, 1], "radius": radius},
        ],
        "initial": {"type": "tube"},
        "vertices": vertices,
        "control": {"t": 0},
        "boundary_mode": "slide",
        "max_iterations": 20000,
        "tolerance": 1e-7,
        "seed": seed,
    }
    doc.update(extra)
    return doc


class Postgres:
    """initdb and postgres refuse to run as root: as root they run as the postgres user."""

    def __init__(self, base):
        self.dir = os.path.join(base, "pg")
        self.sockets = os.path.join(base, "pg-sockets")
        self.port = free_port()
        self.log = os.path.join(base, "postgres.log")
        os.makedirs(self.dir)
        os.makedirs(self.sockets)
        self.demote = None
        if os.geteuid() == 0:
            pw = pwd.getpwnam("postgres")
            for d in (self.dir, self.sockets):
                os.chown(d, pw.pw_uid, pw.pw_gid)
            os.chmod(base, 0o755)

            def demote():
                os.setgid(pw.pw_gid)
                os.setuid(pw.pw_uid)

            self.demote = demote
        self.user = pwd.getpwuid(os.geteuid()).pw_name if self.demote is None else "postgres"
        self.proc = None

    def run(self, *args):
        subprocess.run(args, check=True, preexec_fn=self.demote, stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, cwd="/")

    def start(self):
        self.run(f"{PG_BIN}/initdb", "-D", self.dir, "-U", self.user, "--auth=trust",
                 "-E", "UTF8", "--no-sync")
        self.launch()
        self.run(f"{PG_BIN}/createdb", "-h", "127.0.0.1", "-p", str(self.port), "-U", self.user,
                 "plateau")
        return f"postgresql://{self.user}@127.0.0.1:{self.port}/plateau"

    def launch(self):
        log = open(self.log, "ab")
        self.proc = subprocess.Popen(
            [f"{PG_BIN}/postgres", "-D", self.dir, "-p", str(self.port), "-k", self.sockets,
             "-c", "listen_addresses=127.0.0.1", "-c", "fsync=off", "-c", "max_connections=40"],
            preexec_fn=self.demote, stdout=log, stderr=subprocess.STDOUT, cwd="/")
        ok = wait_until(lambda: subprocess.run(
            [f"{PG_BIN}/pg_isready", "-q", "-h", "127.0.0.1", "-p", str(self.port)]).returncode == 0, 30, 0.2)
        if not ok:
            raise RuntimeError("postgres did not start: " + open(self.log).read()[-2000:])

    def query(self, sql):
        out = subprocess.run([f"{PG_BIN}/psql", "-h", "127.0.0.1", "-p", str(self.port), "-U",
                              self.user, "-d", "plateau", "-At", "-c", sql],
                             check=True, capture_output=True, text=True, preexec_fn=self.demote,
                             cwd="/")
        return out.stdout.strip()

    def stop(self):
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)  # fast shutdown
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()


class Replica:
    def __init__(self, name, binary, base, dsn, frontend_port):
        self.name = name
        self.binary = binary
        self.data = os.path.join(base, name)
        self.http_port = free_port()
        self.ws_port = free_port()
        self.dsn = dsn
        self.frontend_port = frontend_port
        self.logs = []  # one file per process started under this name
        self.proc = None
        self.extra_args = []  # after the defaults, so they override them

    def start(self):
        log_path = os.path.join(os.path.dirname(self.data), f"{self.name}-{len(self.logs)}.log")
        self.logs.append(log_path)
        env = dict(os.environ, OMP_NUM_THREADS="1")
        self.proc = subprocess.Popen(
            [self.binary, "serve", "--host", "127.0.0.1", "--port", str(self.http_port),
             "--ws-port", str(self.ws_port), "--data", self.data, "--store", self.dsn,
             "--workers", "1", "--job-lease", str(LEASE), "--drain-timeout", "5"]
            + (["--public-url", f"http://127.0.0.1:{self.frontend_port}"] if self.frontend_port else [])
            + self.extra_args,
            stdout=subprocess.DEVNULL, stderr=open(log_path, "wb"), env=env)
        ok = wait_until(lambda: http(self.http_port, "GET", "/healthz")[0] == 200, 30)
        if not ok:
            raise RuntimeError(f"{self.name} did not start: " + self.log_text()[-2000:])

    def log_text(self):
        return "".join(open(p, errors="replace").read() for p in self.logs)

    def last_log(self):
        return open(self.logs[-1], errors="replace").read()


def done_lines(text, job_id):
    return len(re.findall(rf"job {job_id}: done after", text))


def submit_all(front, problems):
    ids = []
    for p in problems:
        status, body = http(front, "POST", "/api/v1/jobs", p)
        if status != 202:
            raise RuntimeError(f"POST /api/v1/jobs through HAProxy: {status} {body[:300]!r}")
        ids.append(json.loads(body)["id"])
    return ids


def job_state(front, job_id):
    status, body = http(front, "GET", f"/api/v1/jobs/{job_id}")
    return json.loads(body)["state"] if status == 200 else None


def wait_finished(front, ids, seconds):
    pending = set(ids)

    def poll():
        for i in list(pending):
            if job_state(front, i) in ("done", "failed", "cancelled"):
                pending.discard(i)
        return not pending

    wait_until(poll, seconds, 0.3)
    return pending


async def session_phase(front, replicas):
    """Opens a session through HAProxy, SIGTERMs its replica, reconnects to the other."""
    url = f"ws://127.0.0.1:{front}/ws"
    start = {"protocol": 1, "type": "start", "problem": catenoid(600, 3, max_iterations=100000,
                                                                  tolerance=1e-14)}
    before = {r.name: r.last_log().count(": open from") for r in replicas}
    ws = await websockets.connect(url, max_size=None, open_timeout=10)
    await ws.send(json.dumps(start))
    got_status = False
    end = time.monotonic() + 20
    while time.monotonic() < end and not got_status:
        msg = await asyncio.wait_for(ws.recv(), 20)
        got_status = isinstance(msg, str) and json.loads(msg).get("type") == "status"
    check(got_status, "a session opened through HAProxy streams status")
    holder = [r for r in replicas if r.last_log().count(": open from") > before[r.name]]
    if not check(len(holder) == 1, "exactly one replica holds the session"):
        await ws.close()
        return None
    holder = holder[0]
    other = [r for r in replicas if r is not holder][0]
    other_opens = other.last_log().count(": open from")
    holder.proc.send_signal(signal.SIGTERM)
    going_away = None
    code = None
    try:
        while True:
            msg = await asyncio.wait_for(ws.recv(), 15)
            if isinstance(msg, str):
                doc = json.loads(msg)
                if doc.get("type") == "event" and doc.get("kind") == "going_away":
                    going_away = doc
    except websockets.ConnectionClosed as e:
        code = e.code
    except asyncio.TimeoutError:
        pass
    check(going_away is not None and "shutting down" in going_away.get("message", ""),
          f"the client got the going_away event ({going_away})")
    check(code == 1001, f"then the connection closed with 1001 going away (got {code})")
    # Reconnect as the web client does: through HAProxy, until a session runs.
    reconnected = False
    end = time.monotonic() + 20
    while time.monotonic() < end and not reconnected:
        await asyncio.sleep(0.3)
        try:
            ws2 = await websockets.connect(url, max_size=None, open_timeout=5)
            await ws2.send(json.dumps(start))
            while True:
                msg = await asyncio.wait_for(ws2.recv(), 10)
                if isinstance(msg, str) and json.loads(msg).get("type") == "status":
                    reconnected = True
                    break
            await ws2.close()
        except (OSError, websockets.WebSocketException, asyncio.TimeoutError):
            continue
    check(reconnected, "the client reconnected through HAProxy and its session runs")
    check(other.last_log().count(": open from") > other_opens,
          f"the new session is on the other replica ({other.name})")
    try:
        rc = holder.proc.wait(30)
    except subprocess.TimeoutExpired:
        rc = None
    check(rc == 0, f"the SIGTERMed replica drained and exited 0 (rc {rc})")
    text = holder.last_log()
    check("told the server is going away" in text and "drained" in text,
          "its log shows the drain")
    return holder


def main():
    binary, source = sys.argv[1], sys.argv[2]
    for tool in (f"{PG_BIN}/initdb", f"{PG_BIN}/postgres", "/usr/sbin/haproxy"):
        if not os.path.exists(tool):
            print(f"missing {tool}: bash docker/install-deps.sh installs postgresql and haproxy")
            print("0 passed, 1 failed")
            return 1
    base = tempfile.mkdtemp(prefix="plateau-deploy-")
    pg = Postgres(base)
    replicas = []
    haproxy = None
    started = time.monotonic()
    try:
        dsn = pg.start()
        front = free_port()
        replicas = [Replica(f"r{i}", binary, base, dsn, front) for i in (1, 2)]
        for r in replicas:
            r.start()
        env = dict(os.environ, PLATEAU_FRONTEND=f"127.0.0.1:{front}")
        for i, r in enumerate(replicas, 1):
            env[f"PLATEAU_R{i}_HTTP"] = f"127.0.0.1:{r.http_port}"
            env[f"PLATEAU_R{i}_WS"] = f"127.0.0.1:{r.ws_port}"
        haproxy_log = open(os.path.join(base, "haproxy.log"), "wb")
        haproxy = subprocess.Popen(["/usr/sbin/haproxy", "-db", "-f",
                                    os.path.join(source, "docker", "haproxy.cfg")],
                                   env=env, stdout=haproxy_log, stderr=subprocess.STDOUT)
        check(wait_until(lambda: http(front, "GET", "/healthz")[0] == 200, 20),
              "HAProxy answers /healthz with the repository's config")
        check(pg.query("SELECT max(version) FROM plateau_migrations") == "1",
              "the store's migrations ran once (version 1)")

        # 1. 40 jobs through HAProxy, each done exactly once.
        ids = submit_all(front, [catenoid(150, 100 + i) for i in range(40)])
        pending = wait_finished(front, ids, 60)
        check(not pending, f"40 jobs submitted through HAProxy all finished ({len(pending)} pending)")
        states = [job_state(front, i) for i in ids]
        check(states.count("done") == 40, f"all 40 are done ({states.count('done')})")
        logs = "".join(r.log_text() for r in replicas)
        once = [done_lines(logs, i) for i in ids]
        check(all(n == 1 for n in once), "each ran to completion exactly once (replica logs)")
        per = [sum(done_lines(r.log_text(), i) for i in ids) for r in replicas]
        check(all(n > 0 for n in per), f"both replicas ran jobs ({per[0]} and {per[1]})")
        check(pg.query("SELECT count(*) FROM plateau_jobs WHERE attempts <> 1") == "0",
              "every job was claimed once (attempts = 1)")
        served = 0
        for i in ids[:6]:
            for _ in range(2):  # round robin: both replicas serve it
                status, body = http(front, "GET", f"/api/v1/jobs/{i}/result?format=obj")
                served += status == 200 and (body.startswith(b"v ") or b"\nv " in body[:4096])
        check(served == 12, f"results served through HAProxy by either replica ({served}/12)")
        status, body = http(front, "GET", f"/api/v1/jobs/{ids[0]}/result?format=stl")
        check(status == 200 and len(body) > 84, "a format conversion from the store's file")

        # A job cancelled through one replica while another runs it: the runner's heartbeat
        # finds the row cancelled and stops; nothing records it done.
        [slow] = submit_all(front, [catenoid(3000, 150, tolerance=1e-12, time_limit=30)])
        check(wait_until(lambda: any(f"job {slow}: running" in r.last_log() for r in replicas), 20),
              "a long job runs")
        runner = [r for r in replicas if f"job {slow}: running" in r.last_log()][0]
        other = [r for r in replicas if r is not runner][0]
        status, body = http(other.http_port, "DELETE", f"/api/v1/jobs/{slow}")
        check(status == 200 and json.loads(body)["state"] == "cancelled",
              f"cancelled through the replica that does not run it ({status})")
        check(wait_until(lambda: f"job {slow}: stopped, no longer held by this replica"
                         in runner.last_log(), 20),
              "the runner's heartbeat saw the cancellation and stopped the job")
        check(job_state(front, slow) == "cancelled" and done_lines(runner.log_text(), slow) == 0,
              "it stays cancelled, never done")

        # 2. SIGTERM with a session open: going_away, reconnect to the other replica.
        holder = asyncio.run(session_phase(front, replicas))
        if holder is not None:
            holder.start()  # raises when it does not come up
            time.sleep(2.5)  # HAProxy's rise 2 at 1 s: it is back in the rotation

        # 3. kill -9 a replica while jobs run.
        long_jobs = [catenoid(3000, 200 + i, tolerance=1e-12, time_limit=2.5) for i in range(4)]
        ids = submit_all(front, long_jobs)
        victim = replicas[0]
        survivor = replicas[1]
        victim_log = victim.last_log

        def victim_running():
            return [i for i in ids if f"job {i}: running" in victim_log()]

        check(wait_until(lambda: bool(victim_running()), 20), "the victim replica runs a job")
        taken = victim_running()[0]
        victim.proc.send_signal(signal.SIGKILL)
        victim.proc.wait(10)
        killed_at = datetime.datetime.now()
        check(done_lines(victim_log(), taken) == 0, "its job was mid-run at the kill -9")
        pending = wait_finished(front, ids, 60)
        check(not pending, f"every job still finished ({len(pending)} pending)")
        states = [job_state(front, i) for i in ids]
        check(states.count("done") == len(ids), f"all {len(ids)} are done ({states})")
        logs = "".join(r.log_text() for r in replicas)
        check(all(done_lines(logs, i) == 1 for i in ids),
              "none ran twice to completion, none was lost (replica logs)")
        again = re.search(rf"^(\S+) \S+ job {taken}: running \(attempt 2", survivor.log_text(),
                          re.MULTILINE)
        check(again is not None, "the killed replica's job was claimed again by the survivor")
        if again:
            # The lease was last renewed at most LEASE/3 before the kill, so it expired at
            # least 2/3 LEASE after it: an earlier claim would have ignored the lease.
            waited = (datetime.datetime.fromisoformat(again.group(1)) - killed_at).total_seconds()
            check(LEASE / 3 <= waited <= LEASE + 5,
                  f"it was claimed again {waited:.2f} s after the kill (lease {LEASE} s)")
        check(pg.query(f"SELECT attempts FROM plateau_jobs WHERE id = '{taken}'") == "2",
              "the store counts two claims of it")
        check(pg.query(f"SELECT owner FROM plateau_jobs WHERE id = '{taken}'").split(":")[1]
              == str(survivor.proc.pid), "it is recorded as the survivor's")

        # 4. The database restarts while jobs run: a submission during the outage is refused
        #    (503, naming the store and --store), and every job accepted before it completes.
        ids = submit_all(front, [catenoid(2000, 300 + i, tolerance=1e-12, time_limit=1.5)
                                 for i in range(3)])
        wait_until(lambda: any(job_state(front, i) == "running" for i in ids), 20)
        pg.stop()
        status, body = http(front, "POST", "/api/v1/jobs", catenoid(150, 400))
        check(status == 503 and b"(--store)" in body and b"job store postgresql://" in body,
              f"during the outage a submission gets 503 naming the store ({status} {body[:160]!r})")
        time.sleep(1.0)
        pg.launch()
        pending = wait_finished(front, ids, 60)
        check(not pending, f"after the restart every accepted job finished ({len(pending)} pending)")
        listed = ", ".join(f"'{i}'" for i in ids)
        check(pg.query(f"SELECT count(*) FROM plateau_jobs WHERE id IN ({listed}) AND "
                       "state = 'done'") == str(len(ids)),
              "the store records every one of them done, none lost")
        status, _ = http(front, "POST", "/api/v1/jobs", catenoid(150, 401))
        check(status == 202, f"submissions are accepted again ({status})")
    finally:
        for r in replicas:
            if r.proc and r.proc.poll() is None:
                r.proc.kill()
                r.proc.wait()
        if haproxy and haproxy.poll() is None:
            haproxy.terminate()
            haproxy.wait()
        pg.stop()
        if FAILED:
            for name in os.listdir(base):
                if name.endswith(".log"):
                    print(f"---- {name} (tail)")
                    print(open(os.path.join(base, name), errors="replace").read()[-3000:])
        shutil.rmtree(base, ignore_errors=True)
    print(f"deploy test took {time.monotonic() - started:.1f} s")
    print(f"{len(PASSED)} passed, {len(FAILED)} failed")
    return 1 if FAILED else 0


if __name__ == "__main__":
    sys.exit(main())
