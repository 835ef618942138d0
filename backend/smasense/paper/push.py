"""The live push demo: finger pushes on the held limb, the estimator and the two-level classifier run tick
by tick as in the server, release delays with and without the release aid."""

from __future__ import annotations

import numpy as np

from smasense.columns import sample_columns
from smasense.control.batch import new_sim_rig, run_plan
from smasense.control.plans import one_coil
from smasense.estimation.evaluator import Evaluator
from smasense.estimation.threshold import ContactClassifier, release_delays_s
from smasense.paper.common import StageResult
from smasense.paper.numbers import PAPER
from smasense.paper.pipeline import Context
from smasense.paper.report import Figure, Table
from smasense.rig.sim import SimParams
from smasense.storage import Storage


def live_push(ctx: Context) -> StageResult:
    """Finger pushes on the held limb with the calibrated two-level classifier, tick by tick as live."""
    model = ctx.registry.fit(kind="contact_force", run_ids=ctx.train + ctx.press_ids, inputs=["R", "T", "theta"],
                             degree=3, folds=3, shuffle=True, T_max=None, regimes="none")
    cal = ctx.registry.calibrate_threshold(model["id"], objective="f1", contact_floor_N=0.02, high_force_N="auto",
                                           run_ids=None)
    demo = push_demo(ctx.storage, model["id"], cal["classifier"]["thresholds_N"], seed=ctx.seed + 500,
                     sim_params=ctx.sim_params, instrument_seed=ctx.bench)
    table = Table("push_demo", "Live push demo: {R,T,θ} model with the calibrated two-level classifier "
                  f"(paper's levels: {PAPER['thresholds_N'][0]} and {PAPER['thresholds_N'][1]} N)",
                  ["classifier", "thresholds (N)", "pushes detected", "false-contact ticks at rest",
                   "release delay mean (s)", "release delay max (s)"], demo["rows"])
    return StageResult([table, Figure("push_demo", demo["figure"], "finger pushes on the held limb: measured force, "
                                      "estimate, indicator level")], summary={"push_demo": demo["rows"]})


class PushedHold:
    """A one-coil plan: ``V`` held on the coil, and a 3-s finger push of each ``(start s, peak N)`` on the limb."""

    def __init__(self, rig, V: float, pushes: list[tuple[float, float]], total_s: float) -> None:
        self.rig, self.V, self.pushes, self.total_s = rig, V, pushes, total_s

    def command(self, t, sample):
        for start, force in self.pushes:
            if abs(t - start) < 1e-6:
                self.rig.push(force, 3.0)
        return one_coil(self.V)

    def done(self, t):
        return t >= self.total_s

    def progress(self, t):
        return {"elapsed_s": t, "total_s": self.total_s}


def push_demo(storage: Storage, model_id: int, thresholds: list[float], *, seed: int, sim_params: SimParams,
              instrument_seed: int | None = None) -> dict:
    """Hold the limb bent, push it with a finger now and then; the live estimator and the classifier
    run tick by tick as in the server; release delays with and without the release aid."""
    import plotly.graph_objects as go

    doc = storage.get_model(model_id)["document"]
    predictor = Evaluator(doc)
    rig = new_sim_rig(seed, params=sim_params, instrument_seed=instrument_seed)
    pushes = [(60.0 + 15.0 * k, 0.06 + 0.06 * (k % 5)) for k in range(10)]
    samples, _ = run_plan(rig, PushedHold(rig, 2.3, pushes, 220.0), rate_hz=20.0)
    cols = sample_columns(samples, ("t", "F_ext"))
    t, F = cols["t"], cols["F_ext"]
    F_hat = np.array([np.nan if (v := predictor(s)) is None else v for s in samples])
    truth = np.nan_to_num(F) > 0.02
    high = thresholds[1] if len(thresholds) > 1 else float("inf")
    rows, levels = [], {}
    for name, cls in (
        ("plain thresholds", ContactClassifier((thresholds[0], high))),
        ("release aid (fall 30 % from peak)", ContactClassifier((thresholds[0], high), release_fraction=0.3)),
    ):
        level = np.array([cls.update(None if np.isnan(f) else float(f)) or 0 for f in F_hat])
        levels[name] = level
        delays = release_delays_s(truth, level, t)
        detected = sum(bool(np.any(level[(t >= s) & (t <= s + 3)] > 0)) for s, _ in pushes)
        rest = (t > 40) & (t < 58)
        rows.append([name, ", ".join(f"{x:.3f}" for x in thresholds), f"{detected}/{len(pushes)}",
                     int(np.sum(level[rest] > 0)), float(np.mean(delays)) if delays else None,
                     float(np.max(delays)) if delays else None])
    fig = go.Figure()
    fig.add_scatter(x=t, y=F, name="F_ext measured (N)")
    fig.add_scatter(x=t, y=F_hat, name="F_hat {R,T,θ} (N)")
    for name, level in levels.items():
        fig.add_scatter(x=t, y=level * 0.1, name=f"level × 0.1: {name}", line={"dash": "dot"})
    fig.update_layout(title="Push demo (simulated rig)", xaxis_title="t (s)")
    return {"rows": rows, "figure": fig}
