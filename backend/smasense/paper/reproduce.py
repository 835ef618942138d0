"""``smasense reproduce --out DIR``: the paper's pipeline end to end on the simulated rig.

Every number comes from the simulated rig (docs/physics.md), never from the paper; the paper's values
stand beside ours for comparison. The datasets are stored in ``DIR/reproduce.db`` and can be opened
in the dashboard with ``smasense serve --db sqlite:///DIR/reproduce.db``.

The pipeline is :data:`STAGES`, in order: each stage reads what earlier ones left in the
:class:`Context` (the thermal model, the run ids, the sweep), adds its own, and returns a
:class:`StageResult` with its tables, figures, findings and summary entries. An error in a stage is
raised, not written into a table; a result a stage could not reach (no operating limit, a regime
split with too few cold samples) is reported as missing, with the reason.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, TypedDict

import numpy as np

from smasense.columns import sample_columns
from smasense.control import grid
from smasense.control.babbling import BabblingParams
from smasense.control.batch import (
    calibrate_thermal,
    new_sim_rig,
    run_plan,
    simulate_babbling,
    simulate_press_test,
)
from smasense.control.plans import TrianglePlan, one_coil
from smasense.control.thermal import ThermalModel, ThermalModelError
from smasense.errors import ParamError
from smasense.estimation.analyses import compare_families, operating_limit
from smasense.estimation.document import FAMILIES
from smasense.estimation.evaluator import Evaluator
from smasense.estimation.poly import fit_poly
from smasense.estimation.registry import Registry
from smasense.estimation.threshold import ContactClassifier, release_delays_s
from smasense.estimation.threshold import sweep as threshold_sweep
from smasense.estimation.training import load_dataset
from smasense.estimation.validation import cross_validate
from smasense.paper import findings
from smasense.paper import proprioception as proprio
from smasense.paper.common import OUTSIDE, StageResult, outside_note
from smasense.paper.common import babble_job as _babble
from smasense.paper.common import store_run as _store
from smasense.paper.report import BANNER, Figure, Report, Table, Text
from smasense.rig.sim import SimParams
from smasense.rig.sim.kernel import CouplingParams
from smasense.storage import Storage
from smasense.tasks import Tasks, cores

log = logging.getLogger(__name__)

class PaperNumbers(TypedDict):
    """The paper's published figures, printed beside ours (never fitted to)."""

    no_contact: dict[str, float]
    table1: dict[str, float]
    table2: list[tuple[str, float, float, float, float]]     # signals, threshold N, precision, recall, F1 (%)
    limit_C: float
    thresholds_N: tuple[float, float]


PAPER: PaperNumbers = {
    "no_contact": {"mae_N": 0.118, "normalised": 0.1528},
    "table1": {"R,T,theta": 0.0247, "R,theta": 0.0250, "T,theta": 0.0620},
    "table2": [("T,theta", 0.04, 76.24, 60.73, 67.61), ("R,theta", 0.04, 73.79, 42.94, 54.29),
               ("T,theta", 0.08, 90.28, 54.92, 68.06), ("R,theta", 0.08, 93.15, 31.40, 46.97)],
    "limit_C": 90.0, "thresholds_N": (0.1, 0.5),
}




def run_campaign(
    storage: Storage,
    thermal_model,
    sim_params: SimParams,
    *,
    minutes: float,
    seed: int = 0,
    tasks: Tasks | None = None,
    instrument_seed: int | None = None,
    pose: dict | None = None,
) -> tuple[list[int], list[list]]:
    """The paper's 16-run plate campaign (plates x T_max), stored; per run: plate, T_max, max T,
    theta p99, minutes of contact (F_ext > 10 mN) and max F_ext. Every run on one instrument
    (``instrument_seed``, default ``seed``): one bench's supply and thermocouple."""
    instrument_seed = seed if instrument_seed is None else instrument_seed
    cells = [BabblingParams(T_max=T_max, plate_mm=plate, duration_s=60 * minutes, hold_s=30.0, seed=seed + 4 * i + j)
             for i, plate in enumerate(grid.PLATES_MM) for j, T_max in enumerate(grid.T_MAX_C)]
    jobs = [(p.model_dump(), seed + 100 + k, thermal_model, sim_params, instrument_seed, {"pose": pose})
            for k, p in enumerate(cells)]
    ids, rows = [], []
    for p, samples in zip(cells, (tasks or Tasks()).map(_babble, jobs)):
        ids.append(_store(storage, samples, p.model_dump(mode="json")))
        a = storage.sample_arrays(ids[-1])
        F = a["F_ext"][np.isfinite(a["F_ext"])]
        rows.append([p.plate_mm, p.T_max, float(np.nanmax(a["T"])), float(np.nanpercentile(a["theta"], 99)),
                     float(np.mean(F > 0.01)) * minutes, float(F.max())])
    return ids, rows


def _pair_babble(job: tuple) -> tuple[list[dict], dict]:
    params, thermal_model, kw = job
    return simulate_babbling(BabblingParams(**params), thermal_model=thermal_model, rig="sim:pair", **kw)


@dataclass
class Context:
    """What the stages share: the inputs of the reproduction, then what each stage has produced."""

    storage: Storage
    registry: Registry
    quick: bool
    seed: int                                     # the runs' noise and setpoints
    sim_params: SimParams
    real_data: Path | None                        # the group's ezloophw recordings, when given
    minutes: float                                # length of each campaign run
    tasks: Tasks = field(default_factory=Tasks)   # where the stages' runs go (this process, a pool, a cluster)
    coupling: CouplingParams | None = None        # how the pair's coils sit on its limb (a twin's; None: default)
    bench_seed: int | None = None                 # the bench's instrument errors (None: the seed's bench)
    knee_C: float | None = None                   # the resistance knee of the free cycle (its stage sets it)
    thermal_model: ThermalModel | None = None
    nc_ids: list[int] = field(default_factory=list)        # the no-contact babbling runs
    train: list[int] = field(default_factory=list)         # the 16-run plate campaign
    press_ids: list[int] = field(default_factory=list)     # finger-push runs
    sweep: dict | None = None  # the T_max sweep (its stage sets it)
    pose: dict | None = None  # the pose model's document (theta from T and R), run live from the campaign on
    contact_docs: dict = field(default_factory=dict)   # contact models by angle source (camera, bend, estimate)
    findings: list[findings.Finding] = field(default_factory=list)   # the earlier stages' findings, as they came

    @property
    def bench(self) -> int:
        """The bench every stage's rigs share (their supplies' and thermocouples' calibration errors)."""
        return self.seed if self.bench_seed is None else self.bench_seed

    @property
    def knee(self) -> float:
        """The free cycle's resistance knee (degC), which the later findings are judged against."""
        if self.knee_C is None:
            raise RuntimeError("the free_cycle stage finds the resistance knee before the stages that use it")
        return self.knee_C

    @property
    def swept(self) -> dict:
        """The T_max sweep's result, for the stages after it."""
        if self.sweep is None:
            raise RuntimeError("the tmax_sweep stage runs before the stages that use it")
        return self.sweep


@dataclass(frozen=True)
class Stage:
    name: str
    title: Callable[[Context], str]               # the progress line, once earlier stages have run
    run: Callable[[Context], StageResult]


def free_cycle(ctx: Context) -> StageResult:
    """A slow free heating/cooling cycle: the knee, the loops; de-confliction and saturation."""
    samples, _ = run_plan(new_sim_rig(ctx.seed + 700, params=ctx.sim_params, instrument_seed=ctx.bench),
                          TrianglePlan(duration_s=1200.0), rate_hz=20.0)
    rid = _store(ctx.storage, samples, {"purpose": "slow free cycle 0.5-2.55-0.5 V"}, "manual")
    cycle = findings.Cycle.from_columns(ctx.storage.sample_arrays(rid))
    ctx.knee_C = findings.resistance_knee_C(cycle)
    return StageResult(findings=[findings.deconfliction(cycle, ctx.knee_C), findings.saturation(cycle, ctx.knee_C)],
                       summary={"knee_C": ctx.knee_C})


def thermal_calibration(ctx: Context) -> StageResult:
    fit, cal = calibrate_thermal(new_sim_rig(ctx.seed + 900, params=ctx.sim_params, instrument_seed=ctx.bench))
    tm = ctx.thermal_model = fit.model
    _store(ctx.storage, cal, {"purpose": "thermal calibration"}, "thermal_calibration")
    return StageResult([Table("thermal_model", "Affine thermal model T[k+1] = a1 T[k] + a2 u[k] + a3 (20 Hz)",
                              ["a1", "a2 (degC/V)", "a3 (degC)", "tau (s)", "RMSE (degC)"],
                              [[tm.a1, tm.a2, tm.a3, tm.tau_s, fit.rmse_C]])])


def no_contact(ctx: Context) -> StageResult:
    """The no-contact babbling set and the g(T, R) fits, with and without the paper's regime split."""
    trials = [BabblingParams(T_max=135.0, n_setpoints=10, hold_s=30.0 if ctx.quick else 60.0, seed=ctx.seed + trial)
              for trial in range(1 if ctx.quick else 3)]
    jobs = [
        (p.model_dump(), ctx.seed + 10 + k, ctx.thermal_model, ctx.sim_params, ctx.bench) for k, p in enumerate(trials)
    ]
    runs = ctx.tasks.map(_babble, jobs)
    ctx.nc_ids = [_store(ctx.storage, s, p.model_dump(mode="json") | {"trial": k})
                  for k, (p, s) in enumerate(zip(trials, runs))]
    rows: list[list[Any]] = []                     # a table's cells: text, numbers, ids
    for inputs, regimes in ((["T", "R"], "split"), (["T", "R"], "none"), (["T"], "none")):
        for degree in (1, 2):
            for shuffle in (False, True):
                cv = "shuffled" if shuffle else "contiguous"
                try:
                    m = ctx.registry.fit(kind="no_contact", run_ids=ctx.nc_ids, inputs=inputs, degree=degree, folds=3,
                                         shuffle=shuffle, T_max=None, regimes=regimes)
                except ParamError as exc:     # e.g. a split with too few cold samples: missing, and why
                    rows.append([",".join(inputs), regimes, degree, cv, None, None, "", f"not fitted: {exc}"])
                    continue
                v = m["validation"]
                rows.append([",".join(inputs), regimes, degree, cv, v["mae_N"], v["normalised_error"],
                             outside_note(v.get("extrapolation")), m["id"]])
    # the paper's claims judged on its own experiment first: this babbling, before the slow cycle
    found = [findings.babbling_deconfliction([ctx.storage.sample_arrays(rid) for rid in ctx.nc_ids], ctx.knee)]
    at = {f"{r[0]}{' split' if r[1] == 'split' else ''}": r[4] for r in rows if r[2] == 2 and r[3] == "contiguous"}
    found.append(findings.no_contact_model({"T,R split": at.get("T,R split"), "T": at.get("T")}))
    return StageResult(
        findings=found,
        parts=[
            Table(
                "no_contact",
                "No-contact force model g(T, R) -> F_sma (paper: m = 2 with the cold/hot "
                f"split: MAE {PAPER['no_contact']['mae_N']} N, normalised {PAPER['no_contact']['normalised']:.2%})",
                [
                    "inputs",
                    "regimes",
                    "degree m",
                    "3-fold CV",
                    "MAE (N)",
                    "normalised error",
                    OUTSIDE,
                    "model id / note",
                ],
                rows,
            )
        ],
    )


def campaign(ctx: Context) -> StageResult:
    """The 16-run plate campaign, and two finger-push runs for the live demo."""
    ctx.train, rows = run_campaign(ctx.storage, ctx.thermal_model, ctx.sim_params, minutes=ctx.minutes, seed=ctx.seed,
                                   tasks=ctx.tasks, pose=ctx.pose, instrument_seed=ctx.bench)
    ctx.press_ids = [
        _store(ctx.storage, s, {"purpose": "finger pushes"}, "contact_test")
        for s in ctx.tasks.map(_press, [(ctx.seed + 300 + k, ctx.sim_params, ctx.bench) for k in range(2)])
    ]
    table = Table("campaign", "The 16-run contact campaign as simulated (what each run reached)",
                  ["plate (mm)", "T_max (degC)", "max T (degC)", "theta p99 (deg)", "contact (min, F_ext > 10 mN)",
                   "max F_ext (N)"], rows)
    return StageResult([table], findings.campaign_contact([{"plate_mm": r[0], "T_max": r[1], "contact_min": r[4]}
                                                            for r in rows]))


def table1(ctx: Context) -> StageResult:
    rows: list[list[Any]] = []                     # a table's cells: text, numbers, ids
    for inputs in (["R", "T", "theta"], ["R", "theta"], ["T", "theta"]):
        key = ",".join(inputs)
        m, ms = (ctx.registry.fit(kind="contact_force", run_ids=ctx.train, inputs=inputs, degree=3, folds=3,
                                  shuffle=shuffle, T_max=None, regimes="none") for shuffle in (False, True))
        rows.append([key, m["validation"]["mae_N"], ms["validation"]["mae_N"], PAPER["table1"][key], m["id"],
                     outside_note(m["validation"].get("extrapolation"))])
    table = Table("table1", "Table I: average external-force prediction error, cubic fits on the 16-run campaign",
                  ["signals", "MAE contiguous 3-fold (N)", "MAE shuffled 3-fold (N)", "paper (N)", "model id",
                   "contiguous: " + OUTSIDE], rows)
    return StageResult([table, Text(f"**Discrepancy with the paper's Table I.** {findings.TABLE1_NOTE}")],
                       [findings.signal_ordering({r[0]: r[1] for r in rows})], {"table1": rows})


def tmax_sweep(ctx: Context) -> StageResult:
    """Fig. 7a: the cross-validated error of {T,theta} and {R,theta} per T_max, and the operating limit."""
    import plotly.graph_objects as go

    sweep = ctx.sweep = operating_limit(ctx.storage, ctx.train, T_max_from=60, T_max_to=130, step=5, shuffle=True)
    table = Table("tmax_sweep", f"Fig. 7a: CV error per T_max ({sweep['rule']}); limit found: "
                  f"{_or_none(sweep['limit_T_max'])} degC (paper: about {PAPER['limit_C']:g} degC)",
                  ["T_max (degC)", "samples", "contact fraction", "MAE {T,theta} (N)", "MAE {R,theta} (N)", "ratio R/T",
                   "{T,theta}: " + OUTSIDE, "{R,theta}: " + OUTSIDE],
                  [[r["T_max"], r["n_samples"], r["contact_fraction"], r["mae_T_theta_N"], r["mae_R_theta_N"],
                    r.get("ratio_R_over_T"), outside_note(r.get("extrapolation_T_theta")),
                    outside_note(r.get("extrapolation_R_theta"))] for r in sweep["sweep"]])
    fig = go.Figure()
    xs = [r["T_max"] for r in sweep["sweep"]]
    fig.add_scatter(x=xs, y=[r["mae_T_theta_N"] for r in sweep["sweep"]], name="{T, θ}")
    fig.add_scatter(x=xs, y=[r["mae_R_theta_N"] for r in sweep["sweep"]], name="{R, θ}")
    if sweep["limit_T_max"] is not None:
        fig.add_vline(x=sweep["limit_T_max"], line_dash="dot", annotation_text="limit")
    fig.update_layout(title="T_max sweep (simulated rig)", xaxis_title="T_max (°C)", yaxis_title="CV MAE of F_ext (N)")
    return StageResult([table, Figure("fig7a_tmax_sweep", fig, "cross-validated F_ext error of {T,θ} and {R,θ} cubic "
                                      "models per T_max")],
                       [findings.operating_limit(sweep, ctx.knee)], {"limit_T_max": sweep["limit_T_max"]})


def table2_paper(ctx: Context) -> StageResult:
    """Table II at the paper's own limit and thresholds, whatever our sweep found."""
    rows = table2_at(ctx.storage, ctx.train, T_max=PAPER["limit_C"], thresholds=(0.04, 0.08))
    paper = lambda r: next((f"{p}/{rc}/{f}" for s, t, p, rc, f in PAPER["table2"]    # noqa: E731
                            if s == r["signals"] and t == r["F_thresh_N"]), None)
    table = Table(
        "table2_paper_thresholds",
        f"Table II at the paper's T_max {PAPER['limit_C']:g} degC and thresholds "
        "(ground truth F_ext > F_thresh, out-of-fold predictions of shuffled 3-fold cubic fits)",
        [
            "signals",
            "F_thresh (N)",
            "contact samples",
            "precision (%)",
            "recall (%)",
            "F1 (%)",
            "paper P/R/F1 (%)",
            OUTSIDE,
        ],
        [
            [
                r["signals"],
                r["F_thresh_N"],
                r["n_contact"],
                r["precision"],
                r["recall"],
                r["f1"],
                paper(r),
                outside_note(r["extrapolation"]),
            ]
            for r in rows
        ],
    )
    return StageResult([table], [findings.recall_gap(rows, PAPER["limit_C"])], {"table2_paper_thresholds": rows})


def thresholds_at_limit(ctx: Context) -> StageResult:
    """Fig. 7b / Table II at the limit our sweep found; where it found none, nothing is calibrated and
    the report says so (the paper's 90 degC is not put in its place: table2_paper does that openly)."""
    from plotly.subplots import make_subplots

    limit = ctx.swept["limit_T_max"]
    if limit is None:
        return StageResult([Text("**Table II at the operating limit: not computed.** The T_max sweep found no "
                                 f"limit ({ctx.swept['rule']}), so there is no T_max to calibrate thresholds at.")],
                           summary={"table2": None})
    rows, curves = [], {}
    for key in ("T,theta", "R,theta"):
        try:
            m = ctx.registry.fit(kind="contact_force", run_ids=ctx.train, inputs=key.split(","), degree=3, folds=3,
                                 shuffle=True, T_max=limit, regimes="none")
            cal = ctx.registry.calibrate_threshold(m["id"], objective="f1", contact_floor_N=0.02, high_force_N=None,
                                                   run_ids=None)
        except ParamError as exc:            # too few samples or no contact below the limit: missing, and why
            rows.append([key, f"not calibrated: {exc}", None, None, None, None, ""])
            continue
        curves[key] = cal["curve"]
        for name in ("f1_optimal", "precision_optimal"):
            b = cal["classifier"][name]
            rows.append([key, name.replace("_", "-"), b["threshold_N"], 100 * b["precision"], 100 * b["recall"],
                         100 * b["f1"], outside_note(cal["classifier"]["calibrated_on"]["extrapolation"])])
    table = Table(
        "table2",
        f"Table II: contact classifier statistics at T_max = {limit:g} degC (ground truth F_ext > "
        "0.02 N; paper: " + "; ".join(f"{s} at {t} N: P {p}, R {r}, F1 {f}" for s, t, p, r, f in PAPER["table2"]) + ")",
        [
            "signals",
            "threshold choice",
            "F_thresh (N)",
            "precision (%)",
            "recall (%)",
            "F1 (%)",
            "calibrated on out-of-fold predictions: " + OUTSIDE,
        ],
        rows,
    )
    fig = make_subplots(rows=1, cols=2, subplot_titles=list(curves))
    for col, (key, c) in enumerate(curves.items(), start=1):
        for metric in ("precision", "recall", "f1"):
            fig.add_scatter(x=c["threshold_N"], y=c[metric], name=f"{metric} {{{key}}}", row=1, col=col)
    fig.update_layout(title=f"Threshold sweep at T_max {limit:g} °C (simulated rig)")
    fig.update_xaxes(title_text="F_thresh (N)")
    return StageResult([table, Figure("fig7b_threshold_sweep", fig, "precision, recall and F1 of the binary contact "
                                      "detector per threshold")], summary={"table2": rows})


def families(ctx: Context) -> StageResult:
    """The paper's open question: estimators that see the past (poly, history, gbm, mlp on the same folds)."""
    table, results = families_section(ctx.storage, train=ctx.train, nc_ids=ctx.nc_ids, quick=ctx.quick,
                                      real_data=ctx.real_data)
    return StageResult([table], [findings.memory_helps(results)], {"families": results})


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


PAIR_OWN, PAIR_BOTH = ["T.fwd", "R.fwd"], ["T.fwd", "R.fwd", "T.rev", "R.rev"]


def pair(ctx: Context) -> StageResult:
    """The paper's limb with both coils (``sim:pair``). Does the opposite coil's R or T help the
    pose and contact estimates? The paper's babbling (T_max 135 degC, setpoints in 10-40 deg: only ``fwd``
    drives), babbling on signed setpoints (both coils drive), and a plate campaign on the ``fwd`` side; every
    case with and without the opposite coil's signals, on the same contiguous folds and families as the
    single coil (quick: poly and history only, fewer rows)."""
    hold = 30.0 if ctx.quick else 60.0
    n_trials = 1 if ctx.quick else 2
    jobs: list[tuple[dict, ThermalModel | None, dict]] = []
    labels: list[tuple[str, BabblingParams, float | None]] = []
    for trial in range(n_trials):
        for label, lo_hi in (("paper's babbling", (10.0, 40.0)), ("signed babbling", (-30.0, 30.0))):
            p = BabblingParams(
                T_max=135.0, setpoint_range=lo_hi, n_setpoints=10, hold_s=hold, seed=ctx.seed + trial
            )
            jobs.append(
                (
                    p.model_dump(),
                    ctx.thermal_model,
                    {"seed": ctx.seed + 1200 + len(jobs), "instrument_seed": ctx.bench, "sim_params": ctx.sim_params,
                     "coupling": ctx.coupling},
                )
            )
            labels.append((label, p, None))
    cells = (
        [(20.0, 100.0), (30.0, 115.0)] if ctx.quick else [(20.0, 100.0), (20.0, 115.0), (30.0, 100.0), (30.0, 115.0)]
    )
    for plate, T_max in cells:
        p = BabblingParams(T_max=T_max, setpoint_range=(10.0, 40.0), n_setpoints=int(60 * ctx.minutes / 30.0) or 1,
                               hold_s=30.0, seed=ctx.seed + int(plate + T_max))
        jobs.append(
            (
                p.model_dump(),
                ctx.thermal_model,
                {
                    "seed": ctx.seed + 1300 + len(jobs),
                    "instrument_seed": ctx.bench,
                    "sim_params": ctx.sim_params,
                    "coupling": ctx.coupling,
                    "plate": ("limb", plate, 1),
                },
            )
        )
        labels.append(("plate campaign", p, plate))
    runs: dict[str, list[int]] = {}
    for (label, p, plate_mm), (samples, info) in zip(labels, ctx.tasks.map(_pair_babble, jobs)):
        params = p.model_dump(mode="json") | {
            "rig": "sim:pair",
            **({"plate_mm": plate_mm, "plate_side": 1} if plate_mm else {}),
        }
        runs.setdefault(label, []).append(_store(ctx.storage, samples, params, info=info))
    families = ("poly", "history") if ctx.quick else FAMILIES
    rows: list[list] = []
    best: dict[str, dict] = {}
    for label, kind, target, extra in (("paper's babbling", "no_contact", "theta", []),
                                       ("signed babbling", "no_contact", "theta", []),
                                       ("plate campaign", "contact_force", "F_ext", ["theta"])):
        for which, inputs in (("own", PAIR_OWN + extra), ("both", PAIR_BOTH + extra)):
            r = compare_families(ctx.storage, runs[label], kind=kind, inputs=inputs, target=target, degree=3, folds=3,
                                 shuffle=False, families=families, max_samples=6000 if ctx.quick else 12000,
                                 preview_points=10)
            by = {f["family"]: f for f in r["families"]}
            maes = [by.get(k, {}).get("mae") for k in FAMILIES]
            best.setdefault(label, {})[which] = min(m for m in maes if m is not None)
            rows.append(
                [
                    label,
                    target,
                    ",".join(inputs),
                    len(runs[label]),
                    *maes,
                    r["best"],
                    "; ".join(f"{k}: {outside_note(f.get('extrapolation'))}" for k, f in by.items() if "mae" in f),
                ]
            )
    table = Table("pair", "The paper's limb with both coils (sim:pair): pose (theta, deg) and contact force (F_ext, N) "
                  "with the driven coil's T and R alone, and with the opposite coil's added; contiguous 3-fold CV MAE"
                  + (" (quick: poly and history only)" if ctx.quick else ""),
                  ["data", "target", "inputs", "runs", *FAMILIES, "best", OUTSIDE], rows)
    return StageResult([table], [findings.opposite_coil(best)], {"pair": best})


# what a run's own data cannot give (an unstable thermal fit, a model too few samples support): it stops that
# run's reproduction and is reported as its result, where a bug is raised
DATA_STOPS = (ThermalModelError, ParamError)


@dataclass(frozen=True)
class Swept:
    """A constant at the edge of its sourced range that decides findings: the other values its sources allow
    (``shift``: added to each named field, else set), and the stages whose findings it decides."""

    name: str
    default: str                                  # the default's label
    values: tuple[tuple[str, dict[str, float]], ...]
    source: str
    stages: tuple[str, ...]
    shift: bool = False
    quick: tuple[str, ...] | None = None          # the values --quick sweeps (None: all; () none)

    def updates(self, params: SimParams, quick: bool = False) -> list[tuple[str, dict[str, float]]]:
        return [(label, {k: getattr(params, k) + v for k, v in u.items()} if self.shift else u)
                for label, u in self.values if not quick or self.quick is None or label in self.quick]


CAMPAIGN_STAGES = ("free_cycle", "thermal_calibration", "campaign", "table1", "tmax_sweep")
SWEPT = (
    Swept("tc_beta", "0.90 (default)", (("0.75", {"tc_beta": 0.75}), ("0.80", {"tc_beta": 0.80}),
                                        ("0.85", {"tc_beta": 0.85})),
          "the thermocouple reads 0.75-0.9 of the wire's rise a turn from the clamp (docs/physics.md 9.4)",
          CAMPAIGN_STAGES, quick=()),
    Swept("sigma_cr reading", "70 MPa against the stress without the Wahl factor (default)",
          (("56 MPa: with the Wahl factor", {"sigma_cr_MPa": 56.0}),),
          "Dynalloy: Flexinol springs' cooling deformation force 'based on ~10,000 psi (70 MPa)', which does not "
          "say which stress; 56-70 MPa with the Wahl factor", ("free_cycle", "thermal_calibration", "no_contact")),
    Swept("transformation temperatures' reading", "stress-free (default)",
          (("off TCF1140's 172 MPa curves: 17 degC lower", {"A_s_C": -17.0, "A_f_C": -17.0, "M_s_C": -17.0,
                                                             "M_f_C": -17.0}),),
          "TCF1140 names the alloy by its 90 degC A_s and draws its curves 'at 172 MPa'; the standards (ASTM F2004, "
          "F2082) specify them without load", ("free_cycle", "thermal_calibration", "no_contact", *CAMPAIGN_STAGES[2:]),
          shift=True, quick=()),
)


def _variant(job: tuple) -> tuple[list[dict], str | None]:
    """One swept value's findings (a task): the stages it decides, on a database of its own, on the seed and
    bench of the run it varies; and what stopped them, when the value's own data could not give a model."""
    import tempfile

    sim_params, names, quick, seed, bench = job
    found: list[findings.Finding] = []
    with tempfile.TemporaryDirectory() as d:
        storage = Storage(f"sqlite:///{Path(d) / 'variant.db'}")
        try:
            ctx = Context(storage, Registry(storage), quick=quick, seed=seed, sim_params=sim_params, real_data=None,
                          minutes=5.0 if quick else 25.0, bench_seed=bench)
            for stage in STAGES:
                if stage.name in names:
                    found += stage.run(ctx).findings
        except DATA_STOPS as exc:                          # the findings after it are not stated at this value
            return [f.public() for f in found], f"{type(exc).__name__}: {exc}"
        finally:
            storage.close()
    return [f.public() for f in found], None


def sensitivity(ctx: Context) -> StageResult:
    """Each constant of :data:`SWEPT` at the other values its sources allow, the stages it decides
    rerun on the same seed and bench; each finding those stages make states whether it held at each value
    (``Finding.across``). With a junction node (a twin) the thermocouple reads the node, and β is not swept."""
    swept = [w for w in SWEPT if not (w.name == "tc_beta" and ctx.sim_params.junction_C_J_K > 0)]
    jobs, labels = [], []
    for w in swept:
        for label, updates in w.updates(ctx.sim_params, ctx.quick):
            jobs.append((ctx.sim_params.model_copy(update=updates), w.stages, ctx.quick, ctx.seed, ctx.bench))
            labels.append((w, label, updates))
    rows: list[list[Any]] = []
    base = {(f.claim, f.scenario): f for f in ctx.findings}
    for (w, label, updates), (found, stopped) in zip(labels, ctx.tasks.map(_variant, jobs)):
        params = ", ".join(f"{k} {x:g}" for k, x in updates.items())
        if stopped is not None:
            note = f"(the findings of the stages from here on are not stated: {stopped})"
            rows.append([w.name, label, params, note, None, None, None, ""])
        for v in found:
            f = base.get((v["claim"], v["scenario"]))
            if f is None:
                continue
            f.across.setdefault(w.name, {w.default: {"reproduced": f.reproduced, "value": f.value}})
            f.across[w.name][label] = {"reproduced": v["reproduced"], "value": v["value"]}
            rows.append([w.name, label, params, v["claim"], v["verdict"], v["value"], f.value,
                         "same" if v["reproduced"] == f.reproduced else "**moved**"])
    table = Table("sensitivity", "The constants that decide findings, at the other values their sources allow (the "
                  "stages each decides, rerun on the same seed and bench): "
                  + "; ".join(f"{w.name}: {w.source}" for w in swept),
                  ["constant", "value", "parameters", "finding", "verdict there", "key figure there",
                   "key figure at the default", ""], rows)
    keys = ["constant", "value", "parameters", "claim", "verdict", "value_there", "value_default", "moved"]
    return StageResult([table], summary={"sensitivity": [dict(zip(keys, r)) for r in rows]})


STAGES: tuple[Stage, ...] = (
    Stage("free_cycle", lambda c: "slow free heating/cooling cycle (20 min)", free_cycle),
    Stage("thermal_calibration", lambda c: "thermal calibration", thermal_calibration),
    Stage("no_contact", lambda c: "no-contact babbling (T_max 135 degC, ten setpoints in 10-40 deg)", no_contact),
    Stage("pose_model", lambda c: "the pose model: theta from T and R alone", proprio.pose_model),
    Stage("campaign", lambda c: f"contact campaign: 16 runs x {c.minutes:g} min", campaign),
    Stage("table1", lambda c: "Table I: cubic contact-force models", table1),
    Stage("tmax_sweep", lambda c: "Fig. 7a: T_max sweep 60-130 degC", tmax_sweep),
    Stage("table2_paper", lambda c: "Table II at T_max 90 degC and the paper's thresholds 0.04 / 0.08 N", table2_paper),
    Stage(
        "thresholds_at_limit",
        lambda c: f"Fig. 7b / Table II: thresholds at T_max {_or_none(c.swept['limit_T_max'])} degC",
        thresholds_at_limit,
    ),
    Stage("families", lambda c: "estimator families: poly, history, gbm, mlp on the same folds", families),
    Stage("live_push", lambda c: "live push demo", live_push),
    Stage("pair", lambda c: "the paper's limb with both coils: does the opposite coil help?", pair),
    Stage(
        "tracking",
        lambda c: "proprioception: babbling fed by the camera, the bend sensor, the estimate",
        proprio.tracking,
    ),
    Stage(
        "true_proprioception",
        lambda c: "contact with the camera's theta, the bend sensor's, theta_hat",
        proprio.true_proprioception,
    ),
    Stage("reflex", lambda c: "the contact reflex: a plate and a finger press, with and without", proprio.reflex),
    Stage("contact_anywhere", lambda c: "contact at mid-limb with the tip-trained detector", proprio.contact_anywhere),
    Stage("sensitivity", lambda c: "the constants that decide findings, across their sourced ranges", sensitivity),
)


def reproduce(out: Path, *, quick: bool = False, seed: int = 0, bench_seed: int | None = None, progress=None,
              tasks: Tasks | None = None,
              real_data: Path | None = None, sim_params: SimParams | None = None,
              sim_params_file: str | None = None, coupling: CouplingParams | None = None,
              beside_datasheet: bool = False, until: str | None = None) -> Path:
    """Run every stage in order into ``out``; returns the report's path. ``sim_params``: the simulator's
    parameters (default the datasheet twin's; a twin's TOML through ``--sim-params``, docs/twin.md), and
    ``coupling`` the pair's (a twin's pretension). The one-coil stages take no coupling: a coupling that
    would change a coil without a partner (detwinning's law, detwinned resistivity) is refused.
    ``bench_seed``: the bench every stage runs on, its supplies' and thermocouples' calibration errors
    (None: the bench named by ``seed``). ``beside_datasheet``: the same stages, seed and benches again on
    the datasheet twin, into ``out/datasheet``, and every finding stated beside its datasheet counterpart.
    ``tasks``: where the stages' runs go (default: up to two local processes); ``until``: the last stage
    to run (the stages before it run too: each reads what the earlier ones left)."""
    check_coupling(coupling)
    stages = stages_until(until)
    if tasks is None:                     # runs on up to two local processes, kept for every stage
        with Tasks(min(2, cores())) as tasks:
            return reproduce(out, quick=quick, seed=seed, bench_seed=bench_seed, progress=progress, tasks=tasks,
                             real_data=real_data, sim_params=sim_params, sim_params_file=sim_params_file,
                             coupling=coupling, beside_datasheet=beside_datasheet, until=until)
    out.mkdir(parents=True, exist_ok=True)
    db = out / "reproduce.db"
    if db.exists():
        db.unlink()
    storage = Storage(f"sqlite:///{db}")
    say = progress or log.info
    ctx = Context(storage, Registry(storage), quick=quick, seed=seed, sim_params=sim_params or SimParams(),
                  real_data=real_data, minutes=5.0 if quick else 25.0, tasks=tasks, coupling=coupling,
                  bench_seed=bench_seed)
    rep = Report(out)
    summary: dict = {"banner": BANNER, "stages": [], "sim_params_file": sim_params_file,
                     "sim_params": (sim_params or SimParams()).model_dump(),
                     "coupling": None if coupling is None else coupling.model_dump(), "seed": seed,
                     "bench_seed": ctx.bench}
    t_start = time.perf_counter()
    try:
        for stage in stages:
            say(stage.title(ctx))
            t0 = time.perf_counter()
            try:
                result = stage.run(ctx)
            except DATA_STOPS as exc:            # this run's data cannot go on: say so, keep what it found
                summary["stopped"] = {"stage": stage.name, "reason": f"{type(exc).__name__}: {exc}"}
                rep.text(f"\n**Stopped at the stage '{stage.name}'**: {type(exc).__name__}: {exc}. The findings of "
                         "this stage and the stages after it are not stated on this run.")
                say(f"stopped at {stage.name}: {exc}")
                break
            for part in result.parts:
                rep.add(part)
            ctx.findings += result.findings
            summary |= result.summary
            summary["stages"].append({"name": stage.name, "seconds": round(time.perf_counter() - t0, 2)})
    finally:
        storage.close()
    rep.text(
        f"\nTotal time: {time.perf_counter() - t_start:.0f} s{' (quick mode: 5-min campaign runs)' if quick else ''}. "
        f"Datasets and models: `reproduce.db` (open with `smasense serve --db sqlite:///{db}`)."
    )
    found = sorted(ctx.findings, key=lambda f: f.scenario != findings.PAPER_EXPERIMENT)   # the paper's own first
    rep.findings(found)
    summary["findings"] = [f.public() for f in found]
    if beside_datasheet:
        say("the same stages on the datasheet twin, for comparison")
        reproduce(out / "datasheet", quick=quick, seed=seed, bench_seed=bench_seed, tasks=tasks,
                  real_data=real_data, progress=lambda msg: say(f"datasheet: {msg}"), until=until)
        theirs = json.loads((out / "datasheet" / "summary.json").read_text())["findings"]
        summary["beside_datasheet"] = rows = beside(summary["findings"], theirs)
        rep.table("beside_datasheet", "Every finding on this twin beside the datasheet twin's (the same stages, "
                  "seed and benches; the datasheet run's own report: `datasheet/README.md`)", BESIDE_HEADER,
                  [[r["claim"], r["scenario"], r["verdict"], r["simulated"], r["datasheet_verdict"],
                    r["datasheet_simulated"], "same" if r["verdict"] == r["datasheet_verdict"] else "**moved**"]
                   for r in rows])
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    return rep.write()


def stages_until(name: str | None) -> tuple[Stage, ...]:
    """The stages up to and including ``name`` (None: all); ValueError naming the stages for another name."""
    names = [s.name for s in STAGES]
    if name is None:
        return STAGES
    if name not in names:
        raise ValueError(f"no stage {name!r}: the stages are {', '.join(names)}")
    return STAGES[: names.index(name) + 1]


# the coupling fields that act on a coil without a partner (the pretension and cross-conductance need one)
ONE_COIL_COUPLING = ("detwinning", "sigma_f_cr_MPa", "rho_detwinned_rel")


def check_coupling(coupling: CouplingParams | None) -> None:
    """ValueError for a coupling the one-coil stages would have to ignore (they take none)."""
    if coupling is None:
        return
    moved = [k for k in ONE_COIL_COUPLING if getattr(coupling, k) != getattr(CouplingParams(), k)]
    if moved:
        raise ValueError(f"reproduce runs its one-coil stages without a coupling, and this one sets {moved}, "
                         f"which would change a coil without a partner: leave them at their defaults")


BESIDE_HEADER = ["claim", "judged on", "verdict", "figures", "datasheet twin", "its figures", ""]


def beside(ours: list[dict], theirs: list[dict]) -> list[dict]:
    """Each of our findings (``Finding.public()``) with the datasheet run's finding of the same claim and
    scenario; one the datasheet run did not state shows as ``absent`` (and one only it stated is listed
    too), so nothing is dropped from the comparison."""
    def key(f: dict) -> tuple[str, str]:
        return f["claim"], f["scenario"]

    def figures(f: dict | None) -> str:
        return "" if f is None else "; ".join(f"{k}: {v}" for k, v in f["simulated"].items() if k != "rows")

    by_key = {key(f): f for f in theirs}
    rows = []
    for f in ours:
        d = by_key.pop(key(f), None)
        rows.append({"claim": f["claim"], "scenario": f["scenario"], "verdict": f["verdict"],
                     "simulated": figures(f), "datasheet_verdict": "absent" if d is None else d["verdict"],
                     "datasheet_simulated": figures(d)})
    rows += [{"claim": d["claim"], "scenario": d["scenario"], "verdict": "absent", "simulated": "",
              "datasheet_verdict": d["verdict"], "datasheet_simulated": figures(d)} for d in by_key.values()]
    return rows


def _or_none(v) -> str:
    return "none" if v is None else f"{v:g}"


FAMILY_HEADER = [
    "data",
    "target",
    "inputs",
    "degree m",
    "samples",
    "poly",
    "history",
    "gbm",
    "mlp",
    "best",
    "best / poly",
    "poly bias heating / cooling",
    "best bias heating / cooling",
    OUTSIDE,
]


def families_section(storage: Storage, *, train: list[int], nc_ids: list[int], quick: bool,
                     real_data: Path | None) -> tuple[Table, list[dict]]:
    """Every family on the same rows and contiguous folds, on three kinds of data: the simulated campaign, the
    no-contact set and the lab's recordings (those ``real_data`` holds)."""
    from smasense.datasets.ezloophw import RECORDINGS, group_rig_mapping
    from smasense.datasets.imports import import_dataset

    # the paper's degrees: cubic contact-force models (Table I), m = 2 for the no-contact model g(T, R)
    cases = [("simulated campaign", "contact_force", "F_ext", inputs, train, 3)
             for inputs in ((["R", "T", "theta"],) if quick else (["T", "theta"], ["R", "theta"], ["R", "T", "theta"]))]
    if not quick:
        cases += [
            ("simulated campaign", "no_contact", "F_sma", inputs, train, 3)
            for inputs in (["T", "theta"], ["R", "theta"])
        ]
    cases += [("no-contact set", "no_contact", "F_sma", inputs, nc_ids, 2)
              for inputs in ((["T", "R"],) if quick else (["T", "R"], ["T"], ["R"]))]
    files = sorted(real_data.glob("ezloophw_*.csv")) if real_data is not None and real_data.is_dir() else []
    for key, actuator in RECORDINGS.items():
        f = next((p for p in files if p.name.endswith(key + ".csv")), None)
        if f is not None:
            rid = import_dataset(storage, f.read_bytes(), f.name, mapping=group_rig_mapping(actuator))["id"]
            cases.append((f"real {key} ({actuator})", "no_contact", "theta", ["T"], [rid], 3))
    results = []
    for data, kind, target, inputs, runs, degree in cases:
        r = compare_families(
            storage,
            runs,
            kind=kind,
            inputs=inputs,
            target=target,
            degree=degree,
            folds=3,
            shuffle=False,
            max_samples=6000 if quick else 24000,
            preview_points=10,
        )
        r.pop("preview")
        r["data"] = data
        results.append(r)
    rows = []
    for r in results:
        by = {f["family"]: f for f in r["families"]}
        best = by.get(r["best"]) or {}
        poly = by.get("poly") or {}
        def bias(f: dict) -> str | None:
            if not f or f.get("bias_heating") is None:
                return None
            return f"{f['bias_heating']:+.3g} / {f['bias_cooling']:+.3g}"

        rows.append([r["data"], r["target"], ",".join(r["inputs"]), r["degree"], poly.get("n_samples"),
                     *[by.get(k, {}).get("mae", by.get(k, {}).get("error")) for k in ("poly", "history", "gbm", "mlp")],
                     r["best"], r["gain_over_poly"], bias(poly), bias(best),
                     "; ".join(f"{k}: {outside_note(f.get('extrapolation'))}" for k, f in by.items() if "mae" in f)])
    return Table("families", "Estimator families on the same rows and contiguous 3-fold CV: MAE (N; deg for theta). "
              "history: the cubic over the inputs and play-operator features; gbm and mlp on those same features"
              + ("" if files else " (no recordings given: --real-data DIR compares them)" if real_data is None
                 else f" (the real recordings were not found in {real_data}: not compared)"),
                 FAMILY_HEADER, rows), results


def table2_at(storage: Storage, run_ids: list[int], *, T_max: float, thresholds: tuple[float, ...]) -> list[dict]:
    """Precision and recall of ``F_hat > F_thresh`` against ``F_ext > F_thresh`` at fixed thresholds,
    for {T,theta} and {R,theta} cubic fits on samples with T <= T_max (out-of-fold predictions)."""
    rows = []
    for key in ("T,theta", "R,theta"):
        inputs = key.split(",")
        ds = load_dataset(storage, run_ids, inputs, "F_ext", T_max)
        cv = cross_validate(ds.X, ds.y, lambda a, b, i=inputs: fit_poly(a, b, i, 3), folds=3, shuffle=True,
                            inputs=inputs)
        for thr in thresholds:
            c = threshold_sweep(cv.predictions, ds.y, thr, np.array([thr]))
            rows.append({"signals": key, "F_thresh_N": thr, "n_contact": int(np.sum(ds.y > thr)),
                         "precision": 100 * c["precision"][0], "recall": 100 * c["recall"][0], "f1": 100 * c["f1"][0],
                         "extrapolation": {k: v for k, v in cv.extrapolation().items() if k != "per_fold"}})
    return rows


def _press(job: tuple) -> list[dict]:
    """One finger-push run (a worker process's job): (seed, sim params, instrument seed)."""
    seed, sim_params, instrument_seed = job
    return simulate_press_test(seed=seed, sim_params=sim_params, hold_s=60.0, instrument_seed=instrument_seed)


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
