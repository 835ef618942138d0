"""Batch simulation speed: simulated seconds per wall second, and the paper's contact campaign (issue 3).

    python bench/sim_bench.py [--minutes-per-run 25]

The campaign is 16 babbling runs (plate 20/30/40/50 mm x T_max 85/100/115/130 degC), 25 simulated
minutes each (400 minutes in all), 20 Hz control ticks, run one after another on one core,
with the default 10 ms physics step and with a 50 ms step (one physics step per control tick).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from smasense.control.plans import BabblingParams
from smasense.simulate import calibrate_thermal, new_sim_rig, simulate_babbling
from smasense.rig.sim import SimParams


def campaign(minutes_per_run: float, physics_dt_s: float) -> dict:
    sim_params = SimParams(physics_dt_s=physics_dt_s)
    fit, _ = calibrate_thermal(new_sim_rig(0, params=sim_params))
    t0 = time.process_time()
    wall0 = time.perf_counter()
    n = 0
    for i, plate in enumerate((20.0, 30.0, 40.0, 50.0)):
        for j, T_max in enumerate((85.0, 100.0, 115.0, 130.0)):
            p = BabblingParams(T_max=T_max, plate_mm=plate, duration_s=60 * minutes_per_run, seed=4 * i + j)
            samples, _ = simulate_babbling(p, seed=4 * i + j, thermal_model=fit.model, sim_params=sim_params)
            n += len(samples)
    cpu, wall = time.process_time() - t0, time.perf_counter() - wall0
    sim_s = 16 * 60 * minutes_per_run
    return {"physics_dt_s": physics_dt_s, "simulated_min": 16 * minutes_per_run, "samples": n,
            "cpu_s": round(cpu, 2), "wall_s": round(wall, 2), "sim_s_per_wall_s": round(sim_s / wall, 0)}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes-per-run", type=float, default=25.0)
    args = ap.parse_args()
    out = [campaign(args.minutes_per_run, dt) for dt in (0.01, 0.05)]
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
