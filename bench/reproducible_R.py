"""What the no-contact findings need of a real lab: how reproducible R must be between the runs of one bench.

    .venv/bin/python bench/reproducible_R.py [--seeds 10] [--drifts 0,0.25,0.5,1] [--workers 2]

Each bench (seed k, bench seed k) runs reproduce's first three stages (the slow free cycle, the thermal
calibration, the paper's no-contact babbling: three trials, 60-s holds) with ``SimParams.run_drift`` = d: each
run's supply and thermocouple errors move about the bench's by a draw of d times the accuracy specification
(docs/simulator.md, "What a lab must hold"). Prints, per d, the rate over the seeds at which the two findings
judged on the paper's experiment held, their key figures' medians, and what d means for R at the babbling's
operating point.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from smasense.paper.reproduce import reproduce
from smasense.rig.sim import SimParams
from smasense.tasks import Tasks, cores

CLAIMS = {"on the paper's no-contact babbling, resistance de-conflicts the hysteresis below the knee": "deconfliction",
          "the no-contact model {T,R} with the cold/hot split is clearly better than {T} alone": "no_contact_model"}


def one(job: tuple[float, int]) -> dict:
    drift, seed = job
    with tempfile.TemporaryDirectory() as d, Tasks(1) as tasks:
        reproduce(Path(d), seed=seed, bench_seed=seed, tasks=tasks, sim_params=SimParams(run_drift=drift),
                  until="no_contact")
        found = json.loads((Path(d) / "summary.json").read_text())["findings"]
    return {"drift": drift, "seed": seed, **{CLAIMS[f["claim"]]: {"held": f["reproduced"], "value": f["value"]}
                                             for f in found if f["claim"] in CLAIMS}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--drifts", default="0,0.25,0.5,1")
    ap.add_argument("--workers", type=int, default=cores())
    args = ap.parse_args()
    drifts = [float(x) for x in args.drifts.split(",")]
    with Tasks(args.workers) as tasks:
        rows = tasks.map(one, [(d, s) for d in drifts for s in range(args.seeds)])
    p = SimParams()
    V, i = 1.8, 1.0                  # about where the babbling wire sits: 1.8 ohm at 1 A
    out = []
    for d in drifts:
        mine = [r for r in rows if r["drift"] == d]
        dR = d * np.hypot(p.V_offset_err_V + p.V_gain_err * V, V / i * (p.i_offset_err_A + p.i_gain_err * i)) / i
        entry = {"run_drift": d, "seeds": len(mine),
                 "current_mA": round(1e3 * d * (p.i_offset_err_A + p.i_gain_err * i), 2),
                 "voltage_mV": round(1e3 * d * (p.V_offset_err_V + p.V_gain_err * V), 2),
                 "R_mohm_at_1A": round(1e3 * dR, 1)}
        for key in CLAIMS.values():
            got = [r[key] for r in mine if key in r]
            vals = [g["value"] for g in got if g["value"] is not None]
            entry[key] = {"held": f"{sum(g['held'] for g in got)}/{len(mine)}",
                          "median": None if not vals else round(float(np.median(vals)), 3)}
        out.append(entry)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
