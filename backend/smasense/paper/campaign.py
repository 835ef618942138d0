"""The paper's data collection on the simulated rig, and the findings made on it: the slow free cycle (the
resistance knee, de-confliction, saturation), the thermal calibration, the no-contact babbling and its
g(T, R) fits, the 16-run plate campaign, Table I and the T_max sweep of Fig. 7a."""

from __future__ import annotations

from typing import Any

import numpy as np

from smasense.control import grid
from smasense.control.babbling import BabblingParams
from smasense.control.batch import (
    calibrate_thermal,
    new_sim_rig,
    run_plan,
    simulate_press_test,
)
from smasense.control.plans import TrianglePlan
from smasense.errors import ParamError
from smasense.estimation.analyses import operating_limit
from smasense.paper import findings
from smasense.paper.common import OUTSIDE, StageResult, babble_job, or_none, outside_note, store_run
from smasense.paper.numbers import PAPER
from smasense.paper.pipeline import Context
from smasense.paper.report import Figure, Table, Text
from smasense.rig.sim import SimParams
from smasense.storage import Storage
from smasense.tasks import Tasks


def free_cycle(ctx: Context) -> StageResult:
    """A slow free heating/cooling cycle: the knee, the loops; de-confliction and saturation."""
    samples, _ = run_plan(new_sim_rig(ctx.seed + 700, params=ctx.sim_params, instrument_seed=ctx.bench),
                          TrianglePlan(duration_s=1200.0), rate_hz=20.0)
    rid = store_run(ctx.storage, samples, {"purpose": "slow free cycle 0.5-2.55-0.5 V"}, "manual")
    cycle = findings.Cycle.from_columns(ctx.storage.sample_arrays(rid))
    ctx.knee_C = findings.resistance_knee_C(cycle)
    return StageResult(findings=[findings.deconfliction(cycle, ctx.knee_C), findings.saturation(cycle, ctx.knee_C)],
                       summary={"knee_C": ctx.knee_C})


def thermal_calibration(ctx: Context) -> StageResult:
    fit, cal = calibrate_thermal(new_sim_rig(ctx.seed + 900, params=ctx.sim_params, instrument_seed=ctx.bench))
    tm = ctx.thermal_model = fit.model
    store_run(ctx.storage, cal, {"purpose": "thermal calibration"}, "thermal_calibration")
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
    runs = ctx.tasks.map(babble_job, jobs)
    ctx.nc_ids = [store_run(ctx.storage, s, p.model_dump(mode="json") | {"trial": k})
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
    for p, samples in zip(cells, (tasks or Tasks()).map(babble_job, jobs)):
        ids.append(store_run(storage, samples, p.model_dump(mode="json")))
        a = storage.sample_arrays(ids[-1])
        F = a["F_ext"][np.isfinite(a["F_ext"])]
        rows.append([p.plate_mm, p.T_max, float(np.nanmax(a["T"])), float(np.nanpercentile(a["theta"], 99)),
                     float(np.mean(F > 0.01)) * minutes, float(F.max())])
    return ids, rows


def _press(job: tuple) -> list[dict]:
    """One finger-push run (a worker process's job): (seed, sim params, instrument seed)."""
    seed, sim_params, instrument_seed = job
    return simulate_press_test(seed=seed, sim_params=sim_params, hold_s=60.0, instrument_seed=instrument_seed)


def campaign(ctx: Context) -> StageResult:
    """The 16-run plate campaign, and two finger-push runs for the live demo."""
    ctx.train, rows = run_campaign(ctx.storage, ctx.thermal_model, ctx.sim_params, minutes=ctx.minutes, seed=ctx.seed,
                                   tasks=ctx.tasks, pose=ctx.pose, instrument_seed=ctx.bench)
    ctx.press_ids = [
        store_run(ctx.storage, s, {"purpose": "finger pushes"}, "contact_test")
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
                  f"{or_none(sweep['limit_T_max'])} degC (paper: about {PAPER['limit_C']:g} degC)",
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
