"""The estimator registry: fit self-sensing models on recorded runs, validate, calibrate, export, activate.

Requests are checked here (ParamError names the field) before any numerical work; routes stay thin.
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass

import numpy as np

from .estimation.document import FAMILIES, feature_names, history_spec, model_document, model_from_document
from .estimation.evaluator import Evaluator
from .estimation.export import to_c, to_python
from .estimation.history import HistorySpec, HistorySpecError, is_play_feature, play_features
from .estimation.hysteresis import branch_gap, branches
from .estimation.learned import fit_gbm, fit_mlp
from .estimation.poly import FitError, PAPER_COLD, fit_poly, regime_bounds, term_exponents
from .estimation.threshold import best, default_thresholds, sweep
from .estimation.validation import NORMALISED_FLOOR_N, cross_validate
from .experiments import ParamError
from .storage import Storage

log = logging.getLogger(__name__)

ALLOWED_INPUTS = ("T", "R", "theta")
TARGETS = {"no_contact": "F_sma", "contact_force": "F_ext"}
# default play radii by driver, in its unit: a few degC of reversal, and the resistance change over
# about the same temperature span (dR/dT ~ -4 mOhm/degC on the limb's coils); stated, not fitted
DEFAULT_RADII = {"T": (2.5, 7.5), "R": (0.01, 0.03)}


def requested_history(family: str, inputs: list[str], history: dict | None) -> HistorySpec | None:
    """The play operators of a history/gbm/mlp fit (None for poly); ParamError names the field."""
    if family == "poly":
        if history:
            raise ParamError("history", "a poly model has no history features (family: history, gbm or mlp)")
        return None
    history = dict(history or {})
    driver = history.get("driver") or ("T" if "T" in inputs else "R" if "R" in inputs else None)
    if driver is None or driver not in inputs:
        raise ParamError("history.driver", f"the play operators are driven by one of the inputs {inputs} (T or R)")
    if driver not in DEFAULT_RADII:
        raise ParamError("history.driver", "the driver is T or R")
    try:
        return HistorySpec(driver, tuple(history.get("radii") or DEFAULT_RADII[driver]))
    except HistorySpecError as exc:
        raise ParamError("history.radii", str(exc)) from None


@dataclass
class Dataset:
    X: np.ndarray          # the inputs, then the history features (if any)
    y: np.ndarray
    t: np.ndarray
    run: np.ndarray
    hash: str
    n_dropped: int
    names: list[str]       # the columns of X
    branch: np.ndarray | None = None   # +1 heating, -1 cooling, 0 neither (dT/dt over 2 s; for evaluation only)

    def strided(self, max_samples: int) -> "Dataset":
        """Every k-th row so at most ``max_samples`` remain (features were computed at the full rate)."""
        k = max(1, -(-len(self.y) // max_samples))
        if k == 1:
            return self
        pick = slice(None, None, k)
        return Dataset(self.X[pick], self.y[pick], self.t[pick], self.run[pick], self.hash, self.n_dropped, self.names,
                       None if self.branch is None else self.branch[pick])

    def without_history(self) -> "Dataset":
        """The same rows with the inputs alone (the poly family's view of a history dataset)."""
        keep = [i for i, n in enumerate(self.names) if not is_play_feature(n)]
        return Dataset(self.X[:, keep], self.y, self.t, self.run, self.hash, self.n_dropped,
                       [self.names[i] for i in keep], self.branch)


def load_dataset(storage: Storage, run_ids: list[int], inputs: list[str], target: str,
                 T_max: float | None = None, history: HistorySpec | None = None, *,
                 with_branches: bool = False) -> Dataset:
    """Rows of the runs with every needed column present (and T <= T_max when given), in time order.

    History features are computed on each run's whole series first (causally, as the live loop
    does), then rows are dropped: a dropped row still moved the play operators. ``with_branches``
    labels each row heating or cooling (for comparisons; fits do not need it)."""
    if not run_ids:
        raise ParamError("run_ids", "give at least one run id")
    cols = list(dict.fromkeys([*inputs, target, "T"] if T_max is not None else [*inputs, target]))
    blocks, runs, ts, brs, dropped = [], [], [], [], 0
    for rid in run_ids:
        run = storage.get_run(rid)                      # RunNotFound -> 404
        arrays = storage.sample_arrays(rid)
        if not len(arrays["t"]):
            raise ParamError("run_ids", f"run {rid} has no samples")
        missing = [c for c in cols if not np.isfinite(arrays[c]).any()]
        if missing:
            raise ParamError("run_ids", f"run {rid} ({run['kind']}) has no {', '.join(missing)} column data")
        a = np.column_stack([arrays[c] for c in cols])
        if history is not None:
            a = np.column_stack([a, play_features(arrays[history.driver], history.radii)])
        t = arrays["t"]
        ok = np.all(np.isfinite(a), axis=1)
        if T_max is not None:
            ok &= a[:, cols.index("T")] <= T_max
        dropped += int((~ok).sum())
        if with_branches:
            brs.append(branches(t, arrays["T"])[ok])
        blocks.append(a[ok])
        ts.append(t[ok])
        runs.append(np.full(int(ok.sum()), rid))
    A = np.concatenate(blocks)
    extra = list(range(len(cols), A.shape[1]))
    X = A[:, [cols.index(c) for c in inputs] + extra]
    y = A[:, cols.index(target)]
    digest = hashlib.sha256(np.ascontiguousarray(A[:, [cols.index(c) for c in [*inputs, target]]]).tobytes()).hexdigest()
    return Dataset(X, y, np.concatenate(ts), np.concatenate(runs), digest[:16], dropped,
                   list(inputs) + (history.names if history else []), np.concatenate(brs) if with_branches else None)


def check_request(inputs: list[str], degree: int, folds: int, family: str = "poly") -> None:
    if family not in FAMILIES:
        raise ParamError("family", f"unknown family {family!r}; choose from {list(FAMILIES)}")
    bad = [i for i in inputs if i not in ALLOWED_INPUTS]
    if bad:
        raise ParamError("inputs", f"unknown inputs {bad}; choose from {list(ALLOWED_INPUTS)}")
    if not inputs or len(set(inputs)) != len(inputs):
        raise ParamError("inputs", "give one or more distinct inputs")
    if degree < 1:
        raise ParamError("degree", "degree must be >= 1")
    if degree > 8:
        raise ParamError("degree", "degree above 8 is not supported (ill-conditioned and overfitted)")
    if folds < 2:
        raise ParamError("folds", "folds must be >= 2")


def play_names(names: list[str]) -> list[str]:
    return [n for n in names if is_play_feature(n)]


def family_fit(family: str, names: list[str], degree: int, cold: dict | None):
    """``fit(X, y) -> model`` of a family over the feature columns ``names``."""
    if family in ("poly", "history"):
        return lambda X, y: fit_poly(X, y, names, degree, cold=cold, linear_in=play_names(names))
    return fit_gbm if family == "gbm" else fit_mlp


def fit_and_validate(ds: Dataset, degree: int, *, cold: dict | None, folds: int,
                     shuffle: bool, seed: int = 0, family: str = "poly"):
    names = ds.names
    if family in ("gbm", "mlp"):
        if folds > len(ds.y):
            raise ParamError("folds", f"folds ({folds}) exceed the {len(ds.y)} usable samples")
        fit = family_fit(family, names, degree, None)
        try:
            return fit(ds.X, ds.y), cross_validate(ds.X, ds.y, fit, folds=folds, shuffle=shuffle, seed=seed)
        except FitError as exc:
            raise ParamError("run_ids", str(exc)) from None
    p = len(term_exponents(names, degree, play_names(names)))
    need = p * (2 if cold else 1) + 1
    if len(ds.y) < need:
        raise ParamError("run_ids", f"{len(ds.y)} usable samples for {p} terms per regime: too few "
                         f"(degree {degree} needs more than {need - 1}); lower the degree or add runs")
    if folds > len(ds.y):
        raise ParamError("folds", f"folds ({folds}) exceed the {len(ds.y)} usable samples")
    fit = family_fit(family, names, degree, cold)
    try:
        model = fit(ds.X, ds.y)
        cv = cross_validate(ds.X, ds.y, fit, folds=folds, shuffle=shuffle, seed=seed)
    except FitError as exc:
        raise ParamError("degree" if "underdetermined" in str(exc) or "rank" in str(exc) else "regimes", str(exc)) from None
    return model, cv


class Registry:
    def __init__(self, storage: Storage) -> None:
        self.storage = storage

    def fit(self, *, kind: str, run_ids: list[int], inputs: list[str], degree: int, folds: int, shuffle: bool,
            T_max: float | None, regimes: str, cold: dict | None = None, target: str | None = None,
            family: str = "poly", history: dict | None = None) -> dict:
        check_request(inputs, degree, folds, family)
        spec = requested_history(family, inputs, history)
        target = target or TARGETS[kind]
        if target not in (TARGETS[kind], *(("theta",) if kind == "no_contact" else ())):
            raise ParamError("target", f"a {kind} model predicts {TARGETS[kind]}"
                             + (" or theta (a pose model)" if kind == "no_contact" else ""))
        if target in inputs:
            raise ParamError("inputs", f"{target} is the target; it cannot also be an input")
        bounds = None
        if family in ("gbm", "mlp"):
            if regimes == "split":
                raise ParamError("regimes", f"a {family} model has no regimes (it learns them)")
            regimes = "none"
        if regimes == "auto" and kind == "no_contact":
            bounds = regime_bounds(inputs, cold or PAPER_COLD)
        elif regimes == "split":
            bounds = regime_bounds(inputs, cold or PAPER_COLD)
            if bounds is None:
                raise ParamError("regimes", "a regime split needs T or R among the inputs")
        ds = load_dataset(self.storage, run_ids, inputs, target, T_max, spec)
        regime_note = None
        try:
            model, cv = fit_and_validate(ds, degree, cold=bounds, folds=folds, shuffle=shuffle, family=family)
        except ParamError as exc:
            if not (regimes == "auto" and bounds is not None and exc.field == "regimes"):
                raise
            regime_note = f"single regime: the cold/hot split {bounds} failed ({exc}); use regimes 'split' to insist"
            model, cv = fit_and_validate(ds, degree, cold=None, folds=folds, shuffle=shuffle, family=family)
        if regime_note is None:
            regime_note = "cold/hot split " + str(bounds) if bounds else "single regime"
        training = {"run_ids": list(run_ids), "n_samples": int(len(ds.y)), "n_dropped": ds.n_dropped,
                    "data_sha256": ds.hash, "filters": {"T_max": T_max}, "regimes": regime_note,
                    "features": {"names": ds.names, "center": ds.X.mean(axis=0).tolist(),
                                 "scale": [float(v) if v > 0 else 1.0 for v in ds.X.std(axis=0)]}}
        unit = "deg" if target == "theta" else "N"
        validation = {"folds": folds, "shuffle": shuffle, "mae_N": cv.mae_N if unit == "N" else None,
                      "mae": cv.mae_N, "unit": unit, "normalised_error": cv.normalised,
                      "normalised_floor_N": cv.floor_N, "per_fold": cv.per_fold,
                      "target_mean_abs_N": float(np.mean(np.abs(ds.y)))}
        doc = model_document(model, id=None, kind=kind, target=target, classifier=None,
                             training=training, validation=validation, family=family, inputs=inputs, history=spec)
        stored = self.storage.add_model(kind, doc)
        # a preview of out-of-fold predictions for the page (time series of measured vs predicted)
        stride = max(1, len(ds.y) // 3000)
        preview = {"t": ds.t[::stride].round(4).tolist(), "run_id": ds.run[::stride].tolist(),
                   "measured": ds.y[::stride].round(6).tolist(), "predicted": cv.predictions[::stride].round(6).tolist()}
        self.storage.set_model_extra(stored["id"], {"preview": preview})
        return self.get(stored["id"])

    def get(self, model_id: int) -> dict:
        return self.storage.get_model(model_id)

    def document(self, model_id: int) -> dict:
        return self.storage.get_model(model_id)["document"]

    def export(self, model_id: int, fmt: str) -> tuple[str, str, str]:
        doc = self.document(model_id)
        if fmt == "c":
            return to_c(doc), "text/x-c", f"smasense_model_{model_id}.h"
        if fmt == "py":
            return to_python(doc), "text/x-python", f"smasense_model_{model_id}.py"
        import json

        return json.dumps(doc, indent=1), "application/json", f"smasense_model_{model_id}.json"

    def calibrate_threshold(self, model_id: int, *, objective: str, contact_floor_N: float,
                            high_force_N: float | None, run_ids: list[int] | None) -> dict:
        record = self.storage.get_model(model_id)
        doc = record["document"]
        if doc["kind"] != "contact_force":
            raise ParamError("model", "thresholds calibrate contact_force models")
        runs = run_ids or doc["training"]["run_ids"]
        T_max = (doc["training"].get("filters") or {}).get("T_max")
        family = doc.get("family") or "poly"
        ds = load_dataset(self.storage, runs, doc["inputs"], "F_ext", T_max, history_spec(doc))
        # out-of-fold predictions when calibrating on the training runs, so thresholds are honest
        if run_ids is None:
            v = doc["validation"]
            cold = doc["regimes"][0]["when"] if len(doc.get("regimes") or []) > 1 else None
            fit = family_fit(family, ds.names, doc.get("degree") or 0, cold)
            F_hat = cross_validate(ds.X, ds.y, fit, folds=v["folds"], shuffle=v["shuffle"]).predictions
        else:
            F_hat = model_from_document(doc).predict(ds.X)
        truth = ds.y > contact_floor_N
        if truth.all() or not truth.any():
            raise ParamError("contact_floor_N", f"with a floor of {contact_floor_N} N the data have "
                             f"{'only' if truth.all() else 'no'} contact samples; both are needed")
        curve = sweep(F_hat, ds.y, contact_floor_N, default_thresholds(F_hat))
        f1_best, pre_best = best(curve, "f1"), best(curve, "precision")
        chosen = f1_best if objective == "f1" else pre_best
        high = None
        if high_force_N == "auto":
            high_force_N = float(np.percentile(ds.y[truth], 80))
        if high_force_N is not None:
            if not (ds.y > high_force_N).any():
                raise ParamError("high_force_N", f"no sample has F_ext above {high_force_N} N")
            high_curve = sweep(F_hat, ds.y, high_force_N, default_thresholds(F_hat))
            high = best(high_curve, "f1")
        thresholds = [chosen["threshold_N"]] + ([max(high["threshold_N"], chosen["threshold_N"])] if high else [])
        classifier = {"thresholds_N": thresholds, "levels": ["none", "contact", "high"][:len(thresholds) + 1],
                      "objective": objective, "contact_floor_N": contact_floor_N, "high_force_N": high_force_N,
                      "f1_optimal": f1_best, "precision_optimal": pre_best, "high": high,
                      "calibrated_on": {"run_ids": runs, "out_of_fold": run_ids is None}}
        doc["classifier"] = classifier
        self.storage.update_model_document(model_id, doc)
        self.storage.set_model_extra(model_id, {"threshold_curve": curve})
        return self.get(model_id) | {"curve": curve}


def compare_families(storage: Storage, run_ids: list[int], *, kind: str, inputs: list[str], target: str | None = None,
                     degree: int = 3, folds: int = 3, shuffle: bool = False, families=FAMILIES,
                     history: dict | None = None, max_samples: int = 24000, preview_points: int = 3000) -> dict:
    """Every family on one dataset with the same folds: errors per fold and per hysteresis branch,
    fit time, and out-of-fold predictions over time (strided) for the page. Nothing is stored."""
    import time as _time

    for family in families:
        check_request(inputs, degree, folds, family)
    target = target or TARGETS[kind]
    if target in inputs:
        raise ParamError("inputs", f"{target} is the target; it cannot also be an input")
    # one load for every family: the same rows; poly sees the inputs alone
    spec = requested_history("history", inputs, history) if any(f != "poly" for f in families) \
        else requested_history("poly", inputs, history)
    full = load_dataset(storage, run_ids, inputs, target, None, spec, with_branches=True).strided(max_samples)
    out, preview = [], None
    for family in families:
        ds = full.without_history() if family == "poly" else full
        t0 = _time.perf_counter()
        try:
            _, cv = fit_and_validate(ds, degree, cold=None, folds=folds, shuffle=shuffle, family=family)
        except ParamError as exc:
            out.append({"family": family, "error": str(exc), "field": exc.field})
            continue
        e = cv.predictions - ds.y
        row = {"family": family, "features": ds.names, "n_samples": int(len(ds.y)), "mae": cv.mae_N,
               "per_fold": [f["mae_N"] for f in cv.per_fold], "fit_and_cv_s": _time.perf_counter() - t0}
        for name, b in (("heating", 1), ("cooling", -1)):
            m = ds.branch == b
            row[f"mae_{name}"] = float(np.mean(np.abs(e[m]))) if m.any() else None
            row[f"bias_{name}"] = float(np.mean(e[m])) if m.any() else None
        out.append(row)
        stride = max(1, len(ds.y) // preview_points)
        if preview is None:
            preview = {"t": ds.t[::stride].round(4).tolist(), "run_id": ds.run[::stride].tolist(),
                       "branch": ds.branch[::stride].tolist(), "measured": ds.y[::stride].round(6).tolist(), "predicted": {}}
        preview["predicted"][family] = cv.predictions[::stride].round(6).tolist()
    ok = [r for r in out if "mae" in r]
    best_row = min(ok, key=lambda r: r["mae"]) if ok else None
    poly = next((r for r in ok if r["family"] == "poly"), None)
    return {"kind": kind, "target": target, "inputs": inputs, "degree": degree, "folds": folds, "shuffle": shuffle,
            "unit": "deg" if target == "theta" else "N", "run_ids": run_ids, "families": out, "preview": preview,
            "best": best_row["family"] if best_row else None,
            "gain_over_poly": (poly["mae"] / best_row["mae"]) if poly and best_row and best_row["mae"] > 0 else None}


def operating_limit(storage: Storage, run_ids: list[int], *, T_max_from: float, T_max_to: float, step: float,
                    degree: int = 3, folds: int = 3, shuffle: bool = False, tolerance: float = 0.25,
                    family: str = "poly") -> dict:
    """The paper's sweep (Fig. 7a): CV error of {T, theta} and {R, theta} contact-force models per T_max.

    The limit is the highest T_max up to which, at every swept T_max, the {R, theta} error stays
    within ``(1 + tolerance)`` of the {T, theta} error: where R can stand in for T.
    """
    if step <= 0 or T_max_to < T_max_from:
        raise ParamError("step", "need step > 0 and T_max_to >= T_max_from")
    levels = np.arange(T_max_from, T_max_to + step / 2, step)
    if len(levels) > 200:
        raise ParamError("step", f"{len(levels)} levels: at most 200")
    check_request(["T", "R", "theta"], degree, folds, family)
    # each signal set with its own history features (the play operators driven by T, or by R)
    sets, loaded = {}, {}
    for name, inputs in (("T_theta", ["T", "theta"]), ("R_theta", ["R", "theta"])):
        spec = requested_history(family, inputs, None)
        if spec not in loaded:                    # poly: both sets read the same rows
            loaded[spec] = load_dataset(storage, run_ids, ["T", "R", "theta"], "F_ext", None, spec)
        ds = loaded[spec]
        cols = [0 if name == "T_theta" else 1, 2, *range(3, ds.X.shape[1])]
        names = inputs + (spec.names if spec else [])
        sets[name] = (ds.X[:, cols], family_fit(family, names, degree, None))
    T, F = ds.X[:, 0], ds.y
    need = len(term_exponents(["T", "theta"], degree)) * 3
    rows, limit, holding = [], None, True
    for T_max in levels:
        m = T <= T_max
        row = {"T_max": float(T_max), "n_samples": int(m.sum()), "mae_T_theta_N": None, "mae_R_theta_N": None,
               "contact_fraction": float(np.mean(F[m] > NORMALISED_FLOOR_N)) if m.any() else None}
        if m.sum() < max(need, folds):
            row["note"] = f"too few samples (need {max(need, folds)})"
            rows.append(row)
            continue
        for name, (X, fit) in sets.items():
            try:
                cv = cross_validate(X[m], F[m], fit, folds=folds, shuffle=shuffle)
                row[f"mae_{name}_N"] = cv.mae_N
            except FitError as exc:
                row["note"] = str(exc)
        if row["mae_T_theta_N"] is not None and row["mae_R_theta_N"] is not None:
            row["ratio_R_over_T"] = row["mae_R_theta_N"] / row["mae_T_theta_N"] if row["mae_T_theta_N"] > 0 else None
            ok = row["ratio_R_over_T"] is not None and row["ratio_R_over_T"] <= 1.0 + tolerance
            holding = holding and ok
            if holding:
                limit = float(T_max)
        rows.append(row)
    return {"run_ids": run_ids, "family": family, "degree": degree, "folds": folds, "shuffle": shuffle, "tolerance": tolerance,
            "rule": f"highest T_max up to which MAE{{R,theta}} <= (1 + {tolerance}) x MAE{{T,theta}} at every swept T_max",
            "limit_T_max": limit, "sweep": rows, "n_samples": int(len(F)), "data_sha256": ds.hash}


def hysteresis_view(storage: Storage, run_id: int, *, x: str, y: str, model_id: int | None = None) -> dict:
    """A run's ``y`` against ``x`` on heating and cooling branches (by dT/dt), the gap between the
    branches at equal ``y``, and with a model its mean error on each branch."""
    storage.get_run(run_id)                                   # RunNotFound -> 404
    arrays = storage.sample_arrays(run_id)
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
        out["model"] = {"id": model_id, "inputs": doc["inputs"], "family": doc.get("family") or "poly",
                        "predicted": _json_floats(pred[pick]),
                        "mean_error_heating": float(np.nanmean(err[good & (br > 0)])) if (good & (br > 0)).any() else None,
                        "mean_error_cooling": float(np.nanmean(err[good & (br < 0)])) if (good & (br < 0)).any() else None,
                        "mae": float(np.nanmean(np.abs(err[good])))}
    return out


def surface_view(storage: Storage, model_id: int, *, n: int = 40) -> dict:
    """A model's predictions on an n x n grid of its first two features (the others at their training
    centre, ±2 scales around it), and which regime applies at each point."""
    n = max(5, min(n, 120))
    doc = storage.get_model(model_id)["document"]
    model = model_from_document(doc)
    names = feature_names(doc)
    stats = doc["training"].get("features") or {}
    if hasattr(model, "regimes"):
        c, s = model.scaling.center, model.scaling.scale
        regimes = model.regimes
    else:
        c, s = np.asarray(stats.get("center", np.zeros(len(names)))), np.asarray(stats.get("scale", np.ones(len(names))))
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
        return {"inputs": names, "x": axes[0].tolist(), "z": _json_floats(model.predict(X)), "regime": regime_of(X).tolist(),
                "regimes": regime_names}
    gx, gy = np.meshgrid(axes[0], axes[1])
    X = np.tile(c, (gx.size, 1))
    X[:, 0], X[:, 1] = gx.ravel(), gy.ravel()
    z = model.predict(X).reshape(gx.shape)
    return {"inputs": names, "x": axes[0].tolist(), "y": axes[1].tolist(), "z": [_json_floats(row) for row in z],
            "regime": regime_of(X).reshape(gx.shape).tolist(), "regimes": regime_names,
            "fixed": {names[i]: float(c[i]) for i in range(2, len(names))}}


def _json_floats(a) -> list:
    return [None if v != v else v for v in np.asarray(a, dtype=float).tolist()]
