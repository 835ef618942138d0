"""Batch simulation speed: the paper's contact campaign before and after, and a 4-hour `smasense simulate`.

    taskset -c 1 python bench/sim_bench.py [--minutes-per-run 25] [--before e9a1bca] [--skip-before]

The campaign is 16 babbling runs (plate 20/30/40/50 mm x T_max 85/100/115/130 degC), 25 simulated
minutes each (400 minutes in all), 20 Hz control ticks, one after another on one core, with the
default 10 ms physics step. "Before" runs the same campaign on the code of git revision
``--before`` (checked out into a temporary worktree), in a subprocess on the same core, so both
figures come from one run of this script.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CAMPAIGN = """
import json, sys, time
try:
    from smasense.control.babbling import BabblingParams
except ImportError:                     # revisions before one babbling request served every layout
    from smasense.control.plans import BabblingParams
try:
    from smasense.control.batch import calibrate_thermal, new_sim_rig, simulate_babbling
except ImportError:                     # revisions before the package was regrouped
    from smasense.simulate import calibrate_thermal, new_sim_rig, simulate_babbling
from smasense.rig.sim import SimParams
minutes = float(sys.argv[1])
sim_params = SimParams()
fit, _ = calibrate_thermal(new_sim_rig(0, params=sim_params))
simulate_babbling(BabblingParams(T_max=100.0, duration_s=5.0), seed=0, thermal_model=fit.model, sim_params=sim_params)
wall0, n = time.perf_counter(), 0
for i, plate in enumerate((20.0, 30.0, 40.0, 50.0)):
    for j, T_max in enumerate((85.0, 100.0, 115.0, 130.0)):
        p = BabblingParams(T_max=T_max, plate_mm=plate, duration_s=60 * minutes, seed=4 * i + j)
        samples, _ = simulate_babbling(p, seed=4 * i + j, thermal_model=fit.model, sim_params=sim_params)
        n += len(samples)
wall = time.perf_counter() - wall0
print(json.dumps({"samples": n, "wall_s": round(wall, 2), "sim_s_per_wall_s": round(16 * 60 * minutes / wall)}))
"""


def campaign(backend: Path, minutes: float) -> dict:
    r = subprocess.run([sys.executable, "-c", CAMPAIGN, str(minutes)], capture_output=True, text=True, check=True,
                       env={"PYTHONPATH": str(backend), "PATH": "/usr/bin:/bin"})
    return json.loads(r.stdout.strip().splitlines()[-1])


def before(rev: str, minutes: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        wt = Path(tmp) / "before"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(wt), rev], check=True,
                       capture_output=True)
        try:
            return campaign(wt / "backend", minutes) | {"rev": rev}
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)], capture_output=True)


def simulate_4h(out_dir: Path) -> dict:
    out = out_dir / "four_hours.parquet"
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "smasense.cli", "simulate", "--kind", "babbling", "--duration", "14400",
                    "--t-max", "110", "--plate-mm", "30", "--out", str(out), "--quiet"],
                   check=True, capture_output=True)
    wall = time.perf_counter() - t0
    return {"simulated_s": 14400, "wall_s_including_thermal_calibration_and_file": round(wall, 2),
            "sim_s_per_wall_s": round(14400 / wall), "file_MB": round(out.stat().st_size / 1e6, 1)}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes-per-run", type=float, default=25.0)
    ap.add_argument("--before", default="e9a1bca", help="git revision to compare against")
    ap.add_argument("--skip-before", action="store_true")
    args = ap.parse_args()
    result = {"after": campaign(ROOT / "backend", args.minutes_per_run)}
    if not args.skip_before:
        result["before"] = before(args.before, args.minutes_per_run)
    with tempfile.TemporaryDirectory() as tmp:
        result["simulate_4h"] = simulate_4h(Path(tmp))
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
