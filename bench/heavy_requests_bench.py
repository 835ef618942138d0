"""The control loop while the largest requests the bounds allow are served (docs/reliability.md,
"Requests that size work"): a T_max sweep and a family comparison each sized to just under the
fitting budget (limits.MAX_FIT_WORK_S), and whole-run CSV and Parquet exports of a 4-hour run.

    .venv/bin/python bench/heavy_requests_bench.py

A real ``smasense serve`` at 20 Hz on the simulated rig (real time) with a manual run recording; one
viewer receives every row with its acquisition time while each request runs. Datasets come from
``smasense simulate`` and are uploaded as a user would.
"""

from __future__ import annotations

import asyncio
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.common import Server, print_table, watch  # noqa: E402
from smasense import limits  # noqa: E402
from smasense.estimation.training import fit_cost_s  # noqa: E402


def simulate(out: Path, *args: str) -> Path:
    subprocess.run([sys.executable, "-m", "smasense.cli", "simulate", *args, "--out", str(out), "--quiet"], check=True)
    return out


def during(server: Server, name: str, request) -> dict:
    """Run ``request`` on a thread while a viewer watches the loop; the loop's figures and the request's."""
    result: dict = {}

    def go() -> None:
        t0 = time.monotonic()
        r = request()
        result.update(status=r.status_code, seconds=time.monotonic() - t0, bytes=len(r.content))

    t = threading.Thread(target=go)
    with httpx.Client(base_url=server.url, timeout=600) as c:
        before = c.get("/api/rig").json()
        t.start()
        seen = []
        while t.is_alive():
            seen.append(asyncio.run(watch(server.url.replace("http", "ws") + "/ws/stream", 5.0)))
        t.join()
        after = c.get("/api/rig").json()
    rows = sum(s["rows"] for s in seen)
    return {"request": name, **result, "rows_seen": rows, "tick_p99_ms": max(s["tick_p99_ms"] for s in seen),
            "tick_max_ms": max(s["tick_max_ms"] for s in seen),
            "silence_max_ms": max(s["stream_silence_max_ms"] for s in seen),
            "overruns": after["overruns"] - before["overruns"],
            "watchdog_trips": after["safety"]["watchdog_trips"] - before["safety"]["watchdog_trips"]}


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--only", help="run only the requests whose name contains this")
    only = ap.parse_args().only
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        files = [simulate(tmp / f"plate{p}.csv", "--plate-mm", str(p), "--t-max", "130", "--duration", "1500",
                          "--hold-s", "30", "--seed", str(p)) for p in (20, 30, 40, 50)]
        long = simulate(tmp / "long.csv", "--t-max", "110", "--duration", str(4 * 3600), "--seed", "9")
        server = Server(str(tmp), "--seed", "3")
        try:
            with httpx.Client(base_url=server.url, timeout=600) as c:
                ids = [c.post("/api/datasets", files={"file": (f.name, f.read_bytes(), "text/csv")}).json()["id"]
                       for f in files]
                long_id = c.post("/api/datasets", files={"file": (long.name, long.read_bytes(), "text/csv")}).json()[
                    "id"
                ]
                rows = sum(c.get(f"/api/runs/{i}").json()["n_samples"] for i in ids)
                c.post("/api/runs", json={"kind": "manual"})
                c.post("/api/rig/output", json={"voltage": 1.5})
                # the largest sweep under the budget: 15 levels, degree 6, as many folds as fit
                folds = max(f for f in range(2, limits.MAX_FOLDS + 1)
                            if fit_cost_s(rows, 15 * 2 * f, "poly", 2, 6) <= limits.MAX_FIT_WORK_S)
                sweep = {"run_ids": ids, "T_max_from": 60, "T_max_to": 130, "step": 5, "degree": 6, "folds": folds}
                fam_folds = max(f for f in range(2, limits.MAX_FOLDS + 1)
                                if sum(fit_cost_s(min(rows, 500_000), f, fam, 3, 3, 0 if fam == "poly" else 2)
                                       for fam in ("poly", "history", "gbm", "mlp")) <= limits.MAX_FIT_WORK_S)
                fam = {"kind": "contact_force", "run_ids": ids, "inputs": ["T", "R", "theta"], "folds": fam_folds,
                       "max_samples": 500_000}
            requests = [
                ("idle (nothing requested)", lambda: (time.sleep(10), httpx.Response(200))[1]),
                (f"T_max sweep, {rows} rows, degree 6, 15 levels, {folds} folds",
                       lambda: httpx.post(server.url + "/api/analysis/operating-limit", json=sweep, timeout=900)),
                (f"families x4, {rows} rows, {fam_folds} folds",
                       lambda: httpx.post(server.url + "/api/analysis/families", json=fam, timeout=900)),
                ("CSV export, 4 h run (288,001 rows)",
                       lambda: httpx.get(server.url + f"/api/runs/{long_id}/samples?format=csv", timeout=900)),
                ("Parquet export, 4 h run",
                       lambda: httpx.get(server.url + f"/api/runs/{long_id}/samples?format=parquet", timeout=900)),
            ]
            out = [during(server, name, call) for name, call in requests if not only or only in name]
        finally:
            server.close()
    keys = ["request", "status", "seconds", "bytes", "rows_seen", "tick_p99_ms", "tick_max_ms", "silence_max_ms",
            "overruns", "watchdog_trips"]
    print_table(out, keys)


if __name__ == "__main__":
    main()
