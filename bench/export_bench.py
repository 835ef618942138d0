"""Exports: time, size and peak memory per format, for a one-hour and a 24-hour run at 20 Hz.

    python bench/export_bench.py [--long-hours 24] [--skip-long]

Both runs are simulated babbling against a plate 20 mm away (seed 1), with a contact model fitted
on a ten-minute run in the loop, so F_hat and contact are filled as on a real run. Each export is
``smasense export RUN --format F`` in its own process, on SQLite in a temporary folder; the figures
are its wall time (start-up included), the file's size and the process's peak resident memory
(``VmHWM``, which includes the interpreter and the libraries it imports: compare a format's 1-h and
24-h figures to see what grows with the run). MCAP, CSV and Parquet read the samples from an iterator and should not
grow; ``.mat`` holds the columns in memory by design (scipy writes a MATLAB array whole).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FORMATS = ("csv", "parquet", "mcap", "mat")


def make_run(storage, hours: float, estimator, seed: int = 1) -> int:
    from smasense.control.babbling import BabblingParams
    from smasense.control.batch import simulate_babbling
    from smasense.control.thermal import ThermalModel

    rows, _ = simulate_babbling(
        BabblingParams(T_max=110.0, plate_mm=20.0, duration_s=hours * 3600, hold_s=30.0, seed=seed),
        seed=seed,
        thermal_model=ThermalModel(0.9984, 0.096, -0.02, 0.05),
        estimator=estimator,
    )
    run = storage.create_run("babbling", {"plate_mm": 20.0, "duration_s": hours * 3600, "bench": "export_bench"},
                             {"kind": "sim"}, estimator=estimator.describe())
    for start in range(0, len(rows), 5000):
        storage.insert_samples((run["id"], k, rows[k]) for k in range(start, min(len(rows), start + 5000)))
    del rows
    storage.finish_run(run["id"], "completed", "completed")
    return run["id"]


# the CLI in a fresh process, then its high-water mark of resident memory (VmHWM: this process's own,
# unlike ru_maxrss, which a child inherits from the parent it was forked from)
CHILD = ("import sys; from smasense.cli import main; code = main(sys.argv[1:]); "
         "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]; "
         "print('VmHWM_kB', hwm); sys.exit(code)")


def export(url: str, run_id: int, fmt: str, out: Path) -> dict:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", CHILD, "export", str(run_id), "--format", fmt, "--out", str(out),
                        "--db", url, "--quiet"], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"export {fmt} failed: {r.stderr}")
    hwm_kB = int(r.stdout.split("VmHWM_kB")[1].split()[0])
    return {"format": fmt, "seconds": round(wall, 2), "MB": round(out.stat().st_size / 1e6, 2),
            "peak_rss_MB": round(hwm_kB / 1024, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--long-hours", type=float, default=24.0)
    ap.add_argument("--skip-long", action="store_true", help="the one-hour run only")
    args = ap.parse_args()

    from smasense.control.babbling import BabblingParams
    from smasense.control.batch import simulate_babbling
    from smasense.control.thermal import ThermalModel
    from smasense.estimation.live_estimator import LiveEstimator
    from smasense.estimation.registry import Registry
    from smasense.storage import Storage

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        url = f"sqlite:///{tmp / 'bench.db'}"
        storage = Storage(url)
        train_rows, _ = simulate_babbling(
            BabblingParams(T_max=110.0, plate_mm=20.0, duration_s=600.0, hold_s=30.0, seed=0),
            seed=0,
            thermal_model=ThermalModel(0.9984, 0.096, -0.02, 0.05),
        )
        train = storage.import_run("babbling", {"plate_mm": 20.0}, train_rows, rig={"kind": "sim"})["id"]
        reg = Registry(storage)
        model = reg.fit(kind="contact_force", run_ids=[train], inputs=["R", "T", "theta"], degree=3, folds=3,
                        shuffle=False, T_max=None, regimes="none")
        reg.calibrate_threshold(model["id"], objective="f1", contact_floor_N=0.02, high_force_N="auto", run_ids=None)
        estimator = LiveEstimator(contact_force=storage.get_model(model["id"])["document"])
        runs = {"1 h": (1.0, make_run(storage, 1.0, estimator))}
        if not args.skip_long:
            t0 = time.perf_counter()
            runs[f"{args.long_hours:g} h"] = (args.long_hours, make_run(storage, args.long_hours, estimator))
            print(f"made the {args.long_hours:g}-h run in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
        storage.close()
        results = []
        for name, (hours, run_id) in runs.items():
            for fmt in FORMATS:
                row = export(url, run_id, fmt, tmp / f"run{run_id}.{fmt}") | {
                    "run": name,
                    "samples": int(hours * 3600 * 20) + 1,
                }
                results.append(row)
                print(json.dumps(row), file=sys.stderr)
    print("| run | samples | format | time (s) | size (MB) | peak RSS (MB) |")
    print("|---|---|---|---|---|---|")
    for r in results:
        print(f"| {r['run']} | {r['samples']} | {r['format']} | {r['seconds']} | {r['MB']} | {r['peak_rss_MB']} |")


if __name__ == "__main__":
    main()
