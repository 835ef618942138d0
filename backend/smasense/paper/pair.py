"""The paper's limb with both coils (``sim:pair``): does the opposite coil's R or T help the pose and contact
estimates?"""

from __future__ import annotations

from smasense.control.babbling import BabblingParams
from smasense.control.batch import simulate_babbling
from smasense.control.thermal import ThermalModel
from smasense.estimation.analyses import compare_families
from smasense.estimation.document import FAMILIES
from smasense.paper import findings
from smasense.paper.common import OUTSIDE, StageResult, outside_note, store_run
from smasense.paper.pipeline import Context
from smasense.paper.report import Table

PAIR_OWN, PAIR_BOTH = ["T.fwd", "R.fwd"], ["T.fwd", "R.fwd", "T.rev", "R.rev"]


def _pair_babble(job: tuple) -> tuple[list[dict], dict]:
    params, thermal_model, kw = job
    return simulate_babbling(BabblingParams(**params), thermal_model=thermal_model, rig="sim:pair", **kw)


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
        runs.setdefault(label, []).append(store_run(ctx.storage, samples, params, info=info))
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
