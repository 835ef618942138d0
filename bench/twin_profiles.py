"""How well do the four recordings pin down each of the twin's fitted values? Profiles of the cost, and the drive
gain against the junction's share (issue 48, part 2).

    .venv/bin/python bench/twin_profiles.py FILE [FILE ...] [--twin examples/twin_group_rig.toml] [--points 5]
        [--max-evaluations 4] [--workers 2] [--grid 9] [--out twin_profiles.json]

**Profiles.** For each fitted value, ``--points`` values spread evenly across its bounds (in the fitted units:
the logarithm where it is fitted as one), and at each the other values refitted from the twin's own by the
least squares (``identify``'s, at most ``--max-evaluations`` evaluations of the cost beside its Jacobians). The
profile is the lowest cost found at each point. A refit that stops early finds a cost at or above the true
lowest, never below: a profile computed so is at or above the true one, so a profile found flat is flat, while
one found steep may be less steep than it looks.

**The judge, written before the run.** A value's 95 % profile interval is where ``2 (cost - cost*) / s2_eff`` stays
under 3.84 (chi-square, one degree of freedom), with ``s2_eff`` the residual variance at the twin's values
inflated by ``N / N_eff``: the residuals, one per row of smooth signals, are far from independent, and
``N_eff`` counts them as AR(1) series (each file's coil or limb its own series: ``n (1 - r1) / (1 + r1)``,
``r1`` its lag-one autocorrelation). A value is **unidentifiable** on these recordings when no profile point
across its bounds leaves the interval: the data cannot tell any of its physically sourced values from the
fitted one.

**The drive gain against the junction's share.** On a ``--grid`` x ``--grid`` grid of the supply behind the PWM
(``drive_V``, its bounds) and the reference coil's junction share ``rho = G_wire / (G_wire + G_amb)`` (the two
conductances' sum kept at the twin's, and the junction's time constant with it; the shares at which both lie
within their bounds), the cost with every other value at the twin's: a slice, not a profile (nothing refitted),
so a ridge it shows is at least that long.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
from scipy.optimize import least_squares

from smasense.tasks import Tasks
from smasense.twin import identify, recording
from smasense.twin.files import read

CHI2_1_95 = 3.841458820694124


def effective_rows(recs: list[recording.Recording], values: dict[str, float]) -> tuple[int, float, float]:
    """(rows N, effective rows N_eff, residual sum of squares) at ``values``: each file's coil and limb an AR(1)
    series."""
    twin = identify.twin_of(values)
    n_all, n_eff, ss = 0, 0.0, 0.0
    for rec in recs:
        sim = identify.replay(rec, twin)
        series = [sim[f"T.{c}"] - rec.T[c] for c in identify.COILS] + \
                 [sim[f"theta.{limb}"] - rec.theta[limb] for limb in identify.LIMBS]
        for r in series:
            r = r[np.isfinite(r)]
            if len(r) < 3:
                continue
            d = r - r.mean()
            r1 = float(d[1:] @ d[:-1] / (d @ d)) if d @ d > 0 else 0.0
            r1 = min(max(r1, 0.0), 0.999)
            n_all += len(r)
            n_eff += len(r) * (1.0 - r1) / (1.0 + r1)
            ss += float(r @ r)
    return n_all, n_eff, ss


def profile_point(job: tuple) -> dict:
    """The lowest cost found with value ``i`` held at ``xi`` (fitted units) and the others refitted from ``x0``."""
    files, x0, i, xi, max_nfev = job
    recs = [recording.load(f) for f in files]
    lo, hi = identify._bounds()
    free = [k for k in range(len(x0)) if k != i]

    def res(z: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[free] = z
        x[i] = xi
        return identify._all_residuals(x, recs)

    t0 = time.perf_counter()
    r = least_squares(res, np.clip(x0[free], lo[free], hi[free]), bounds=(lo[free], hi[free]), x_scale="jac",
                      diff_step=identify.DIFF_STEP, max_nfev=max_nfev, ftol=identify.FTOL, xtol=identify.XTOL,
                      gtol=identify.GTOL)
    x = x0.copy()
    x[free], x[i] = r.x, xi
    return {"name": identify.FREE[i].name, "value": identify._values_of(x)[identify.FREE[i].name],
            "cost": float(r.cost), "nfev": int(r.nfev), "stopped_by": identify.STOPPED_BY.get(r.status, str(r.status)),
            "others": identify._values_of(x), "seconds": time.perf_counter() - t0}


def share_range(values: dict[str, float]) -> tuple[float, float]:
    """The reference coil's junction shares whose two conductances, their sum the twin's, both lie within bounds."""
    total = values["junction_G_wire_W_K"] + values["junction_G_amb_W_K"]
    fw, fa = (next(f for f in identify.FREE if f.name == n) for n in ("junction_G_wire_W_K", "junction_G_amb_W_K"))
    return max(fw.lo / total, 1.0 - fa.hi / total), min(fw.hi / total, 1.0 - fa.lo / total)


def grid_point(job: tuple) -> dict:
    """The cost at one supply voltage and one junction share (the two conductances' sum, and so the junction's
    time constant, kept at the twin's)."""
    files, values, drive_V, rho = job
    recs = [recording.load(f) for f in files]
    total = values["junction_G_wire_W_K"] + values["junction_G_amb_W_K"]
    v = values | {"drive_V": drive_V, "junction_G_wire_W_K": rho * total, "junction_G_amb_W_K": (1.0 - rho) * total}
    r = np.concatenate([identify.residuals(rec, identify.twin_of(v)) for rec in recs])
    return {"drive_V": drive_V, "rho": rho, "cost": 0.5 * float(r @ r)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+", help="ezloophw recordings of the two-limb rig")
    ap.add_argument("--twin", default="examples/twin_group_rig.toml", help="the identified twin to profile about")
    ap.add_argument("--points", type=int, default=5, help="profile points across each value's bounds")
    ap.add_argument("--max-evaluations", type=int, default=4, help="cost evaluations of each refit (beside Jacobians)")
    ap.add_argument("--grid", type=int, default=9, help="the drive-against-share slice's points a side (0: none)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None, help="also write everything as JSON here")
    args = ap.parse_args()
    _, ident = read(args.twin)
    values = {k: float(v["value"]) for k, v in ident["values"].items()}
    recs = [recording.load(f) for f in args.files]
    x0 = identify._x_of(values)
    n, n_eff, ss = effective_rows(recs, values)
    cost0 = 0.5 * ss
    s2_eff = ss / max(n - len(x0), 1) * (n / n_eff)
    bound = CHI2_1_95 * s2_eff / 2.0          # the largest cost rise inside the 95 % interval
    print(json.dumps({"cost": cost0, "rows": n, "effective_rows": round(n_eff, 1), "s2": ss / (n - len(x0)),
                      "s2_eff": s2_eff, "cost_rise_95": bound}), flush=True)
    lo, hi = identify._bounds()
    jobs = [(args.files, x0, i, float(lo[i] + (hi[i] - lo[i]) * k / (args.points - 1)), args.max_evaluations)
            for i in range(len(x0)) for k in range(args.points)]
    rho_lo, rho_hi = share_range(values)
    grid_jobs = [(args.files, values, float(d), float(r))
                 for d in np.linspace(identify.FREE[0].lo, identify.FREE[0].hi, args.grid)
                 for r in np.linspace(rho_lo, rho_hi, args.grid)] if args.grid > 0 else []
    with Tasks(args.workers) as tasks:
        points = tasks.map(profile_point, jobs)
        grid = tasks.map(grid_point, grid_jobs)
    out = {"cost": cost0, "rows": n, "effective_rows": n_eff, "s2_eff": s2_eff, "cost_rise_95": bound, "values": {}}
    for f in identify.FREE:
        mine = sorted((p for p in points if p["name"] == f.name), key=lambda p: p["value"])
        lowest = min([cost0] + [p["cost"] for p in mine])
        inside = [p for p in mine if p["cost"] - cost0 <= bound]
        row = {"value": values[f.name], "lo": f.lo, "hi": f.hi,
               "profile": [(p["value"], p["cost"] - cost0) for p in mine],
               "unidentifiable": len(inside) == len(mine),
               "interval_at_least": [min([values[f.name]] + [p["value"] for p in inside]),
                                     max([values[f.name]] + [p["value"] for p in inside])],
               "lower_cost_found": lowest < cost0 - 1e-9 * cost0}
        out["values"][f.name] = row
        print(json.dumps({"name": f.name, **row}), flush=True)
    if grid:
        out["drive_against_share"] = grid
        best = min(grid, key=lambda g: g["cost"])
        near = [g for g in grid if g["cost"] - best["cost"] <= bound]
        twin_rho = values["junction_G_wire_W_K"] / (values["junction_G_wire_W_K"] + values["junction_G_amb_W_K"])
        print(json.dumps({"drive_against_share": {"twin_rho": twin_rho, "lowest": best, "within_95": len(near),
                                                  "of": len(grid),
                                                  "drive_V_within": [min(g["drive_V"] for g in near),
                                                                     max(g["drive_V"] for g in near)],
                                                  "rho_within": [min(g["rho"] for g in near),
                                                                 max(g["rho"] for g in near)]}}), flush=True)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(out, fh, indent=1, default=lambda o: None if isinstance(o, float) and math.isnan(o) else o)


if __name__ == "__main__":
    main()
