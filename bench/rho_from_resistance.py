"""Can the junction's share rho be read off the wire's own resistance? (issue 48, part 2: a probe.)

Below its transformation the wire is martensite, whose resistance rises with its own temperature by the
datasheet's coefficient (``alpha_M``, 1.2e-3/K: docs/physics.md 5): there R is a thermometer of the wire itself,
which the thermocouple is not. Per seed, one thermal calibration on the one-coil rig (the product's plan, nine
voltage steps held 45 s, after ``--lead-steps`` of its own), and per step the last ``--tail-s`` of its hold
averaged: the resistance R and the thermocouple's reading T_j. T_amb is the reading over the first 0.25 s (the
wire at the room's temperature); R_amb the first step's R over the 3 s after that, fitted by a line, at its
start (the very first ticks read the floor's current, whose 10-mV readback resolves R to 3 %). A step's wire
from R is

    T_w = 25 + ((R / R_amb) (1 + alpha_M (T_amb - 25)) - 1) / alpha_M

The steps kept: before the first whose R ends more than three kelvins' worth of alpha_M below its own highest 5-s
mean (the transformation has begun, and a later, cooler step may hold austenite the cooling has not yet turned
back), those whose R lies ``--min-rise-K`` over R_amb (heated enough to read) and whose wire so read lies
``--margin-K`` (10) under the alloy's stress-free A_s (the datasheet's 88 degC for the HT alloy, whatever twin is
simulated: a lab knows its alloy, not its shift; tension only raises A_s). The share is the slope through the origin
of the reading's rise against the wire's, ``rho = sum(dT_j dT_w) / sum(dT_w^2)``; beside it the coil's own share in
the simulator. ``--alpha-scale`` multiplies the coefficient the probe assumes (not the simulator's): the share it
finds scales as ``1 / alpha``, so the datasheet's uncertainty in ``alpha_M`` is the share's.

    .venv/bin/python bench/rho_from_resistance.py [--twin] [--seeds 1 2 3] [--tail-s 15] [--alpha-scale 1.0]
        [--lead-steps 0.2 0.3] [--margin-K 10]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from smasense.columns import sample_columns
from smasense.control.batch import new_sim_rig, run_plan
from smasense.control.plans import ThermalCalibrationParams, ThermalCalibrationPlan
from smasense.rig.sim import SimParams
from smasense.rig.sim import physics as ph
from smasense.rig.sim.document import load_params

TWIN = Path(__file__).resolve().parents[1] / "examples" / "twin_group_rig.toml"
RATE_HZ = 20.0


def share_from_resistance(t: np.ndarray, R: np.ndarray, T: np.ndarray, step_s: float, alpha_per_K: float,
                          tail_s: float, min_rise_K: float, A_s_C: float, margin_K: float = 10.0,
                          rest_s: float = 0.25, early_s: float = 3.0) -> tuple[float | None, list[dict]]:
    """(the share, or None with no martensite step; every step's figures): the module's procedure, the steps
    ``step_s`` long from t = 0."""
    rest = (t < t[0] + rest_s) & np.isfinite(T)
    T_amb = float(np.mean(T[rest]))
    # R at the room's temperature: the first step's R over its first seconds, extrapolated back to its start
    # (the first ticks read the floor's current, whose 10-mV readback resolves R to 3 %)
    early = (t >= t[0] + rest_s) & (t < t[0] + rest_s + early_s) & np.isfinite(R)
    slope, R_amb = np.polyfit(t[early] - (t[0] + rest_s), R[early], 1)
    R_amb = float(R_amb)
    out, martensite = [], True
    for k in range(int(round((t[-1] - t[0]) / step_s))):
        end = t[0] + (k + 1) * step_s
        ok = (t >= end - tail_s) & (t < end) & np.isfinite(R) & np.isfinite(T)
        if ok.sum() < 10:
            continue
        Rm, Tj = float(np.mean(R[ok])), float(np.mean(T[ok]))
        T_w = 25.0 + ((Rm / R_amb) * (1.0 + alpha_per_K * (T_amb - 25.0)) - 1.0) / alpha_per_K
        # heated and never transformed: R ended at its highest (5-s means) within three kelvins' worth of alpha
        within = (t >= end - step_s) & (t < end) & np.isfinite(R)
        w = max(int(round(5.0 / max(float(np.median(np.diff(t))), 1e-3))), 1)
        means = np.convolve(R[within], np.ones(w) / w, mode="valid") if within.sum() >= w else np.array([Rm])
        monotone = Rm >= float(means.max()) - 3.0 * alpha_per_K * R_amb
        martensite = martensite and monotone
        out.append({"step": k, "end_s": float(end), "R": Rm, "T_j": Tj, "T_w_from_R": T_w,
                    "martensite": martensite and Rm >= R_amb * (1.0 + alpha_per_K * min_rise_K)
                    and T_w <= A_s_C - margin_K})
    kept = [s for s in out if s["martensite"]]
    if not kept:
        return None, out
    dw = np.array([s["T_w_from_R"] - T_amb for s in kept])
    dj = np.array([s["T_j"] - T_amb for s in kept])
    return float(dw @ dj / (dw @ dw)), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--twin", action="store_true", help=f"the identified twin ({TWIN.name}); default the datasheet's")
    ap.add_argument("--tail-s", type=float, default=15.0, help="the end of each step's hold that is averaged, s")
    ap.add_argument("--min-rise-K", type=float, default=5.0, help="a martensite step's least rise of R, in K")
    ap.add_argument("--alpha-scale", type=float, default=1.0, help="the coefficient the probe assumes, x alpha_M")
    ap.add_argument("--margin-K", type=float, default=10.0,
                    help="how far under the alloy's A_s a kept step's wire lies, K")
    ap.add_argument("--lead-steps", type=float, nargs="*", default=[],
                    help="steps put before the plan's own, as fractions of the rig's maximum voltage")
    args = ap.parse_args()
    sp = load_params(TWIN) if args.twin else None
    p = sp or SimParams()
    r0 = new_sim_rig(0, rig="sim", params=sp)
    k = r0.K[0]
    own = (float(k[ph.K_GWJ] / (k[ph.K_GWJ] + k[ph.K_GJA])) if k[ph.K_CJ] > 0 else float(k[ph.K_TC_BETA]))
    alpha = p.alpha_M_per_K * args.alpha_scale
    print(f"{'the identified twin' if args.twin else 'the datasheet twin'}: the coil's own share {own:.3f}; "
          f"alpha_M assumed {alpha:.3g}/K (the simulator's {p.alpha_M_per_K:.3g}/K)")
    print("| seed | steps kept (of) | rho found (own) | wire from R at the kept steps against the simulator's: "
          "max |err| |")
    print("|---|---|---|---|")
    for seed in args.seeds:
        rig = new_sim_rig(seed + 1_000_003, rig="sim", params=sp)
        V_max = rig.describe().V_max_V
        plan = ThermalCalibrationParams()
        plan = ThermalCalibrationParams(steps_V=[round(f * V_max, 3) for f in args.lead_steps] + plan.steps(V_max))
        cal, _ = run_plan(rig, ThermalCalibrationPlan(plan, V_max, rig.layout), rate_hz=RATE_HZ)
        c = sample_columns(cal, ("t", "R", "T", "T_wire"))
        rho, steps = share_from_resistance(c["t"], c["R"], c["T"], ThermalCalibrationParams().hold_s, alpha,
                                           args.tail_s, args.min_rise_K, SimParams().A_s_C, args.margin_K)
        kept = [s for s in steps if s["martensite"]]
        errs = []
        for s in kept:       # the simulator's wire over the same tail, for the check
            tail = (c["t"] >= s["end_s"] - args.tail_s) & (c["t"] < s["end_s"])
            s["T_w_sim"] = float(np.nanmean(c["T_wire"][tail]))
            errs.append(abs(s["T_w_from_R"] - s["T_w_sim"]))
        print(f"| {seed} | {len(kept)} ({len(steps)}) | {'none' if rho is None else f'{rho:.3f}'} ({own:.3f}) | "
              f"{max(errs) if errs else float('nan'):.1f} degC |")
        for s in steps:
            sim = f" (the simulator's wire {s['T_w_sim']:.1f})" if "T_w_sim" in s else ""
            left = "" if s["martensite"] else " (transformed: left out)"
            print(f"|   | step {s['step'] + 1}: R {s['R']:.4f}, T_j {s['T_j']:.1f}, T_w from R {s['T_w_from_R']:.1f}"
                  f"{sim}{left} | | |")


if __name__ == "__main__":
    main()
