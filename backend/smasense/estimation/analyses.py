"""Analyses over recorded runs that fit and compare but store nothing: the paper's T_max sweep
(the operating limit), every estimator family on the same folds, a run's hysteresis branches, and
a model's prediction surface for the page.
"""

from __future__ import annotations

import logging
import math
import time
from functools import partial
from typing import Any, Callable, Protocol

import numpy as np

from smasense import limits
from smasense.errors import ParamError
from smasense.estimation import training
from smasense.estimation.document import FAMILIES, feature_names, model_from_document
from smasense.estimation.evaluator import Evaluator
from smasense.estimation.hysteresis import branch_gap, branches
from smasense.estimation.poly import FitError, term_exponents
from smasense.estimation.validation import EXTRAPOLATION_RULE, NORMALISED_FLOOR_N, cross_validate
from smasense.layout import Layout, split_column
from smasense.storage import Storage

log = logging.getLogger(__name__)


class Steps(Protocol):
    """Where a long analysis reports its steps (a job): each may raise to cancel it."""

    def begin(self, stage: str, total: int | None = None) -> None: ...

    def step(self, stage: str | None = None, total: int | None = None) -> None: ...


def compare_families(storage: Storage, run_ids: list[int], **kw) -> dict:
    """Every family on one dataset with the same folds: errors per fold and per hysteresis branch,
    fit time, and out-of-fold predictions over time (strided) for the page. Nothing is stored."""
    return families_work(storage, run_ids, **kw)(None)


def families_work(storage: Storage, run_ids: list[int], *, kind: str, inputs: list[str], target: str | None = None,
                  degree: int = 3, folds: int = 3, shuffle: bool = False, families=FAMILIES,
                  play_options: dict | None = None, max_samples: int = 24000,
                  preview_points: int = 3000) -> Callable[[Steps | None], dict]:
    """:func:`compare_families` checked now (a ParamError names what is wrong) and run later: the work,
    which reports each fit to ``steps`` (a job, :mod:`smasense.live.jobs`) when it is given one."""
    for family in families:
        training.check_request(inputs, degree, folds, family)
    target = target or training.TARGETS[kind]
    if target in inputs:
        raise ParamError("inputs", f"{target} is the target; it cannot also be an input")
    # one load for every family: the same rows; poly sees the inputs alone
    spec = training.requested_play("history", inputs, play_options) if any(f != "poly" for f in families) \
        else training.requested_play("poly", inputs, play_options)
    n_rows = min(training.check_runs(storage, run_ids), max_samples)
    training.check_fit_work(n_rows, families=families, fits=folds, n_inputs=len(inputs), degree=degree,
                            n_play=len(spec.radii) if spec else 0,
                            what=f"this comparison ({n_rows} samples, {folds} folds, {len(families)} families)")
    return partial(_compare_families, storage, run_ids, kind, inputs, target, degree, folds, shuffle, families,
                   spec, max_samples, preview_points)


def _compare_families(storage: Storage, run_ids: list[int], kind: str, inputs: list[str], target: str, degree: int,
                      folds: int, shuffle: bool, families, spec, max_samples: int, preview_points: int,
                      steps: Steps | None) -> dict:
    if steps is not None:
        steps.begin("loading the runs", total=len(families) * (folds + 1))
    full = training.load_dataset(storage, run_ids, inputs, target, None, spec, with_branches=True).strided(max_samples)
    out, preview = [], None
    for family in families:
        ds = full.inputs_only() if family == "poly" else full
        t0 = time.perf_counter()
        before = None if steps is None else partial(steps.step, f"fitting {family} ({folds} folds and the whole)")
        try:
            _, cv = training.fit_and_validate(ds, degree, cold=None, folds=folds, shuffle=shuffle, family=family,
                                              before_fit=before)
        except ParamError as exc:
            out.append({"family": family, "error": str(exc), "field": exc.field})
            continue
        e = cv.predictions - ds.y
        branch = ds.branch
        assert branch is not None                  # loaded with its hysteresis branches (load_dataset)
        row: dict[str, Any] = {"family": family, "features": ds.names, "n_samples": int(len(ds.y)), "mae": cv.mae_N,
               "per_fold": [f["mae_N"] for f in cv.per_fold], "extrapolation": cv.extrapolation(),
               "fit_and_cv_s": time.perf_counter() - t0}
        for name, b in (("heating", 1), ("cooling", -1)):
            m = branch == b
            row[f"mae_{name}"] = float(np.mean(np.abs(e[m]))) if m.any() else None
            row[f"bias_{name}"] = float(np.mean(e[m])) if m.any() else None
        out.append(row)
        stride = max(1, len(ds.y) // preview_points)
        if preview is None:
            preview = {
                "t": ds.t[::stride].round(4).tolist(),
                "run_id": ds.run[::stride].tolist(),
                "branch": branch[::stride].tolist(),
                "measured": ds.y[::stride].round(6).tolist(),
                "predicted": {},
            }
        preview["predicted"][family] = cv.predictions[::stride].round(6).tolist()
    ok = [r for r in out if "mae" in r]
    best_row = min(ok, key=lambda r: r["mae"]) if ok else None
    poly = next((r for r in ok if r["family"] == "poly"), None)
    return {
        "kind": kind,
        "target": target,
        "inputs": inputs,
        "degree": degree,
        "folds": folds,
        "shuffle": shuffle,
        "unit": "deg" if split_column(target)[0] == "theta" else "N",
        "run_ids": run_ids,
        "families": out,
        "preview": preview,
        "best": best_row["family"] if best_row else None,
        "gain_over_poly": (poly["mae"] / best_row["mae"]) if poly and best_row and best_row["mae"] > 0 else None,
    }


def sweep_columns(storage: Storage, run_ids: list[int], actuator: str | None) -> dict[str, str]:
    """The T, R, theta and F_ext the sweep reads: bare on one-coil runs; on runs with several actuators
    ``actuator``'s T and R and its limb's theta and F_ext (``T.fwd``, ``theta``, ... on the pair)."""
    run = storage.get_run(run_ids[0])
    doc = (run.get("rig") or {}).get("layout")
    layout = Layout.from_public(doc) if doc else None
    if layout is None or layout.single:
        if actuator is not None:
            raise ParamError("actuator", f"run {run_ids[0]} has one actuator: leave out actuator")
        return {"T": "T", "R": "R", "theta": "theta", "F_ext": "F_ext"}
    names = [a.name for a in layout.actuators]
    if actuator not in names:
        raise ParamError("actuator", f"run {run_ids[0]} has the actuators {names}: name the one whose T and R to sweep")
    limb = next(a.limb for a in layout.actuators if a.name == actuator)
    return {"T": layout.column("T", actuator), "R": layout.column("R", actuator),
            "theta": layout.column("theta", limb), "F_ext": layout.column("F_ext", limb)}


def operating_limit(storage: Storage, run_ids: list[int], **kw) -> dict:
    """The paper's sweep (Fig. 7a): CV error of {T, theta} and {R, theta} contact-force models per T_max.

    The limit is the highest T_max up to which, at every swept T_max, the {R, theta} error stays
    within ``(1 + tolerance)`` of the {T, theta} error: where R can stand in for T. On runs with several
    actuators the sweep is of one ``actuator`` (its T and R, its limb's theta and F_ext).
    """
    return sweep_work(storage, run_ids, **kw)(None)


def sweep_work(storage: Storage, run_ids: list[int], *, T_max_from: float, T_max_to: float, step: float,
               degree: int = 3, folds: int = 3, shuffle: bool = False, tolerance: float = 0.25,
               family: str = "poly", actuator: str | None = None) -> Callable[[Steps | None], dict]:
    """:func:`operating_limit` checked now and run later, reporting each level to ``steps``."""
    if not (step > 0 and T_max_to >= T_max_from):
        raise ParamError("step", "need step > 0 and T_max_to >= T_max_from")
    n_levels = math.floor((T_max_to - T_max_from) / step + 0.5) + 1     # counted before anything is allocated
    if n_levels > limits.MAX_SWEEP_LEVELS:
        raise ParamError("step", f"{n_levels} levels: at most {limits.MAX_SWEEP_LEVELS}")
    levels = T_max_from + step * np.arange(n_levels)
    training.check_request(["T", "R", "theta"], degree, folds, family)
    n_rows = training.check_runs(storage, run_ids)     # before the columns are looked up in them
    col = sweep_columns(storage, run_ids, actuator)
    play = None if family == "poly" else training.requested_play(family, [col["T"], col["theta"]], None)
    training.check_fit_work(n_rows, families=(family,), fits=n_levels * 2 * folds, n_inputs=2, degree=degree,
                            n_play=0 if play is None else len(play.radii),
                            what=f"this sweep ({n_rows} samples, {n_levels} levels x 2 signal sets x {folds} folds)")
    return partial(_sweep, storage, run_ids, levels, degree, folds, shuffle, tolerance, family, actuator, col)


def _sweep(storage: Storage, run_ids: list[int], levels: np.ndarray, degree: int, folds: int, shuffle: bool,
           tolerance: float, family: str, actuator: str | None, col: dict[str, str], steps: Steps | None) -> dict:
    Tc, Rc, thc = col["T"], col["R"], col["theta"]
    if steps is not None:
        steps.begin("loading the runs", total=len(levels))
    # each signal set with its own play-operator features (the play operators driven by T, or by R)
    sets, loaded = {}, {}
    for name, inputs in (("T_theta", [Tc, thc]), ("R_theta", [Rc, thc])):
        spec = training.requested_play(family, inputs, None)
        if spec not in loaded:                    # poly: both sets read the same rows
            loaded[spec] = training.load_dataset(storage, run_ids, [Tc, Rc, thc], col["F_ext"], None, spec)
        ds = loaded[spec]
        cols = [0 if name == "T_theta" else 1, 2, *range(3, ds.X.shape[1])]
        names = inputs + (spec.names if spec else [])
        sets[name] = (ds.X[:, cols], training.family_fit(family, names, degree, None), inputs)
    T, F = ds.X[:, 0], ds.y
    need = len(term_exponents(["T", "theta"], degree)) * 3
    rows, limit, holding = [], None, True
    for T_max in levels:
        if steps is not None:
            steps.step(f"T_max {T_max:g} degC: {{T, theta}} and {{R, theta}}, {folds} folds each")
        m = T <= T_max
        row: dict[str, Any] = {
            "T_max": float(T_max),
            "n_samples": int(m.sum()),
            "mae_T_theta_N": None,
            "mae_R_theta_N": None,
            "contact_fraction": float(np.mean(F[m] > NORMALISED_FLOOR_N)) if m.any() else None,
        }
        if m.sum() < max(need, folds):
            row["note"] = f"too few samples (need {max(need, folds)})"
            rows.append(row)
            continue
        for name, (X, fit, inputs) in sets.items():
            try:
                cv = cross_validate(X[m], F[m], fit, folds=folds, shuffle=shuffle, inputs=inputs)
                row[f"mae_{name}_N"] = cv.mae_N
                row[f"extrapolation_{name}"] = {k: v for k, v in cv.extrapolation().items()
                                                if k in ("n_outside", "folds", "mae_inside")}
            except FitError as exc:
                row["note"] = str(exc)
        if row["mae_T_theta_N"] is not None and row["mae_R_theta_N"] is not None:
            row["ratio_R_over_T"] = row["mae_R_theta_N"] / row["mae_T_theta_N"] if row["mae_T_theta_N"] > 0 else None
            ok = row["ratio_R_over_T"] is not None and row["ratio_R_over_T"] <= 1.0 + tolerance
            holding = holding and ok
            if holding:
                limit = float(T_max)
        rows.append(row)
    return {
        "run_ids": run_ids,
        "family": family,
        "degree": degree,
        "folds": folds,
        "shuffle": shuffle,
        "tolerance": tolerance,
        **({"actuator": actuator, "columns": col} if actuator is not None else {}),
        "rule": f"highest T_max up to which MAE{{R,theta}} <= (1 + {tolerance}) x MAE{{T,theta}} at every swept T_max",
        "limit_T_max": limit,
        "sweep": rows,
        "n_samples": int(len(F)),
        "data_sha256": ds.hash,
        "extrapolation_rule": EXTRAPOLATION_RULE,
    }


def hysteresis_view(storage: Storage, run_id: int, *, x: str, y: str, model_id: int | None = None) -> dict:
    """A run's ``y`` against ``x`` on heating and cooling branches (by dT/dt), the gap between the
    branches at equal ``y``, and with a model its mean error on each branch."""
    storage.get_run(run_id)                                   # RunNotFound -> 404
    arrays = storage.sample_arrays(run_id)
    absent = [c for c in dict.fromkeys((x, y, "T")) if c not in arrays]
    if absent:
        raise ParamError(absent[0], f"run {run_id} has no column {', '.join(absent)} (a rig with several actuators "
                         f"or limbs names them <column>.<name>: {[c for c in arrays if '.' in c][:8]})")
    t, X, Y, T = arrays["t"], arrays[x], arrays[y], arrays["T"]
    if not np.isfinite(X).any() or not np.isfinite(Y).any():
        raise ParamError(x if not np.isfinite(X).any() else y, f"run {run_id} has no {x}/{y} data")
    br = branches(t, T)
    ok = np.isfinite(X) & np.isfinite(Y)
    stride = max(1, int(ok.sum()) // 4000)
    pick = np.flatnonzero(ok)[::stride]
    lo, hi = np.nanpercentile(Y, 5), np.nanpercentile(Y, 95)
    out = {"run_id": run_id, "x": x, "y": y, "points": {"x": X[pick].tolist(), "y": Y[pick].tolist(),
                                                        "branch": br[pick].tolist(), "t": t[pick].tolist()},
           "gap": branch_gap(X, Y, br, np.linspace(lo, hi, 8), tol=max((hi - lo) / 16, 1e-9))}
    if model_id is not None:
        doc = storage.get_model(model_id)["document"]
        if doc["target"] != y:
            raise ParamError("model_id", f"model {model_id} predicts {doc['target']}, not {y}")
        pred = Evaluator(doc).series(arrays)
        good = np.isfinite(pred) & np.isfinite(Y)
        err = pred - Y
        out["model"] = {
            "id": model_id,
            "inputs": doc["inputs"],
            "family": doc.get("family") or "poly",
            "predicted": _json_floats(pred[pick]),
            "mean_error_heating": float(np.nanmean(err[good & (br > 0)])) if (good & (br > 0)).any() else None,
            "mean_error_cooling": float(np.nanmean(err[good & (br < 0)])) if (good & (br < 0)).any() else None,
            "mae": float(np.nanmean(np.abs(err[good]))),
        }
    return out


def surface_view(storage: Storage, model_id: int, *, n: int = 40) -> dict:
    """A model's predictions on an n x n grid of its first two features (the others at their training
    centre, ±2 scales around it), and which regime applies at each point."""
    if not 5 <= n <= limits.MAX_SURFACE_POINTS:
        raise ParamError("n", f"grid points per axis: 5 to {limits.MAX_SURFACE_POINTS}")
    doc = storage.get_model(model_id)["document"]
    model = model_from_document(doc)
    names = feature_names(doc)
    stats = doc["training"].get("features") or {}
    if hasattr(model, "regimes"):
        c, s = model.scaling.center, model.scaling.scale
        regimes = model.regimes
    else:
        c, s = (
            np.asarray(stats.get("center", np.zeros(len(names)))),
            np.asarray(stats.get("scale", np.ones(len(names)))),
        )
        regimes = []
    axes = [np.linspace(c[i] - 2 * s[i], c[i] + 2 * s[i], n) for i in range(min(2, len(names)))]

    def regime_of(X):
        out = np.zeros(X.shape[0], dtype=int)
        for k, r in reversed(list(enumerate(regimes))):
            out[r.holds(X, names)] = k
        return out

    regime_names = [r.name for r in regimes] or ["all"]
    if len(names) == 1:
        X = axes[0][:, None]
        return {
            "inputs": names,
            "x": axes[0].tolist(),
            "z": _json_floats(model.predict(X)),
            "regime": regime_of(X).tolist(),
            "regimes": regime_names,
        }
    gx, gy = np.meshgrid(axes[0], axes[1])
    X = np.tile(c, (gx.size, 1))
    X[:, 0], X[:, 1] = gx.ravel(), gy.ravel()
    z = model.predict(X).reshape(gx.shape)
    return {"inputs": names, "x": axes[0].tolist(), "y": axes[1].tolist(), "z": [_json_floats(row) for row in z],
            "regime": regime_of(X).reshape(gx.shape).tolist(), "regimes": regime_names,
            "fixed": {names[i]: float(c[i]) for i in range(2, len(names))}}


def _json_floats(a) -> list:
    return [None if v != v else v for v in np.asarray(a, dtype=float).tolist()]
