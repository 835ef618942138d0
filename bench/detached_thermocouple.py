"""A thermocouple come off its wire (docs/reliability.md, "The thermocouple against the resistance"): the
junction's share of the wire's rise (``tc_beta``) swept from detached to attached, a constant voltage held
on one coil, and the time, the wire's temperature and the reading when the check faults; then its false
alarms over normal babbling runs on every built-in layout, on the datasheet twin and on the identified one.

    .venv/bin/python bench/detached_thermocouple.py [--seeds 1 2 3] [--betas 0.02 0.05 ...] [--volts 2.4 2.8 3.2]

The rule was written before these runs (control/coupling.py): fault when a heated coil's resistance has fallen
6 % from its peak of the last 120 s while the reading has risen less than 0.15 of A_s's rise over the room, for
3 s. The pass mark, also stated before: at V_max the fault comes before the wire passes 150 degC for every
share up to 0.05, and no babbling run faults.
"""

import argparse
from pathlib import Path

from smasense.control.babbling import BabblingParams
from smasense.control.batch import new_sim_rig, run_plan, simulate_babbling
from smasense.control.plans import HoldPlan as Hold
from smasense.rig.sim.document import load_params
from smasense.rig.sim.rig import load_coupling

TWIN = Path(__file__).resolve().parents[1] / "examples" / "twin_group_rig.toml"


def held(beta: float, V: float, seed: int, rig: str = "sim") -> dict:
    r = new_sim_rig(seed, rig=rig, params=load_params(tc_beta=beta))
    coil = r.layout.actuators[0].name
    samples, reason = run_plan(r, Hold(coil, V, 120.0), rate_hz=20.0)
    col = r.layout.column
    wire = [s[col("T_wire", coil)] for s in samples]
    last = samples[-1]
    coupled = "thermocouple off the wire" in reason
    return {"fault": coupled, "other": None if coupled or reason == "completed" else reason,
            "t": last["t"] - 2.0, "T_wire": wire[-1], "T": last[col("T", coil)], "peak": max(wire)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--betas", type=float, nargs="+", default=[0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.5, 0.9])
    ap.add_argument("--volts", type=float, nargs="+", default=[2.4, 2.8, 3.2])
    ap.add_argument("--rigs", nargs="+", default=["sim", "sim:pair", "sim:two-limbs"])
    ap.add_argument("--babbling-s", type=float, default=480.0)
    args = ap.parse_args()

    print("| share | V | per seed: fault after (s), wire at fault (degC), reading | wire's peak, worst (degC) |")
    print("|---|---|---|---|")
    for beta in args.betas:
        for V in args.volts:
            runs = [held(beta, V, seed) for seed in args.seeds]
            cells = ", ".join(f"{r['t']:.1f} s / {r['T_wire']:.0f} / {r['T']:.1f}" if r["fault"]
                              else (r["other"] or "none") for r in runs)
            print(f"| {beta:g} | {V:g} | {cells} | {max(r['peak'] for r in runs):.0f} |")

    print("\n| twin | rig | seed | end of a babbling run (T_max 110, 12 setpoints) |")
    print("|---|---|---|---|")
    twins = {"datasheet": (load_params(), None),
             "identified": (load_params(TWIN), load_coupling(TWIN, "sim:two-limbs"))}
    for twin, (sp, coupling) in twins.items():
        for rig in args.rigs:
            for seed in args.seeds:
                params = BabblingParams(T_max=110.0, n_setpoints=12, hold_s=args.babbling_s / 12, seed=seed)
                _, info = simulate_babbling(params, seed=seed, rig=rig, sim_params=sp,
                                            coupling=coupling if rig == "sim:two-limbs" else None)
                print(f"| {twin} | {rig} | {seed} | {info['end_reason']} |")


if __name__ == "__main__":
    main()
