"""The estimator registry: fit self-sensing models on recorded runs and store them with their
cross-validation, calibrate their contact thresholds, export them.

The training rows and the fit itself are :mod:`smasense.estimation.training`; comparisons that store
nothing (the T_max sweep, the families, the hysteresis view) are :mod:`smasense.estimation.analyses`.
"""

from __future__ import annotations

import base64
import json
import logging
from typing import Literal

import numpy as np

from smasense.columns import CONTACT_LEVELS
from smasense.errors import ParamError
from smasense.estimation.codegen import to_c, to_python
from smasense.estimation.document import model_document, model_from_document, play_spec
from smasense.estimation.poly import PAPER_COLD, regime_bounds
from smasense.estimation.threshold import best, default_thresholds, sweep
from smasense.estimation.training import (
    SELF_SENSING,
    TARGETS,
    check_fit_work,
    check_request,
    check_runs,
    family_fit,
    fit_and_validate,
    load_dataset,
    requested_play,
)
from smasense.estimation.validation import cross_validate
from smasense.layout import split_column
from smasense.storage import Storage

log = logging.getLogger(__name__)


OOF_KEY = "out_of_fold"
OOF_MAX_ROWS = 500_000          # 4 MB of float64; a larger fit keeps none and calibration cross-validates again


def out_of_fold_extra(data_sha256: str, predictions: np.ndarray) -> dict:
    """A fit's out-of-fold predictions, kept with the model (float64, base64) so that a threshold
    calibration on the training runs reuses them instead of cross-validating the family again."""
    if len(predictions) > OOF_MAX_ROWS:
        return {}
    data = base64.b64encode(np.ascontiguousarray(predictions, dtype="<f8").tobytes()).decode("ascii")
    return {OOF_KEY: {"data_sha256": data_sha256, "n": int(len(predictions)), "f8": data}}


def stored_out_of_fold(extra: dict, data_sha256: str, n: int) -> np.ndarray | None:
    """The stored out-of-fold predictions when they are of exactly these rows (same data hash and count)."""
    oof = (extra or {}).get(OOF_KEY)
    if not oof or oof.get("data_sha256") != data_sha256 or oof.get("n") != n:
        return None
    return np.frombuffer(base64.b64decode(oof["f8"]), dtype="<f8").copy()


# the share of the no-contact rows whose out-of-fold estimate the threshold stays above (percent)
NO_CONTACT_QUANTILE = 99.5

class Registry:
    def __init__(self, storage: Storage) -> None:
        self.storage = storage

    def fit(self, *, kind: str, run_ids: list[int], inputs: list[str], degree: int, folds: int, shuffle: bool,
            T_max: float | None, regimes: str, cold: dict | None = None, target: str | None = None,
            family: str = "poly", play_options: dict | None = None) -> dict:
        check_request(inputs, degree, folds, family)
        spec = requested_play(family, inputs, play_options)
        target = target or TARGETS[kind]
        if kind == "no_contact" and split_column(target)[0] == "theta":
            kind = "pose"                  # the angle from self-sensing: what a pose model is
        if split_column(target)[0] != TARGETS[kind]:
            raise ParamError("target", f"a {kind} model predicts {TARGETS[kind]}"
                             + (" or theta (a pose model)" if kind == "no_contact" else ""))
        if target in inputs:
            raise ParamError("inputs", f"{target} is the target; it cannot also be an input")
        if kind == "pose" and (bad := [i for i in inputs if split_column(i)[0] not in SELF_SENSING]):
            raise ParamError("inputs", f"a pose model reads self-sensing signals only ({list(SELF_SENSING)}, any "
                             f"coil's): {bad} would put an angle sensor back in the loop")
        bounds = None
        if family in ("gbm", "mlp"):
            if regimes == "split":
                raise ParamError("regimes", f"a {family} model has no regimes (it learns them)")
            regimes = "none"
        if regimes == "auto" and kind in ("no_contact", "pose"):
            bounds = regime_bounds(inputs, cold or PAPER_COLD)
        elif regimes == "split":
            bounds = regime_bounds(inputs, cold or PAPER_COLD)
            if bounds is None:
                raise ParamError("regimes", "a regime split needs T or R among the inputs")
        rows = check_runs(self.storage, run_ids)
        check_fit_work(rows, families=(family,),
                       fits=(folds + 1) * (2 if regimes == "auto" and bounds is not None else 1),
                       n_inputs=len(inputs), degree=degree, n_play=len(spec.radii) if spec else 0,
                       what=f"this fit ({rows} samples, {folds} folds)")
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
                                 "scale": [float(v) if v > 0 else 1.0 for v in ds.X.std(axis=0)]},
                    # what the model was trained on, per measured input: the live indicator says "unknown"
                    # outside it (estimation/live_estimator.py) instead of guessing
                    "input_range": {name: [float(ds.X[:, k].min()), float(ds.X[:, k].max())]
                                    for k, name in enumerate(ds.names) if name in ds.input_names}}
        unit = "deg" if split_column(target)[0] == "theta" else "N"
        validation = {"folds": folds, "shuffle": shuffle, "mae_N": cv.mae_N if unit == "N" else None,
                      "mae": cv.mae_N, "unit": unit, "normalised_error": cv.normalised,
                      "normalised_floor_N": cv.floor_N, "per_fold": cv.per_fold, "extrapolation": cv.extrapolation(),
                      "target_mean_abs_N": float(np.mean(np.abs(ds.y)))}
        doc = model_document(model, id=None, kind=kind, target=target, classifier=None,
                             training=training, validation=validation, family=family, inputs=inputs, play=spec)
        # a preview of out-of-fold predictions for the page (time series of measured vs predicted)
        stride = max(1, len(ds.y) // 3000)
        preview = {
            "t": ds.t[::stride].round(4).tolist(),
            "run_id": ds.run[::stride].tolist(),
            "measured": ds.y[::stride].round(6).tolist(),
            "predicted": cv.predictions[::stride].round(6).tolist(),
        }
        stored = self.storage.add_model(
            kind, doc, extra={"preview": preview, **out_of_fold_extra(ds.hash, cv.predictions)}
        )
        return self.get(stored["id"])

    def get(self, model_id: int) -> dict:
        """A model's record as the API gives it (the stored out-of-fold predictions stay inside)."""
        record = self.storage.get_model(model_id)
        record["extra"] = {k: v for k, v in record["extra"].items() if k != OOF_KEY}
        return record

    def document(self, model_id: int) -> dict:
        return self.storage.get_model(model_id)["document"]

    def export(self, model_id: int, fmt: str) -> tuple[str, str, str]:
        doc = self.document(model_id)
        if fmt == "c":
            return to_c(doc), "text/x-c", f"smasense_model_{model_id}.h"
        if fmt == "py":
            return to_python(doc), "text/x-python", f"smasense_model_{model_id}.py"
        return json.dumps(doc, indent=1), "application/json", f"smasense_model_{model_id}.json"

    def calibrate_threshold(self, model_id: int, *, objective: str, contact_floor_N: float,
                            high_force_N: float | Literal["auto"] | None, run_ids: list[int] | None,
                            release: dict | None = None) -> dict:
        """Thresholds from a sweep of precision/recall/F1 on out-of-fold predictions (or on ``run_ids``);
        ``high_force_N`` "auto" is the 80th percentile of F_ext in contact. The classifier, its
        ``release`` options (hysteresis, release_fraction) and the curve are stored in one write."""
        record = self.storage.get_model(model_id)
        doc = record["document"]
        if doc["kind"] != "contact_force":
            raise ParamError("model", "thresholds calibrate contact_force models")
        runs = run_ids or doc["training"]["run_ids"]
        T_max = (doc["training"].get("filters") or {}).get("T_max")
        family = doc.get("family") or "poly"
        check_runs(self.storage, runs)
        # the force the model estimates is the truth: F_ext, or a limb's (F_ext.limb0) on a rig with several
        truth = doc["target"] if split_column(doc["target"])[0] == "F_ext" else "F_ext"
        ds = load_dataset(self.storage, runs, doc["inputs"], truth, T_max, play_spec(doc))
        # out-of-fold predictions when calibrating on the training runs, so thresholds are honest
        if run_ids is None:
            v = doc["validation"]
            F_hat = stored_out_of_fold(record["extra"], ds.hash, len(ds.y)) if truth == doc["target"] else None
            if F_hat is not None:        # the fit's own cross-validation, on the same rows: not run again
                outside = {k: x for k, x in v["extrapolation"].items() if k != "per_fold"}
            else:
                cold = doc["regimes"][0]["when"] if len(doc.get("regimes") or []) > 1 else None
                fit = family_fit(family, ds.names, doc.get("degree") or 0, cold)
                cv = cross_validate(ds.X, ds.y, fit, folds=v["folds"], shuffle=v["shuffle"], inputs=ds.input_names)
                F_hat, outside = cv.predictions, {k: x for k, x in cv.extrapolation().items() if k != "per_fold"}
        else:
            F_hat, outside = model_from_document(doc).predict(ds.X), None
        truth = ds.y > contact_floor_N
        if truth.all() or not truth.any():
            raise ParamError("contact_floor_N", f"with a floor of {contact_floor_N} N the data have "
                             f"{'only' if truth.all() else 'no'} contact samples; both are needed")
        curve = sweep(F_hat, ds.y, contact_floor_N, default_thresholds(F_hat))
        f1_best, pre_best = best(curve, "f1"), best(curve, "precision")
        chosen = dict(f1_best if objective == "f1" else pre_best)
        # the estimate with nothing touching must stay below the threshold: the live model's own F_hat on the
        # training rows with no contact, its 99.5th percentile, is the least threshold (the F1-best alone was
        # 0.011 N on a workflow's model while F_hat at rest reached 0.049 N). The live model's, not the
        # out-of-fold one's: a contiguous fold predicts a whole run from the others and its no-contact rows'
        # estimates reach 2 N where it extrapolates, which the live indicator does not (estimation/live_estimator.py)
        live_hat = model_from_document(doc).predict(ds.X)
        spread = float(np.nanpercentile(live_hat[~truth], NO_CONTACT_QUANTILE))
        if spread > chosen["threshold_N"]:
            at = sweep(F_hat, ds.y, contact_floor_N, np.array([spread]))
            chosen = {"threshold_N": spread, **{k: at[k][0] for k in ("precision", "recall", "f1")}}
        high = None
        if high_force_N == "auto":
            high_force_N = float(np.percentile(ds.y[truth], 80))
        if high_force_N is not None:
            if not (ds.y > high_force_N).any():
                raise ParamError("high_force_N", f"no sample has F_ext above {high_force_N} N")
            high_curve = sweep(F_hat, ds.y, high_force_N, default_thresholds(F_hat))
            high = best(high_curve, "f1")
        thresholds = [chosen["threshold_N"]] + ([max(high["threshold_N"], chosen["threshold_N"])] if high else [])
        classifier = {"thresholds_N": thresholds, "levels": list(CONTACT_LEVELS[:len(thresholds) + 1]),
                      "objective": objective, "contact_floor_N": contact_floor_N, "high_force_N": high_force_N,
                      "f1_optimal": f1_best, "precision_optimal": pre_best, "high": high,
                      "no_contact_spread_N": spread, "no_contact_quantile": NO_CONTACT_QUANTILE,
                      "chosen": chosen,
                      "calibrated_on": {"run_ids": runs, "out_of_fold": run_ids is None,
                                        "extrapolation": outside}}
        if release is not None:
            classifier["release"] = release
        doc["classifier"] = classifier
        self.storage.update_model(model_id, document=doc, extra={"threshold_curve": curve})
        return self.get(model_id) | {"curve": curve}


