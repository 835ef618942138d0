"""A contact detector trained below T_max 90 degC on a reproduction's campaign (and its press runs), run live on
finger pushes: on the held limb (reproduce's push demo) and on the straight limb at rest (0 V).

    smasense reproduce --quick --out OUT && python bench/detector_below_90.py OUT/reproduce.db

Prints, for the model fitted with samples above 90 degC left out and for the one fitted on everything: its
calibrated thresholds, the held-limb pushes detected and the false-contact ticks while held, and the pushes on
the straight limb detected (docs/simulator.md, "The chord angle's lever").
"""

from __future__ import annotations

import argparse

import numpy as np

from smasense.control.batch import new_sim_rig, run_plan
from smasense.estimation.evaluator import Evaluator
from smasense.estimation.registry import Registry
from smasense.estimation.threshold import ContactClassifier
from smasense.paper.push import PushedHold, push_demo
from smasense.rig.sim import SimParams
from smasense.storage.db import Storage

PUSHES = [(20.0 + 10.0 * k, 0.06 + 0.06 * (k % 5)) for k in range(10)]     # (start s, peak N), 3 s each


def column(samples, name: str) -> np.ndarray:
    return np.array([np.nan if s[name] is None else s[name] for s in samples])


def pushes_at_rest(model_doc: dict, thresholds: list[float]) -> tuple[int, float, float]:
    """Pushes on the straight limb at 0 V: how many the classifier flags, the angle's lowest, R's largest move."""
    rig = new_sim_rig(501, instrument_seed=0)
    samples, _ = run_plan(rig, PushedHold(rig, 0.0, PUSHES, 125.0), rate_hz=20.0)
    t, theta, R = column(samples, "t"), column(samples, "theta"), column(samples, "R")
    evaluate = Evaluator(model_doc)
    F_hat = np.array([np.nan if (v := evaluate(s)) is None else v for s in samples])
    classifier = ContactClassifier((thresholds[0], thresholds[1] if len(thresholds) > 1 else float("inf")))
    level = np.array([classifier.update(None if np.isnan(f) else float(f)) or 0 for f in F_hat])
    detected = sum(bool(np.any(level[(t >= s) & (t <= s + 3)] > 0)) for s, _ in PUSHES)
    pushed = np.zeros(len(t), bool)
    for s, _ in PUSHES:
        pushed |= (t >= s + 0.5) & (t <= s + 2.5)
    quiet = (t > 5) & (t < 19)
    return detected, float(np.nanmin(theta[pushed])), float(np.nanmax(R[pushed]) - np.nanmin(R[quiet]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("db", help="a reproduction's database: OUT/reproduce.db of `smasense reproduce --out OUT`")
    args = ap.parse_args()
    storage = Storage(f"sqlite:///{args.db}")
    registry = Registry(storage)
    runs = storage.list_runs(limit=500)
    campaign = [r["id"] for r in runs if r["kind"] == "babbling" and "R" in (r.get("columns") or [])
                and (r.get("params") or {}).get("plate_mm") is not None and "purpose" not in (r.get("params") or {})]
    press = [r["id"] for r in runs if r["kind"] == "contact_test"]
    print(f"{len(campaign)} campaign runs, {len(press)} press runs")
    for T_max in (90.0, None):
        model = registry.fit(kind="contact_force", run_ids=campaign + press, inputs=["R", "T", "theta"], degree=3,
                             folds=3, shuffle=True, T_max=T_max, regimes="none")
        cal = registry.calibrate_threshold(model["id"], objective="f1", contact_floor_N=0.02, high_force_N="auto",
                                           run_ids=None)
        thresholds = cal["classifier"]["thresholds_N"]
        demo = push_demo(storage, model["id"], thresholds, seed=500, sim_params=SimParams(), instrument_seed=0)
        detected, lowest, dR = pushes_at_rest(storage.get_model(model["id"])["document"], thresholds)
        print(f"trained {'below ' + str(T_max) + ' degC' if T_max else 'on everything'}: thresholds "
              f"{[round(x, 3) for x in thresholds]} N; held limb: {demo['rows'][0][2]} pushes, "
              f"{demo['rows'][0][3]} false-contact ticks while held; straight limb at rest: {detected}/10 pushes "
              f"(theta down to {lowest:.1f} deg, R up {1000 * dR:.1f} mohm)")
    storage.close()


if __name__ == "__main__":
    main()
