"""The paper's future work on the simulated rig: a limb that senses itself, a contact reflex,
contact anywhere on the limb. Stages of ``smasense reproduce`` (:mod:`smasense.paper.reproduce`).

* :func:`pose_model` fits theta from T and R alone (the ``history`` family) on the no-contact babbling;
  the campaign then records its live estimate ``theta_hat`` beside the camera and the bend sensor.
* :func:`tracking`: the same babbling (setpoints, seed) with the PI fed by the camera, the bend sensor or
  the estimate; the error against the camera's truth, and the estimate's drift over the run.
* :func:`true_proprioception`: contact detection with the camera's theta, the bend sensor's or
  theta_hat, on the same campaign and folds.
* :func:`reflex`: a plate the limb is driven into and a finger press, with and without the reflex.
* :func:`contact_anywhere`: the tip-trained detector on mid-limb contact.

Nothing here is fitted to the paper's numbers (it has none for these): every figure is the simulator's.
"""

from __future__ import annotations

import numpy as np

from smasense.control.babbling import BabblingParams, BabblingPlan
from smasense.control.batch import new_sim_rig, run_plan, simulate_babbling
from smasense.control.reflex import Reflex, arm_for
from smasense.control.supervisor import Supervisor
from smasense.estimation.document import model_from_document, play_spec
from smasense.estimation.live_estimator import LiveEstimator
from smasense.estimation.threshold import sweep as threshold_sweep
from smasense.estimation.training import load_dataset
from smasense.paper import findings
from smasense.paper.common import StageResult, babble_job, outside_note, store_run
from smasense.paper.report import Table

SOURCES = ("camera", "bend", "estimate")
ANGLES = {"camera": "theta", "bend": "bend", "estimate": "theta_hat"}


def pose_model(ctx):
    """theta from T and R alone, the history family, on the no-contact babbling (contiguous 3-fold CV)."""

    m = ctx.registry.fit(kind="pose", run_ids=ctx.nc_ids, inputs=["T", "R"], degree=3, folds=3, shuffle=False,
                         T_max=None, regimes="none", family="history")
    ctx.pose = ctx.registry.document(m["id"]) | {"id": m["id"]}
    v = m["validation"]
    table = Table(
        "pose_model",
        "The pose model: theta (deg) from T and R alone (history family), on the no-contact "
        "babbling; it runs live in every later simulated run and fills theta_hat",
        ["family", "inputs", "samples", "MAE contiguous 3-fold (deg)", "per fold (deg)", "model id", OUTSIDE_PLAIN],
        [
            [
                "history",
                "T,R",
                m["training"]["n_samples"],
                v["mae"],
                ", ".join(f"{f['mae_N']:.3f}" for f in v["per_fold"]),
                m["id"],
                outside_note(v.get("extrapolation")),
            ]
        ],
    )
    return StageResult([table], summary={"pose_model": {"id": m["id"], "mae_deg": v["mae"]}})


OUTSIDE_PLAIN = "rows outside the training range (CV)"


def _track(job: tuple) -> tuple[list[dict], dict]:
    params, seed, tm, sim_params, instrument_seed, pose = job
    samples, info = simulate_babbling(BabblingParams(**params), seed=seed, thermal_model=tm, sim_params=sim_params,
                                      instrument_seed=instrument_seed, estimator=LiveEstimator(pose=pose))
    (summary,) = info["summary"]["limbs"].values()         # the one limb's
    return samples, summary


def tracking(ctx):
    """The same babbling run three times, its PI fed by each angle source; the camera records the truth."""

    minutes = 10.0 if ctx.quick else 30.0
    hold = 30.0
    base = dict(T_max=115.0, setpoint_range=(10.0, 40.0), n_setpoints=int(minutes * 60 / hold), hold_s=hold,
                seed=ctx.seed + 77)
    jobs = [(BabblingParams(**base, theta_source=src).model_dump(), ctx.seed + 1500, ctx.thermal_model, ctx.sim_params,
             ctx.bench, ctx.pose) for src in SOURCES]
    summaries = {}
    for src, (samples, summary) in zip(SOURCES, ctx.tasks.map(_track, jobs)):
        store_run(ctx.storage, samples, {**base, "theta_source": src, "purpose": f"tracking on the {src}"})
        summaries[src] = summary
    cam = summaries["camera"]["tracking_error_deg"]
    rows = []
    for src, s in summaries.items():
        drift = s.get("drift") or {}
        rows.append(
            [
                src,
                ANGLES[src],
                s["tracking_error_deg"],
                s["tracking_error_source_deg"],
                s.get("source_error_deg"),
                drift.get("first_mean_error_deg"),
                drift.get("last_mean_error_deg"),
                drift.get("change_deg"),
                s["tracking_error_deg"] / cam if cam else None,
            ]
        )
    table = Table("tracking", f"Babbling ({minutes:g} min, setpoints in 10-40 deg, T_max 115 degC, the same seed) with "
                  "the PI fed by each angle source; errors against the camera's theta over the settled half of each "
                  "hold; the source's mean error against the camera in the first and last 5 min (its drift)",
                  ["source", "column", "tracking error vs camera (deg)", "vs its own angle (deg)",
                   "source - camera, mean |e| (deg)", "first 5 min, mean e (deg)", "last 5 min, mean e (deg)",
                   "drift (deg)", "tracking error / camera-fed"], rows)
    return StageResult([table], [findings.proprioceptive_tracking(summaries, minutes)],
                       {"tracking": {k: v for k, v in summaries.items()}})


def _scores(F_hat: np.ndarray, F: np.ndarray, threshold: float, floor: float) -> dict:
    s = threshold_sweep(F_hat, F, floor, np.array([threshold]))
    return {k: s[k][0] for k in ("precision", "recall", "f1")} | {"mae_N": float(np.mean(np.abs(F_hat - F)))}


def true_proprioception(ctx):
    """Contact detection with each angle source as the third input, on the same campaign and folds."""

    rows, out = [], {}
    ctx.contact_docs = {}
    for src in SOURCES:
        angle = ANGLES[src]
        m = ctx.registry.fit(kind="contact_force", run_ids=ctx.train, inputs=["T", "R", angle], degree=3, folds=3,
                             shuffle=False, T_max=None, regimes="none")
        cal = ctx.registry.calibrate_threshold(m["id"], objective="f1", contact_floor_N=0.02, high_force_N=None,
                                               run_ids=None)
        best = cal["classifier"]["f1_optimal"]
        ctx.contact_docs[src] = ctx.registry.document(m["id"]) | {"id": m["id"]}
        out[src] = {
            "mae_N": m["validation"]["mae_N"],
            **{k: best[k] for k in ("threshold_N", "precision", "recall", "f1")},
        }
        rows.append([src, f"T,R,{angle}", m["validation"]["mae_N"], best["threshold_N"], best["precision"],
                     best["recall"], best["f1"], m["id"], outside_note(m["validation"].get("extrapolation"))])
    table = Table("true_proprioception", "Contact detection on the 16-run campaign with the camera's theta, the bend "
                  "sensor's angle or the pose model's theta_hat (no camera in the loop); cubic, contiguous 3-fold, "
                  "the F1-optimal threshold on out-of-fold estimates, contact when F_ext > 0.02 N",
                  ["angle source", "inputs", "MAE (N)", "threshold (N)", "precision", "recall", "F1", "model id",
                   OUTSIDE_PLAIN], rows)
    return StageResult([table], [findings.true_proprioception(out)], {"true_proprioception": out})


def _reflex_run(rig, plan, supervisor, estimator, limit_N, armed: bool) -> dict:
    arm = arm_for(Reflex(limit_N, "limb"), rig.layout) if armed else None
    wire, tc = [], []

    class Watch:                            # the truth beside each tick: the wire's temperature and the thermocouple's
        def apply(self, sample):
            estimator.apply(sample)
            wire.append(rig.coil().T_w)
            tc.append(sample["T"])

    samples, _ = run_plan(rig, plan, rate_hz=20.0, supervisor=supervisor, estimator=Watch(), reflex=arm)
    F = np.array([np.nan if s["F_ext"] is None else s["F_ext"] for s in samples])
    above = float(np.sum(F > limit_N) * 0.05)
    out: dict[str, float | None] = {"peak_N": float(np.nanmax(F)), "above_limit_s": above, "firings": 0}
    if arm is not None and arm.firings:
        first = arm.firings[0]
        k = int(round(first.t_s / 0.05))
        later = F[k:]
        out |= {"firings": len(arm.firings), "detection_s": first.detection_latency_s, "F_at_cut_N": first.F_at_cut_N,
                "fall_50_s": first.fall_50_s, "fall_10_s": first.fall_10_s,
                "rise_after_cut_N": float(max(0.0, np.nanmax(later[: int(10 / 0.05)]) - F[k])) if len(later) else None,
                "wire_C_at_cut": wire[k] if k < len(wire) else None, "tc_C_at_cut": tc[k] if k < len(tc) else None}
    return out


def reflex(ctx):
    """A plate the limb is driven into and a finger press, each with and without the reflex, on the same seed."""

    doc = ctx.contact_docs["camera"]
    threshold = doc["classifier"]["thresholds_N"][0]
    limit = round(max(threshold, 0.05), 4)
    estimator = LiveEstimator(contact_force=doc)
    tm, p = ctx.thermal_model, ctx.sim_params
    # name: (plate mm, setpoint deg, hold s, a pad's (start s, depth mm, duration s) or None)
    scenarios: dict[str, tuple[float | None, float, float, tuple[float, float, float] | None]] = {
        "plate at 20 mm, setpoint 45 deg": (20.0, 45.0, 120.0, None),
        "finger pad pressed 20 mm in at 0.8 N/mm for 60 s, setpoint 30 deg": (None, 30.0, 150.0, (60.0, 20.0, 60.0)),
    }
    rows: list[list] = []
    out: dict[str, dict] = {}
    for name, (plate_mm, setpoint, hold_s, press) in scenarios.items():
        for armed in (False, True):
            rig = new_sim_rig(ctx.seed + 1700, plate_mm=plate_mm, params=p, instrument_seed=ctx.bench)
            params = BabblingParams(T_max=115.0, setpoints=[setpoint], hold_s=hold_s, seed=ctx.seed)
            plan: BabblingPlan | _Pressed = BabblingPlan(params, rig.describe().V_max_V, 0.05)
            if press is not None:
                plan = _Pressed(plan, rig, *press)
            r = _reflex_run(rig, plan, Supervisor(tm, 115.0, 0.8), estimator, limit, armed)
            out.setdefault(name, {})["with" if armed else "without"] = r
            rows.append([name, "on" if armed else "off", limit, r["peak_N"], r["above_limit_s"], r["firings"],
                         r.get("detection_s"), r.get("F_at_cut_N"), r.get("fall_50_s"), r.get("fall_10_s"),
                         r.get("rise_after_cut_N"), r.get("wire_C_at_cut"), r.get("tc_C_at_cut")])
    table = Table("reflex", f"The contact reflex (limit {limit:g} N on F_hat of the T,R,theta model, release at 80 % "
                  "after a 10-s hold): "
                  "the same scenario and seed with and without it; times in s from the first firing; the plate's "
                  f"force falls with the wire's cooling (thermal time constant {p.thermal_tau_s:g} s), not the "
                  f"thermocouple's ({p.tc_tau_s:g} s), and only once the wire cools back through its transformation",
                  ["scenario", "reflex", "limit (N)", "peak F_ext (N)", "time above the limit (s)", "firings",
                   "detection latency (s)", "F_ext at the cut (N)", "fall to 50 % (s)", "fall to 10 % (s)",
                   "rise after the cut, 10 s (N)", "wire T at the cut (degC)", "thermocouple at the cut (degC)"], rows)
    return StageResult([table], [findings.contact_reflex(out, limit)], {"reflex": out, "reflex_limit_N": limit})


class _Pressed:
    """A plan with a finger pad pressed into the limb at ``start_s`` (``depth_mm`` for ``duration_s``)."""

    def __init__(self, plan, rig, start_s: float, depth_mm: float, duration_s: float) -> None:
        self.plan, self.rig, self.start_s, self.depth_mm, self.duration_s = plan, rig, start_s, depth_mm, duration_s
        self.angle_column = plan.angle_column
        self._pressed = False

    def command(self, t_s, sample):
        if not self._pressed and t_s >= self.start_s:
            self.rig.press(self.depth_mm, self.duration_s)
            self._pressed = True
        return self.plan.command(t_s, sample)

    def done(self, t_s):
        return self.plan.done(t_s)

    def progress(self, t_s):
        return self.plan.progress(t_s)


def contact_anywhere(ctx):
    """The detector trained on the campaign's tip contact, tested on plates that touch the limb at mid-length."""

    L = ctx.sim_params.L_mm
    at = 0.5 * L
    cells = [(8.0, 115.0), (12.0, 115.0)]
    jobs = [
        (
            BabblingParams(
                T_max=T_max, plate_mm=plate, duration_s=60 * ctx.minutes, hold_s=30.0, seed=ctx.seed + 900 + k
            ).model_dump(),
            ctx.seed + 1800 + k,
            ctx.thermal_model,
            ctx.sim_params,
            ctx.bench,
            {"pose": ctx.pose, "plate_at_mm": at},
        )
        for k, (plate, T_max) in enumerate(cells)
    ]
    ids = [
        store_run(ctx.storage, s, {"plate_mm": c[0], "T_max": c[1], "plate_at_mm": at, "purpose": "mid-limb contact"})
        for c, s in zip(cells, ctx.tasks.map(babble_job, jobs))
    ]
    rows, out = [], {}
    for src in ("camera", "estimate"):
        doc = ctx.contact_docs[src]
        thr = doc["classifier"]["thresholds_N"][0]
        ds = load_dataset(ctx.storage, ids, doc["inputs"], "F_ext", None, play_spec(doc))
        mid = _scores(model_from_document(doc).predict(ds.X), ds.y, thr, 0.02)
        tip = doc["classifier"]["f1_optimal"]
        out[src] = {"tip": {k: tip[k] for k in ("precision", "recall", "f1")} | {"mae_N": doc["validation"]["mae_N"]},
                    "mid": mid, "contact_share_mid": float(np.mean(ds.y > 0.02))}
        rows.append([src, ",".join(doc["inputs"]), "tip (campaign, out of fold)", doc["validation"]["mae_N"],
                     tip["precision"], tip["recall"], tip["f1"]])
        rows.append([src, ",".join(doc["inputs"]), f"mid-limb (s = {at:g} mm, plates 8 and 12 mm, new runs)",
                     mid["mae_N"], mid["precision"], mid["recall"], mid["f1"]])
    table = Table("contact_anywhere", "Contact anywhere on the limb (docs/physics.md 11): the detectors trained on the "
                  "campaign's tip contact, at their calibrated thresholds, on plates that touch the limb at mid-length",
                  ["angle source", "inputs", "tested on", "MAE (N)", "precision", "recall", "F1"], rows)
    return StageResult([table], [findings.contact_anywhere(out)], {"contact_anywhere": out})
