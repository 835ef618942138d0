"""One-coil batch simulation speed, before and after a change, on one core and in-process.

    taskset -c 0 .venv/bin/python bench/one_coil_speed.py --before REV [--rounds 2] [--runs 8]

Each side (this tree, and revision REV checked out into a temporary worktree) runs in a fresh process:
a thermal calibration, one warm-up run, then ``--runs`` 5-minute babbling runs against a 30 mm plate at
T_max 115 degC, each timed; the sides alternate ``--rounds`` times. Prints the minimum and median wall time
of each. The minimum is the figure to compare on a noisy machine; the medians say how noisy it was.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

RUNS = """
import json, sys, time
try:
    from smasense.control.babbling import BabblingParams
except ImportError:                     # revisions before one babbling request served every layout
    from smasense.control.plans import BabblingParams
from smasense.control.batch import calibrate_thermal, new_sim_rig, simulate_babbling
from smasense.rig.sim import SimParams
sp = SimParams()
fit, _ = calibrate_thermal(new_sim_rig(0, params=sp))
simulate_babbling(BabblingParams(T_max=100.0, duration_s=5.0), seed=0, thermal_model=fit.model, sim_params=sp)
walls = []
for k in range(int(sys.argv[1])):
    p = BabblingParams(T_max=115.0, plate_mm=30.0, duration_s=300, seed=3)
    t0 = time.perf_counter()
    simulate_babbling(p, seed=3, thermal_model=fit.model, sim_params=sp)
    walls.append(time.perf_counter() - t0)
print(json.dumps(walls))
"""


def side(backend: Path, runs: int) -> list[float]:
    r = subprocess.run([sys.executable, "-c", RUNS, str(runs)], capture_output=True, text=True, check=True,
                       env={"PYTHONPATH": str(backend), "PATH": "/usr/bin:/bin"})
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True, help="the revision to compare against")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--runs", type=int, default=8)
    args = ap.parse_args()
    out: dict[str, list[float]] = {"after": [], "before": []}
    with tempfile.TemporaryDirectory() as tmp:
        wt = Path(tmp) / "before"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(wt), args.before], check=True,
                       capture_output=True)
        try:
            for _ in range(args.rounds):
                out["after"].append(min(side(ROOT / "backend", args.runs)))
                out["before"].append(min(side(wt / "backend", args.runs)))
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)], capture_output=True)
    print(json.dumps({k: {"min_s_per_round": [round(x, 3) for x in v], "min_s": round(min(v), 3)}
                      for k, v in out.items()} | {"before_rev": args.before}, indent=2))


if __name__ == "__main__":
    main()
