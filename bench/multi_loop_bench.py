"""A rig with four actuators at 100 Hz: loop rate, viewers, storage, and the live estimators' cost.

    python bench/multi_loop_bench.py [--seconds 20] [--viewers 10]

(1) ``smasense serve --rig sim:two-limbs --rate-hz 100`` in real time on loopback, a manual run with two
coils heating, ``--viewers`` WebSocket viewers taking every row with its acquisition time: the loop's
achieved rate, overruns, the run's samples against the ticks it ran for (nothing dropped), the
recorder's drops, the viewers' rows a second and the acquisition-to-viewer latency p50/p99.
(2) In process: two contact-force models on named columns (one per limb, fitted on pushes), active
together; the per-tick cost of filling both limbs' F_hat and contact, against the 10 ms tick.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.common import Server, cpu_s, pct, viewers  # noqa: E402


def loop_rate(seconds: float, n_viewers: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        srv = Server(tmp, "--rig", "sim:two-limbs", "--rate-hz", "100", "--seed", "1")
        try:
            c = httpx.Client(base_url=srv.url, timeout=20)
            time.sleep(2)
            run = c.post("/api/runs", json={"kind": "manual", "params": {}}).json()
            c.post("/api/rig/output", json={"voltage": {"limb0_fwd": 1.8, "limb1_rev": 1.8}})
            cpu0, wall0 = cpu_s(srv.proc.pid), time.monotonic()
            ticks0 = c.get("/api/rig").json()["ticks"]
            lat: list[float] = []
            counts = asyncio.run(viewers(srv.port, n_viewers, seconds, lat))
            state = c.get("/api/rig").json()
            wall = time.monotonic() - wall0
            ticks = state["ticks"] - ticks0
            run = c.post(f"/api/runs/{run['id']}/stop").json()
            return {"rig": "sim:two-limbs", "columns": len(state["columns"]), "target_hz": 100, "viewers": n_viewers,
                    "seconds": round(wall, 1), "achieved_hz_mean": round(ticks / wall, 1),
                    "overruns": state["overruns"], "run_samples": run["n_samples"],
                    "recorder_dropped": state["recorder"]["dropped"], "recorder_errors": state["recorder"]["errors"],
                    "server_cpu_percent_of_one_core": round(100 * (cpu_s(srv.proc.pid) - cpu0) / wall, 1),
                    "loop_thread_cpu_percent": round(100 * state["cpu_fraction"], 1),
                    "rows_per_viewer_per_s": round(statistics.mean(counts) / seconds, 1),
                    "latency_p50_ms": round(1000 * pct(lat, 0.5), 1), "latency_p99_ms": round(1000 * pct(lat, 0.99), 1)}
        finally:
            srv.close()


def estimator_cost(repeats: int = 20000) -> dict:
    import numpy as np
    from fastapi.testclient import TestClient

    from smasense.api.app import create_app
    from smasense.config import Settings

    with tempfile.TemporaryDirectory() as tmp:
        app = create_app(Settings(rig="sim:two-limbs", sim_speed=200, db_url=f"sqlite:///{tmp}/e.db", sim_seed=2))
        with TestClient(app, base_url="http://127.0.0.1") as c:       # a name the server answers
            session = app.state.session
            run = c.post("/api/runs", json={"kind": "contact_test", "params": {}}).json()
            c.post("/api/rig/output", json={"voltage": {"limb0_fwd": 2.0, "limb1_fwd": 2.0}})
            rng = np.random.default_rng(0)
            for k in range(20):
                t = (c.get("/api/rig").json()["last_sample"] or {}).get("t") or 0.0
                while ((c.get("/api/rig").json()["last_sample"] or {}).get("t") or 0.0) < t + 4.0:
                    time.sleep(0.01)
                c.post("/api/rig/sim/push", json={"force_N": float(rng.uniform(0.005, 0.02)), "duration_s": 2.0,
                                                  "limb": "limb0" if k % 2 else "limb1"})
            c.post(f"/api/runs/{run['id']}/stop")
            ids = []
            for limb in ("limb0", "limb1"):
                m = c.post("/api/models", json={"kind": "contact_force", "run_ids": [run["id"]], "degree": 3,
                                                "inputs": [f"T.{limb}_fwd", f"T.{limb}_rev", f"R.{limb}_fwd",
                                                           f"R.{limb}_rev", f"theta.{limb}"],
                                                "target": f"F_ext.{limb}", "regimes": "none"}).json()
                th = c.post(f"/api/models/{m['id']}/threshold", json={"objective": "f1", "contact_floor_N": 0.004})
                if th.status_code != 200:
                    raise RuntimeError(f"threshold of model {m['id']}: {th.text}")
                c.post(f"/api/models/{m['id']}/activate")
                ids.append(m["id"])
            est = session.estimator
            sample = dict(session.last_sample)
            t0 = time.perf_counter()
            for _ in range(repeats):
                est.apply(sample)
            per = (time.perf_counter() - t0) / repeats
            return {"models": ids, "inputs_per_model": 5, "degree": 3, "per_tick_us": round(per * 1e6, 1),
                    "percent_of_a_10ms_tick": round(100 * per / 0.01, 2), "described": est.describe()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--viewers", type=int, default=10)
    args = ap.parse_args()
    print(json.dumps({"loop": loop_rate(args.seconds, args.viewers)}, indent=1))
    print(json.dumps({"estimators": estimator_cost()}, indent=1))


if __name__ == "__main__":
    main()
