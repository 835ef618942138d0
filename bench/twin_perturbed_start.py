"""Does the twin's identification hang on where it starts? (issue 48, part 2.)

The same fit on the same recordings twice: once from the recordings' own reading (:func:`identify.starts`'
first start), once from that start moved by ``--perturb`` (1 % by default: every value fitted as a logarithm
multiplied by 1 + p, every other moved by p of its range). One start each, the fit's default evaluation
budget. For each fitted value: both results, the first fit's local interval (its ``s^2 (J^T J)^-1`` sd) and
the difference in units of it; and how each start ended (converged by scipy's ftol/xtol/gtol, or stopped at
the budget). The rule, written before the run: the identification holds where every value's difference lies
within twice the larger of the two fits' sd.

    .venv/bin/python bench/twin_perturbed_start.py FILE [FILE ...] [--perturb 0.01] [--max-evaluations 60]
        [--method lsq|powell]
"""

from __future__ import annotations

import argparse
import json
import time

from smasense.tasks import Tasks
from smasense.twin import identify, recording


def fit_from(job: tuple) -> identify.Fit:
    """One fit from one start (a worker process's job): (files, start values, evaluations, method)."""
    files, values, max_nfev, method = job
    return identify.fit([recording.load(f) for f in files], start_values=[values], max_nfev=max_nfev, workers=1,
                        method=method)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+", help="ezloophw recordings of the two-limb rig")
    ap.add_argument("--perturb", type=float, default=0.01)
    ap.add_argument("--max-evaluations", type=int, default=60)
    ap.add_argument("--workers", type=int, default=2, help="processes: the two fits side by side (default 2)")
    ap.add_argument("--method", choices=identify.METHODS, default="lsq", help="each start's search (twin fit's)")
    args = ap.parse_args()
    recs = [recording.load(f) for f in args.files]
    first = {f.name: f.start for f in identify.FREE}
    moved = {f.name: (v * (1 + args.perturb) if f.log else min(f.hi, v + args.perturb * (f.hi - f.lo)))
             for f, v in zip(identify.FREE, first.values())}
    t0 = time.monotonic()
    with Tasks(max(1, min(args.workers, 2))) as tasks:
        a, b = tasks.map(fit_from, [(args.files, v, args.max_evaluations, args.method) for v in (first, moved)])
    rows, holds = [], True
    for name in identify.NAMES:
        sds = [s for s in (a.std[name], b.std[name]) if s is not None]
        diff = b.values[name] - a.values[name]
        within = bool(sds) and abs(diff) <= 2 * max(sds)
        holds &= within
        rows.append({"name": name, "from_reading": a.values[name], "perturbed": b.values[name],
                     "sd": a.std[name], "sd_perturbed": b.std[name],
                     "diff_in_sd": None if not sds else round(diff / max(sds), 2), "within_2_sd": within})
    print(json.dumps({"files": [r.name for r in recs], "perturb": args.perturb, "method": args.method,
                      "starts": [a.runs[0].public() | {"values": None}, b.runs[0].public() | {"values": None}],
                      "costs": [a.cost, b.cost], "values": rows, "holds": holds,
                      "wall_s": round(time.monotonic() - t0, 1)}, indent=1))


if __name__ == "__main__":
    main()
