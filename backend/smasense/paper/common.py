"""What the reproduction's stages share: a stage's result, the cell that says a fold extrapolated, a
babbling run as a task (:mod:`smasense.tasks` runs them), a simulated run stored."""

from __future__ import annotations

from dataclasses import dataclass, field

from smasense.control.babbling import BabblingParams
from smasense.control.batch import simulate_babbling
from smasense.estimation.live_estimator import LiveEstimator
from smasense.paper import findings
from smasense.paper.report import Figure, Part, Table
from smasense.storage import Storage


def outside_note(extrapolation: dict | None) -> str:
    """A table cell: how many held-out rows lay outside their fold's training range, and the error without them."""
    if not extrapolation:
        return ""
    n = extrapolation["n_outside"]
    if not n:
        return "0"
    folds = ", ".join(str(k + 1) for k in extrapolation["folds"])
    inside = extrapolation["mae_inside"]
    return (f"{n} ({f'fold {folds} extrapolates' if folds else 'no fold marked'}; "
            f"MAE without: {'-' if inside is None else f'{inside:.4g}'})")


OUTSIDE = "rows outside the training range (CV, folds marked; MAE without them)"


def or_none(v) -> str:
    """A number for a title, or ``none`` where a stage found none (the T_max sweep's limit)."""
    return "none" if v is None else f"{v:g}"


def babble_job(job: tuple) -> list[dict]:
    """One babbling run (a task): (params dict, seed, thermal model, sim params,
    instrument seed[, extra]); ``extra``: a pose model document to run live (``pose``, it fills
    theta_hat as the server would), where the plate touches (``plate_at_mm``)."""
    params, seed, tm, sim_params, instrument_seed, *rest = job
    extra = rest[0] if rest else {}
    estimator = LiveEstimator(pose=extra["pose"]) if extra.get("pose") else None
    samples, _ = simulate_babbling(BabblingParams(**params), seed=seed, thermal_model=tm, sim_params=sim_params,
                                   instrument_seed=instrument_seed, estimator=estimator,
                                   plate_at_mm=extra.get("plate_at_mm"))
    return samples


def store_run(
    storage: Storage, samples: list[dict], params: dict, kind: str = "babbling", info: dict | None = None
) -> int:
    """Store a simulated run; ``info`` (a batch simulation's) gives its rig's layout and columns (None: the
    one-coil rig's)."""
    if info is not None and "columns" in info:
        return storage.import_run(kind, params, samples, columns=info["columns"],
                                  rig={"kind": "sim", "name": info["rig_name"], "layout": info["layout"]})["id"]
    return storage.import_run(kind, params, samples, rig={"kind": "sim", "name": "simulated SMA limb, one coil"})["id"]


@dataclass
class StageResult:
    parts: list[Part] = field(default_factory=list)        # tables, figures and text, in report order
    findings: list[findings.Finding] = field(default_factory=list)
    summary: dict = field(default_factory=dict)            # entries of summary.json

    @property
    def tables(self) -> list[Table]:
        return [p for p in self.parts if isinstance(p, Table)]

    @property
    def figures(self) -> list[Figure]:
        return [p for p in self.parts if isinstance(p, Figure)]
