"""The control loop with both cores busy: tick timing, stream silence and watchdog trips, with and
without two CPU-bound processes beside the server (docs/reliability.md, "Under CPU load").

    .venv/bin/python bench/loaded_loop_bench.py [--seconds 60] [--rate-hz 20] [--hogs 2] [--cold-only]

A real ``smasense serve`` on loopback with the simulated rig at real time, a manual run at 1.5 V,
one WebSocket viewer asking for every row with its acquisition time. Per scenario it reports the
gaps between consecutive acquisitions (the loop's tick-to-tick time), the longest silence between
two stream messages at the viewer, the watchdog's trips and the loop's overruns.

``cold start``: a server whose numba cache is empty (as in a fresh clone), with both cores busy;
the watchdog's trips and the faults in its first seconds, and how long it took to answer.
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import os
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.common import Server, print_table, watch  # noqa: E402


def hog(stop_at: float) -> None:
    """One core's worth of pure-Python work (a lab PC compiling, a notebook fitting)."""
    x = 0
    while time.time() < stop_at:
        for k in range(10_000):
            x += k * k


def scenario(name: str, seconds: float, rate_hz: float, hogs: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        server = Server(tmp, "--rate-hz", str(rate_hz), "--seed", "3")
        procs = []
        try:
            with httpx.Client(base_url=server.url, timeout=30) as c:
                run = c.post("/api/runs", json={"kind": "manual"}).json()
                c.post("/api/rig/output", json={"voltage": 1.5})
                before = c.get("/api/rig").json()
                stop_at = time.time() + seconds + 2
                procs = [mp.Process(target=hog, args=(stop_at,)) for _ in range(hogs)]
                for p in procs:
                    p.start()
                out = asyncio.run(watch(server.url.replace("http", "ws") + "/ws/stream", seconds))
                after = c.get("/api/rig").json()
                c.post(f"/api/runs/{run['id']}/stop")
            out |= {
                "scenario": name,
                "watchdog_trips": after["safety"]["watchdog_trips"] - before["safety"]["watchdog_trips"],
                "overruns": after["overruns"] - before["overruns"],
                "faults": after["safety"]["faults"] - before["safety"]["faults"],
                "achieved_rate_hz": after["achieved_rate_hz"],
                "loop_cpu": after["cpu_fraction"],
            }
            return out
        finally:
            for p in procs:
                p.join(timeout=seconds + 10)
            server.close()


def cold_start(hogs: int, settle_s: float = 5.0) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        stop_at = time.time() + 120
        procs = [mp.Process(target=hog, args=(stop_at,)) for _ in range(hogs)]
        for p in procs:
            p.start()
        try:
            t0 = time.monotonic()
            server = Server(tmp, "--seed", "3", env={"NUMBA_CACHE_DIR": f"{tmp}/numba-cache"})
            up_s = time.monotonic() - t0
            try:
                with httpx.Client(base_url=server.url, timeout=30) as c:
                    first = c.get("/api/rig").json()["ticks"]
                    time.sleep(settle_s)
                    state = c.get("/api/rig").json()
                return {"up_s": up_s, "ticks_at_health": first, "watchdog_trips": state["safety"]["watchdog_trips"],
                        "faults": state["safety"]["faults"], "overruns": state["overruns"]}
            finally:
                server.close()
        finally:
            for p in procs:
                p.terminate()
                p.join()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rate-hz", type=float, default=20.0)
    ap.add_argument("--hogs", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--cold-only", action="store_true")
    args = ap.parse_args()
    print("cold start (empty numba cache, both cores busy):", cold_start(args.hogs))
    if args.cold_only:
        return
    rows = [scenario("idle machine", args.seconds, args.rate_hz, 0),
            scenario(f"{args.hogs} CPU-bound processes", args.seconds, args.rate_hz, args.hogs)]
    keys = ["scenario", "rows", "tick_p50_ms", "tick_p99_ms", "tick_p999_ms", "tick_max_ms", "stream_silence_max_ms",
            "overruns", "watchdog_trips", "faults", "achieved_rate_hz"]
    print_table(rows, keys)


if __name__ == "__main__":
    main()
