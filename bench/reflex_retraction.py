"""The contact reflex with and without retraction, on a limb with a coil on each side (issue 34 part 5).

    python bench/reflex_retraction.py [--params examples/twin_group_rig.toml] [--seeds 3] [--push-fraction 0.45]

``sim:pair`` (the paper's limb with both coils) on the given twin's parameters, a plate 20 mm from the tip on
the ``fwd`` side: the ``fwd`` coil is held at ``--push-fraction`` of the supply's maximum, so the limb presses
the plate; the reflex (limit 0.05 N, 10-s hold) cuts it, and with ``retract`` drives the ``rev`` coil at the
supply's maximum for at most 2 s (less once its resistance has fallen 8 %), under its own supervisor
(T_max 100 degC, gamma 0.8, on an affine model calibrated on the same twin). The reflex here reads the
**force plate itself** (F_hat = F_ext, contact above 0.02 N): the figures are the physics of letting go,
not a contact model's. Per seed, with and without retraction: the measured
force's fall to 50 % and 10 % after the cut, the peak, the time above the limit, the retracting coil's peak
thermocouple and wire temperature.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from smasense.control.batch import calibrate_thermal, new_sim_rig, run_plan
from smasense.control.plans import Command
from smasense.control.reflex import Reflex, arm_for
from smasense.control.supervisor import Supervisor
from smasense.rig.sim import load_params
from smasense.rig.sim.rig import load_coupling

LIMIT_N, RUN_S, PLATE_MM = 0.05, 90.0, 20.0


class Press:
    """``fwd`` at a constant voltage, ``rev`` off: the limb bends into the plate and keeps pressing."""

    def __init__(self, V: float) -> None:
        self.V = V

    def command(self, t, sample):
        return Command({"fwd": self.V, "rev": 0.0}, {})

    def done(self, t):
        return t >= RUN_S

    def progress(self, t):
        return {"elapsed_s": t, "total_s": RUN_S}


class PlateAsEstimate:
    """The reflex reads the plate: F_hat is the measured force, contact above 0.02 N."""

    def apply(self, sample):
        F = sample.get("F_ext")
        sample["F_hat"] = F
        sample["contact"] = None if F is None else int(F > 0.02)


def run(params_file: Path | None, seed: int, retract: bool, push_fraction: float = 0.45) -> dict:
    p = load_params(params_file)
    rig = new_sim_rig(seed, rig="sim:pair", params=p, coupling=load_coupling(params_file, "sim:pair"),
                      instrument_seed=seed)
    rig.set_plate("limb", PLATE_MM, 1)
    fit, _ = calibrate_thermal(new_sim_rig(seed + 1, params=p, instrument_seed=seed))
    supervisor = Supervisor(fit.model, 100.0, 0.8)
    V_max = rig.describe().V_max_V
    arm = arm_for(Reflex(LIMIT_N, "limb", retract=retract, retract_V=V_max, retract_s=2.0), rig.layout)
    wire: list[float] = []

    class Watch(PlateAsEstimate):
        def apply(self, sample):
            super().apply(sample)
            wire.append(rig.coil("rev").T_w)

    samples, _ = run_plan(rig, Press(push_fraction * V_max), rate_hz=20.0, supervisors={"rev": supervisor},
                          estimator=Watch(), reflex=arm)
    F = np.array([np.nan if s["F_ext"] is None else s["F_ext"] for s in samples])
    T_rev = np.array([np.nan if s["T.rev"] is None else s["T.rev"] for s in samples])
    out = {"peak_N": float(np.nanmax(F)), "above_limit_s": float(np.sum(F > LIMIT_N) * 0.05),
           "firings": len(arm.firings), "rev_peak_T_C": float(np.nanmax(T_rev)), "rev_peak_wire_C": max(wire)}
    if arm.firings:
        f = arm.firings[0]
        out |= {"cut_at_s": f.t_s, "F_at_cut_N": f.F_at_cut_N, "fall_50_s": f.fall_50_s, "fall_10_s": f.fall_10_s,
                "peak_after_cut_N": f.peak_after_cut_N, "retracted_with": list(f.retracted_with),
                "retract_s": f.retract_s, "retract_peak_T_C": f.retract_peak_T_C}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", type=Path, default=None, help="a twin's TOML (default: the datasheet twin)")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--push-fraction", type=float, default=0.45, help="the pushing coil's voltage over the maximum")
    args = ap.parse_args()
    rows = {seed: {"without": run(args.params, seed, False, args.push_fraction),
                   "with": run(args.params, seed, True, args.push_fraction)} for seed in range(args.seeds)}
    print(json.dumps({"params": str(args.params) if args.params else "datasheet", "limit_N": LIMIT_N,
                      "runs": rows}, indent=1, default=lambda v: round(v, 3) if isinstance(v, float) else v))


if __name__ == "__main__":
    main()
