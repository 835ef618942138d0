"""The paper's no-contact babbling over ten seeds: does R de-conflict the hysteresis below the knee?

    python bench/deconfliction_seeds.py [--seeds 10] [--T-max 135] [--hold 60] [--set kappa_M_per_MPa=0 ...]

Each seed is one free babbling run (PI on ten random setpoints in 10-40 deg, the paper's T_max),
judged as ``smasense reproduce`` judges it (``findings.babbling_deconfliction``: thermocouple below
the knee, branches by a 1-s smoothed dT/dt, ten quantile bins), and by the no-contact model the
paper fits: m = 2, contiguous 3-fold CV, {T,R} with the paper's cold/hot split against {T} alone.
``--set`` overrides a ``SimParams`` default, to compare a physics change over the same seeds. This
is a statement about the simulator's physics, not a timing; it takes a few minutes on two cores.
"""

from __future__ import annotations

import argparse
import json
import statistics
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from smasense.beam import f_sma_from_theta_deg
from smasense.columns import sample_columns
from smasense.control.babbling import BabblingParams
from smasense.control.batch import calibrate_thermal, new_sim_rig, simulate_babbling
from smasense.estimation.poly import PAPER_COLD, FitError, fit_poly
from smasense.estimation.validation import cross_validate
from smasense.paper import findings
from smasense.rig.sim import SimParams

KNEE_C = 90.0


def one_seed(job: tuple) -> dict:
    seed, T_max, hold_s, overrides = job
    params = SimParams(**overrides)
    fit, _ = calibrate_thermal(new_sim_rig(seed + 1_000_003, params=params))
    samples, _ = simulate_babbling(BabblingParams(T_max=T_max, n_setpoints=10, hold_s=hold_s, seed=seed),
                                   seed=seed, thermal_model=fit.model, sim_params=params)
    a = sample_columns(samples)
    a["F_sma"] = f_sma_from_theta_deg(np.nan_to_num(a["theta"]))
    f = findings.babbling_deconfliction([a], KNEE_C).simulated
    ok = np.isfinite(a["T"]) & np.isfinite(a["R"])
    y = a["F_sma"][ok]
    mae = {}
    for name, inputs, cold in (("T,R split", ["T", "R"], PAPER_COLD), ("T", ["T"], None)):
        X = np.column_stack([a[c][ok] for c in inputs])
        fit = lambda X, y, inputs=inputs, cold=cold: fit_poly(X, y, inputs, 2, cold=cold)  # noqa: E731
        try:
            mae[name] = cross_validate(X, y, fit, folds=3).mae_N
        except FitError:                 # e.g. no cold samples for the paper's split
            mae[name] = None
    cold = (a["T"] < 100.0) & (a["R"] > 1.7)
    mae["cold_share"] = float(cold[ok].mean())
    return {
        "seed": seed,
        "gap_T_N": f["gap_at_equal_T_N"][0],
        "gap_R_N": f["gap_at_equal_R_N"][0],
        "mae_TR_split_N": mae["T,R split"],
        "mae_T_N": mae["T"],
        "cold_share": round(mae["cold_share"], 4),
        "T_max_seen_C": float(np.nanmax(a["T"])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--T-max", type=float, default=135.0)
    ap.add_argument("--hold", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    overrides = {k: json.loads(v) for k, v in (s.split("=", 1) for s in args.set)}
    jobs = [(seed, args.T_max, args.hold, overrides) for seed in range(args.seeds)]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one_seed, jobs))
    for r in rows:
        print(json.dumps(r))
    usable = [r for r in rows if r["gap_T_N"] is not None and r["gap_R_N"] is not None]
    won = sum(r["gap_R_N"] <= 0.5 * r["gap_T_N"] for r in usable)
    print(f"overrides {overrides or 'none'}; T_max {args.T_max:g} degC, hold {args.hold:g} s")
    print(f"R gap <= T gap / 2 in {won} of {len(usable)} seeds; medians: gap at equal T "
          f"{statistics.median(r['gap_T_N'] for r in usable):.3f} N, at equal R "
          f"{statistics.median(r['gap_R_N'] for r in usable):.3f} N")
    split = [r for r in rows if r["mae_TR_split_N"] is not None]
    print(f"paper's cold set (T < 100 degC, R > 1.7 ohm): median {statistics.median(r['cold_share'] for r in rows):.1%}"
          f" of the samples; the split fits in {len(split)} of {len(rows)} seeds")
    if split:
        print(f"no-contact MAE (m = 2, contiguous 3-fold): {{T,R}} split median "
              f"{statistics.median(r['mae_TR_split_N'] for r in split):.3f} N, {{T}} "
              f"{statistics.median(r['mae_T_N'] for r in split):.3f} N; {{T,R}} <= 0.8 {{T}} in "
              f"{sum(r['mae_TR_split_N'] <= 0.8 * r['mae_T_N'] for r in split)} of {len(split)}")


if __name__ == "__main__":
    main()
