"""The twin's speed end to end, on one core (issue 32 part 7: 2,400x real time for one coil, 1,000x for four).

    taskset -c 0 .venv/bin/python bench/twin_speed.py --params examples/twin_group_rig.toml --data DIR [--rounds 3]

Four coils: each recording of ``DIR`` through the two-limb twin as ``smasense twin replay`` runs it, in-process:
the file parsed, its command replayed from its first temperatures, the simulated columns written as CSV.
One coil: the closed loop as ``smasense simulate --kind babbling`` runs it, in-process: a thermal calibration,
an hour of babbling under the supervisor on the one-coil rig with the twin's parameters, its samples written as
Parquet. Each figure is simulated time over wall time, the best of ``--rounds`` (the machine's speed swings).
The compiled kernels load from their cache before the clock starts.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from smasense.control.babbling import BabblingParams
from smasense.control.batch import simulate_babbling
from smasense.datasets.exports import write_samples
from smasense.rig.base import SimClock
from smasense.rig.sim import load_params
from smasense.rig.sim.rig import SimulatedRig
from smasense.twin import files, recording, replay


def replay_file(path: Path, twin: replay.Twin, out: Path) -> tuple[float, float]:
    """(simulated s, wall s) of one recording through the twin, parse to CSV."""
    t0 = time.perf_counter()
    rec = recording.load(path)
    sim = replay.replay(rec, twin)
    replay.write_csv(out, replay.as_recorded(rec, sim))
    return float(rec.t[-1] - rec.t[0]), time.perf_counter() - t0


def one_coil_hour(params_file: Path, out: Path) -> tuple[float, float]:
    """(simulated s, wall s) of ``simulate --kind babbling --duration 3600`` on the twin's parameters."""
    t0 = time.perf_counter()
    p = BabblingParams(duration_s=3600.0)
    samples, _ = simulate_babbling(p, seed=0, sim_params=load_params(params_file))
    write_samples(samples, out)
    return 3600.0, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", type=Path, required=True, help="a twin's TOML (smasense twin fit)")
    ap.add_argument("--data", type=Path, required=True, help="the ezloophw recordings")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    twin = files.read(args.params)[0]
    SimulatedRig(seed=0, clock=SimClock(None))            # the kernels from their cache, before any clock
    recordings = sorted(args.data.glob("*.csv"))
    best: dict[str, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.rounds):
            for path in recordings:
                sim_s, wall = replay_file(path, twin, Path(tmp) / "replay.csv")
                if path.name not in best or wall < best[path.name][1]:
                    best[path.name] = (sim_s, wall)
            sim_s, wall = one_coil_hour(args.params, Path(tmp) / "run.parquet")
            if "one coil" not in best or wall < best["one coil"][1]:
                best["one coil"] = (sim_s, wall)
    four = [v for k, v in best.items() if k != "one coil"]
    report = {
        "four coils, replay per file": {k: {"simulated_s": round(s, 1), "wall_s": round(w, 3),
                                            "x_real_time": round(s / w)} for k, (s, w) in best.items()
                                        if k != "one coil"},
        "four coils, all files": round(sum(s for s, _ in four) / sum(w for _, w in four)),
        "one coil, closed loop (simulate, 1 h)": {"wall_s": round(best["one coil"][1], 2),
                                                  "x_real_time": round(3600.0 / best["one coil"][1])},
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
