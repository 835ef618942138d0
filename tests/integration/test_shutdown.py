"""Stops that stop, with a real server process: SIGTERM/SIGINT end the run ``stopped`` with every
sample written; ``kill -9`` leaves it ``interrupted`` at the next start with every sample older than
the recorder's batch interval in the database. (Exit times are measured in bench/reliability_bench.py.)"""

import json
import signal
import threading
import time

import pytest
from websockets.sync.client import connect

from tests.waiting import wait_for

BATCH_INTERVAL_S = 0.25          # Recorder.max_delay_s: samples older than this have been written


def n_samples(c) -> int:
    return (c.get("/api/rig").json()["run"] or {}).get("n_samples", 0)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_the_run_cleanly_with_every_sample(start_server, sig):
    srv = start_server(args=["--sim-speed", "5", "--seed", "4", "--rate-hz", "50"])
    # close_timeout: once the server has gone, the closing handshake has no one to answer it (the default waits 10 s)
    with (
        srv.client() as c,
        connect(srv.ws_url, open_timeout=10, close_timeout=0.5) as viewer,
    ):  # a viewer must not hold the exit
        viewer.recv(timeout=10)
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post("/api/rig/output", json={"voltage": 1.5})
        wait_for(lambda: n_samples(c) >= 200, "200 samples")
        seen = n_samples(c)
        srv.proc.send_signal(sig)
        # uvicorn shuts down gracefully, then re-raises the signal it caught: the exit status says which
        assert srv.proc.wait(timeout=10) in (0, 130, -sig), "the server exits"
    srv.proc = None
    srv.start()
    with srv.client() as c:
        got = c.get(f"/api/runs/{run['id']}").json()
        exported = c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]
    assert got["status"] == "stopped" and "shut down" in got["end_reason"], got
    assert got["n_samples"] == len(exported) >= seen, "every sample flushed"
    ts = [r["t"] for r in exported]
    assert ts == sorted(ts) and all(b - a < 0.03 for a, b in zip(ts, ts[1:])), "no gap in the record"


def test_kill_9_leaves_the_run_interrupted_with_every_sample_older_than_the_batch_interval(start_server):
    srv = start_server(args=["--sim-speed", "1", "--seed", "6", "--rate-hz", "50"])
    received: list[tuple[float, float]] = []        # (sample t, acquisition wall time)
    stop = threading.Event()
    subscribed = threading.Event()

    def watch():
        with connect(srv.ws_url, open_timeout=10, close_timeout=0.5) as ws:     # the server is killed under it
            ws.recv(timeout=10)
            ws.send(json.dumps({"type": "subscribe", "timing": True}))
            subscribed.set()
            while not stop.is_set():
                try:
                    m = json.loads(ws.recv(timeout=1))
                except (TimeoutError, Exception):
                    break
                if m.get("type") == "samples" and m.get("run_id") is not None:
                    received.extend((r["t"], w) for r, w in zip(m["rows"], m["acquired_unix"]))

    reader = threading.Thread(target=watch)
    reader.start()
    assert subscribed.wait(10)
    with srv.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post("/api/rig/output", json={"voltage": 1.2})
        wait_for(lambda: len(received) >= 150, "150 streamed samples")
    t_kill = time.time()
    srv.proc.kill()                                   # SIGKILL: nothing runs after this
    srv.proc.wait()
    srv.proc = None
    stop.set()
    reader.join(timeout=10)
    srv.start()
    with srv.client() as c:
        got = c.get(f"/api/runs/{run['id']}").json()
        stored = {round(r["t"], 6) for r in c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]}
    assert got["status"] == "interrupted" and got["n_samples"] == len(stored)
    old = [t for t, wall in received if wall < t_kill - BATCH_INTERVAL_S - 0.1]   # 0.1 s for the write itself
    assert len(old) > 100
    missing = [t for t in old if round(t, 6) not in stored]
    assert not missing, f"{len(missing)} samples older than the batch interval lost: {missing[:5]}"


def _gone(pids: list[int]) -> bool:
    import psutil

    return not [p for p in pids if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]


def test_a_killed_server_takes_its_import_worker_with_it(start_server):
    """kill -9 of a server that imported a file: its spawned import worker (and multiprocessing's resource
    tracker beside it) end too, instead of living on, parented to init, for ever."""
    import psutil

    srv = start_server()
    with srv.client() as c:
        r = c.post("/api/datasets", files={"file": ("x.csv", b"t,T,theta,R\n0,25,10,1.8\n0.05,25,10,1.8\n")})
        assert r.status_code == 201, r.text
    children = [p.pid for p in psutil.Process(srv.proc.pid).children(recursive=True)]
    assert children, "the import ran in a worker process"
    srv.proc.kill()
    srv.proc.wait(timeout=30)
    srv.proc = None
    wait_for(lambda: _gone(children), f"the server's workers {children} to end", timeout_s=30)


def test_a_killed_command_takes_its_task_pool_with_it(tmp_path):
    import subprocess
    import sys

    import psutil

    script = ("from smasense.tasks import Tasks\nimport time\nt = Tasks(workers=2)\nt.map(abs, [1, 2])\n"
              "print('ready', flush=True)\ntime.sleep(600)\n")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        children = [p.pid for p in psutil.Process(proc.pid).children(recursive=True)]
        assert len(children) >= 2, children
        proc.kill()
        proc.wait(timeout=30)
        wait_for(lambda: _gone(children), f"the pool's workers {children} to end", timeout_s=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
