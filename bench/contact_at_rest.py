"""The paper's demo as a new user runs it, then left alone: what the live contact indicator says with nothing
touching (issue 47, part 1).

    .venv/bin/python bench/contact_at_rest.py [--seeds 1 2 3] [--rest-s 600] [--babble-s 1800] [--speed 60]
        [--free SETPOINTS HOLD_S] [--family poly|history|gbm|mlp] [--confirm-s 0.25]

Per seed, a real ``smasense serve`` on a fresh database (the simulated rig at ``--speed``), the README's REST
sequence to a thresholded, active contact model (thermal calibration, model, supervisor at 110 degC, free
babbling (``--free``: the paper's and the workflow's 10 setpoints x 60 s by default), the 2 x 2 plate
campaign, the contact model on T, R and theta, the F1-best threshold floored by the no-contact spread); then:

- the limb at rest, no plate, nothing touching, for ``--rest-s`` of rig time: the share of ticks whose
  ``contact`` is none (0), contact (1 or more), or unknown (null: the inputs outside what the model was
  trained on);
- a finger push of 0.2 N for 1.5 s: whether the indicator sees it;
- the reflex armed (limit 0.05 N; ``--confirm-s``: how long the estimate must stay over it before the cut, the
  server's default unless given) through ``--babble-s`` of free babbling with nothing touching: its firings.

The rule, written before the runs (the issue's): at rest the indicator reads none on at least 99 % of the
ticks it judges, and never contact on more than 1 %; the push is detected; the reflex fires 0 times.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.common import free_port  # noqa: E402


def wait(c: httpx.Client, path: str, key: str, value, timeout_s: float = 900.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while True:
        r = c.get(path).json()
        if r.get(key) == value:
            return r
        if time.monotonic() > deadline:
            raise TimeoutError(f"{path}: {key} not {value} after {timeout_s} s: {r}")
        time.sleep(0.2)


def rig_t(c: httpx.Client) -> float:
    return c.get("/api/rig").json()["last_sample"]["t"]


def wait_rig(c: httpx.Client, until_t: float) -> None:
    while rig_t(c) < until_t:
        time.sleep(0.2)


def levels_since(c: httpx.Client, t0: float, column: str = "contact") -> dict:
    rows = c.get("/api/stream/history", params={"max_points": 1_000_000}).json()["rows"]
    values = [r.get(column) for r in rows if r["t"] >= t0]
    judged = [v for v in values if v is not None]
    return {"ticks": len(values), "unknown": len(values) - len(judged), "none": sum(v == 0 for v in judged),
            "contact": sum(v >= 1 for v in judged),
            "F_hat_max": max((r["F_hat"] for r in rows if r["t"] >= t0 and r.get("F_hat") is not None),
                             default=None)}


def excursions(c: httpx.Client, t0: float, limit_N: float) -> list[int]:
    """The runs of consecutive ticks since ``t0`` whose estimate is over ``limit_N`` with the indicator at
    contact: what an armed reflex at that limit would fire on, and for how long."""
    rows = c.get("/api/stream/history", params={"max_points": 1_000_000}).json()["rows"]
    out, n = [], 0
    for r in rows:
        if r["t"] < t0:
            continue
        over = r.get("F_hat") is not None and r["F_hat"] > limit_N and (r.get("contact") or 0) >= 1
        if over:
            n += 1
        elif n:
            out.append(n)
            n = 0
    return out + ([n] if n else [])


def demo(seed: int, speed: float, rest_s: float, babble_s: float, free_setpoints: int = 10,
         free_hold_s: float = 60.0, family: str = "poly", confirm_s: float | None = None) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="contact-at-rest-"))
    port = free_port()
    env = {**os.environ, "SMASENSE_OVERRUN_LIMIT_S": "60", "SMASENSE_RECENT_S": str(max(rest_s, babble_s) + 600)}
    proc = subprocess.Popen([sys.executable, "-m", "smasense.cli", "serve", "--port", str(port), "--db",
                             f"sqlite:///{tmp / 'db.sqlite'}", "--sim-speed", str(speed), "--seed", str(seed),
                             "--log-level", "warning"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=600) as c:
            deadline = time.monotonic() + 120
            while True:
                try:
                    if c.get("/api/health").status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                if time.monotonic() > deadline:
                    raise TimeoutError("server did not start")
                time.sleep(0.2)
            post = c.post
            cal = post("/api/runs", json={"kind": "thermal_calibration"}).json()
            wait(c, f"/api/runs/{cal['id']}", "status", "completed")
            tm = post("/api/thermal-models", json={"run_ids": [cal["id"]], "input": "V"}).json()
            post(f"/api/thermal-models/{tm['id']}/activate", json={"T_max": 110, "gamma": 0.8})
            free = post("/api/runs", json={"kind": "babbling", "params": {"T_max": 110, "n_setpoints": free_setpoints,
                                                                          "hold_s": free_hold_s}}).json()
            wait(c, f"/api/runs/{free['id']}", "status", "completed")
            c.put("/api/rig/sim", json={"plate_mm": 30})
            camp = post("/api/campaigns", json={"plate_mm": [20, 30], "T_max": [100, 115],
                                                "params": {"n_setpoints": 4, "hold_s": 20}}).json()
            camp = wait(c, f"/api/campaigns/{camp['id']}", "status", "completed")
            runs = [free["id"], *camp["run_ids"]]          # contact, and none (as the workflow trains it)
            model = post("/api/models", json={"kind": "contact_force", "run_ids": runs, "family": family,
                                              "inputs": ["T", "R", "theta"]}).json()
            cal_t = post(f"/api/models/{model['id']}/threshold", json={"objective": "f1"}).json()
            post(f"/api/models/{model['id']}/activate")
            c.put("/api/rig/sim", json={"plate_mm": None})
            # at rest: the heat of the campaign gone first (the limb cools for a minute), then counted
            t0 = rig_t(c) + 60.0
            wait_rig(c, t0 + rest_s)
            rest = levels_since(c, t0)
            t_push = rig_t(c)
            post("/api/rig/sim/push", json={"force_N": 0.2, "duration_s": 1.5})
            wait_rig(c, t_push + 5.0)
            push = levels_since(c, t_push)
            law_args = {} if confirm_s is None else {"confirm_s": confirm_s}
            armed = post("/api/reflex", json={"limit_N": 0.05} | law_args)
            armed.raise_for_status()
            t_babble = rig_t(c)
            babble = post("/api/runs", json={"kind": "babbling", "params": {"n_setpoints": max(1, int(babble_s // 60)),
                                                                            "hold_s": 60, "seed": seed}}).json()
            wait(c, f"/api/runs/{babble['id']}", "status", "completed", timeout_s=3600)
            reflex = c.get("/api/reflex").json()
            # each armed limb lists its last 50 firings: 50 reads "50 or more"
            firings = [f for arm in (reflex.get("armed") or {}).values() for f in arm.get("firings", [])]
            classifier = cal_t.get("document", cal_t).get("classifier") if isinstance(cal_t, dict) else None
            law = next(iter(armed.json()["armed"].values()))
            return {"seed": seed, "family": family, "confirm_s": law.get("confirm_s"),
                    "thresholds_N": (classifier or {}).get("thresholds_N"),
                    "spread_N": (classifier or {}).get("no_contact_spread_N"), "rest": rest,
                    "push_seen": push["contact"] > 0, "push_F_hat_max": push["F_hat_max"],
                    "reflex_firings": len(firings), "reflex_unjudged_ticks": sum(
                        arm.get("unjudged_ticks", 0) for arm in (reflex.get("armed") or {}).values()),
                    "firings": [{k: f.get(k) for k in ("t_s", "F_hat_N", "F_ext_N", "run_id")} for f in firings[:10]],
                    "babble_F_hat": levels_since(c, t_babble),
                    "babble_excursions_ticks": excursions(c, t_babble, 0.05),
                    "push_excursions_ticks": excursions(c, t_push, 0.05) if push["contact"] else [],
                    "estimator": c.get("/api/rig").json()["estimator"]}
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--rest-s", type=float, default=600.0)
    ap.add_argument("--babble-s", type=float, default=1800.0)
    ap.add_argument("--speed", type=float, default=60.0)
    ap.add_argument("--free", type=float, nargs=2, default=[10, 60.0], metavar=("SETPOINTS", "HOLD_S"),
                    help="the free babbling run the model trains on: the paper's ten setpoints held a minute each "
                         "(the workflow's), or the README's 6 x 30 s")
    ap.add_argument("--family", default="poly", choices=["poly", "history", "gbm", "mlp"],
                    help="the contact model's family: the paper's memoryless polynomial, or one with play-operator "
                         "features of the past (history, and the learned ones on the same features)")
    ap.add_argument("--confirm-s", type=float, default=None,
                    help="the reflex's confirmation time, s (default: the server's)")
    args = ap.parse_args()
    for seed in args.seeds:
        print(json.dumps(demo(seed, args.speed, args.rest_s, args.babble_s, int(args.free[0]), args.free[1],
                              args.family, args.confirm_s)), flush=True)


if __name__ == "__main__":
    main()
