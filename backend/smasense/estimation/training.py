"""Training sets for the estimators: which runs, inputs and target a request names, checked
(ParamError names the field) before any numerical work; the rows loaded in time order, with the
play-operator features computed on each run's whole series; the family's fit and its cross-validation.

Used by the registry (fits that are stored) and by the analyses (fits that are compared, never stored).
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass
from typing import Callable

import numpy as np

from smasense import limits
from smasense.errors import ParamError
from smasense.estimation.document import FAMILIES
from smasense.estimation.hysteresis import branches
from smasense.estimation.learned import fit_gbm, fit_mlp
from smasense.estimation.play import PREFIX as PLAY_PREFIX
from smasense.estimation.play import (
    PlaySpec,
    PlaySpecError,
    is_play_feature,
    play_features,
)
from smasense.estimation.poly import FitError, TooManyTerms, fit_poly, term_exponents
from smasense.estimation.validation import cross_validate
from smasense.layout import split_column
from smasense.storage import Storage

log = logging.getLogger(__name__)

ALLOWED_INPUTS = ("T", "R", "theta", "theta_hat", "bend")
SELF_SENSING = ("T", "R")          # what a pose model may read: the coil's own signals, no angle sensor
TARGETS = {"no_contact": "F_sma", "contact_force": "F_ext", "pose": "theta"}
# default play radii by driver, in its unit: a few degC of reversal, and the resistance change over
# about the same temperature span (dR/dT ~ -4 mOhm/degC on the limb's coils); stated, not fitted
DEFAULT_RADII = {"T": (2.5, 7.5), "R": (0.01, 0.03)}


def requested_play(family: str, inputs: list[str], options: dict | None) -> PlaySpec | None:
    """The play operators of a history/gbm/mlp fit (None for poly); ParamError names the field."""
    if family == "poly":
        if options:
            raise ParamError("history", "a poly model has no history features (family: history, gbm or mlp)")
        return None
    options = dict(options or {})
    bases = {i: split_column(i)[0] for i in inputs}
    driver = options.get("driver") or next((i for b in ("T", "R") for i in inputs if bases[i] == b), None)
    if driver is None or driver not in inputs:
        raise ParamError("history.driver", f"the play operators are driven by one of the inputs {inputs} (T or R)")
    if bases[driver] not in DEFAULT_RADII:
        raise ParamError("history.driver", "the driver is T or R (or a coil's: T.fwd)")
    try:
        return PlaySpec(driver, tuple(options.get("radii") or DEFAULT_RADII[bases[driver]]))
    except PlaySpecError as exc:
        raise ParamError("history.radii", str(exc)) from None


@dataclass
class Dataset:
    X: np.ndarray          # the inputs, then the play-operator features (if any)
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

    @property
    def input_names(self) -> list[str]:
        """The measured inputs among the columns (they come first; play features follow)."""
        return [n for n in self.names if not is_play_feature(n)]

    def inputs_only(self) -> "Dataset":
        """The same rows with the inputs alone (the poly family's view of a dataset with play features)."""
        keep = [i for i, n in enumerate(self.names) if not is_play_feature(n)]
        return Dataset(self.X[:, keep], self.y, self.t, self.run, self.hash, self.n_dropped,
                       [self.names[i] for i in keep], self.branch)


def load_dataset(storage: Storage, run_ids: list[int], inputs: list[str], target: str,
                 T_max: float | None = None, play: PlaySpec | None = None, *,
                 with_branches: bool = False) -> Dataset:
    """Rows of the runs with every needed column present (and T <= T_max when given), in time order.

    Play-operator features are computed on each run's whole series first (causally, as the live loop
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
        absent = [c for c in cols if c not in arrays]
        if absent:
            bases = {split_column(a)[0] for a in absent}
            named = sorted(c for c in arrays if split_column(c)[0] in bases)
            raise ParamError("inputs", f"run {rid} has no column {', '.join(absent)}: it was recorded on a rig with "
                             f"several actuators or limbs{f' (its columns: {named})' if named else ''}")
        missing = [c for c in cols if not np.isfinite(arrays[c]).any()]
        if missing:
            raise ParamError("run_ids", f"run {rid} ({run['kind']}) has no {', '.join(missing)} column data")
        a = np.column_stack([arrays[c] for c in cols])
        if play is not None:
            a = np.column_stack([a, play_features(arrays[play.driver], play.radii)])
        t = arrays["t"]
        ok = np.all(np.isfinite(a), axis=1)
        if T_max is not None:
            ok &= a[:, cols.index("T")] <= T_max
        dropped += int((~ok).sum())
        if with_branches:       # heating or cooling by the temperature the model reads (a pair's first coil's)
            T_col = next((c for c in [*inputs, *arrays] if split_column(c)[0] == "T"), None)
            brs.append(branches(t, arrays[T_col])[ok] if T_col else np.zeros(int(ok.sum()), dtype=int))
        blocks.append(a[ok])
        ts.append(t[ok])
        runs.append(np.full(int(ok.sum()), rid))
    A = np.concatenate(blocks)
    extra = list(range(len(cols), A.shape[1]))
    X = A[:, [cols.index(c) for c in inputs] + extra]
    y = A[:, cols.index(target)]
    digest = hashlib.sha256(
        np.ascontiguousarray(A[:, [cols.index(c) for c in [*inputs, target]]]).tobytes()
    ).hexdigest()
    return Dataset(X, y, np.concatenate(ts), np.concatenate(runs), digest[:16], dropped,
                   list(inputs) + (play.names if play else []), np.concatenate(brs) if with_branches else None)


# fitting time per row and fit on the development machine (2 cores; bench/README.md, "Requests that
# size work"): the polynomial's least squares grows with its number of terms, the learned families are
# per row; conservative, so the estimate errs towards refusing
POLY_US_PER_ROW_TERM = 0.08
LEARNED_US_PER_ROW = {"gbm": 60.0, "mlp": 150.0}


def fit_cost_s(rows: int, fits: int, family: str, n_inputs: int, degree: int, n_play: int = 0) -> float:
    """Estimated seconds of ``fits`` fits of ``family`` on ``rows`` rows, before anything is loaded."""
    if family in LEARNED_US_PER_ROW:
        per_row = LEARNED_US_PER_ROW[family]
    else:
        names = [f"x{i}" for i in range(n_inputs)] + [f"{PLAY_PREFIX}{i}" for i in range(n_play)]
        per_row = POLY_US_PER_ROW_TERM * len(term_exponents(names, degree, names[n_inputs:]))
    return rows * fits * per_row * 1e-6


def check_work(cost_s: float, what: str) -> None:
    """Refuse a request whose fitting would take more than ``limits.MAX_FIT_WORK_S`` (a 422 on run_ids)."""
    if cost_s > limits.MAX_FIT_WORK_S:
        raise ParamError(
            "run_ids",
            f"{what} would take about {cost_s:.0f} s of fitting: at most "
            f"{limits.MAX_FIT_WORK_S:g} s; use fewer or shorter runs, fewer folds or levels, a lower degree "
            "or a memoryless family",
        )


def check_fit_work(rows: int, *, families, fits: int, n_inputs: int, degree: int, n_play: int = 0,
                   what: str) -> None:
    """The one bound on a fit's work (:func:`check_work`): ``fits`` fits of each of ``families`` on ``rows`` rows
    (as :func:`check_runs` counted them, or fewer where the fit strides), the play features for every family but
    poly. ``what`` names the work in the refusal."""
    check_work(sum(fit_cost_s(rows, fits, f, n_inputs, degree, 0 if f == "poly" else n_play) for f in families),
               what)


def check_runs(storage: Storage, run_ids: list[int]) -> int:
    """The runs a request names exist (RunNotFound: 404), are distinct and few enough, and hold together
    at most ``limits.MAX_TRAINING_ROWS`` samples: checked from their records, before anything is loaded.
    Returns that number of samples."""
    if not run_ids:
        raise ParamError("run_ids", "give at least one run id")
    if len(set(run_ids)) != len(run_ids):
        raise ParamError("run_ids", "each run may be given once")
    if len(run_ids) > limits.MAX_RUN_IDS:
        raise ParamError("run_ids", f"{len(run_ids)} runs: at most {limits.MAX_RUN_IDS}")
    rows = sum(int(storage.get_run(rid)["n_samples"] or 0) for rid in run_ids)
    if rows > limits.MAX_TRAINING_ROWS:
        raise ParamError("run_ids", f"the runs hold {rows} samples together: at most {limits.MAX_TRAINING_ROWS}")
    return rows


def check_request(inputs: list[str], degree: int, folds: int, family: str = "poly") -> None:
    if family not in FAMILIES:
        raise ParamError("family", f"unknown family {family!r}; choose from {list(FAMILIES)}")
    bad = [i for i in inputs if split_column(i)[0] not in ALLOWED_INPUTS]
    if bad:
        raise ParamError("inputs", f"unknown inputs {bad}; choose from {list(ALLOWED_INPUTS)}")
    if not inputs or len(set(inputs)) != len(inputs):
        raise ParamError("inputs", "give one or more distinct inputs")
    if degree < 1:
        raise ParamError("degree", "degree must be >= 1")
    if degree > limits.MAX_DEGREE:
        raise ParamError(
            "degree", f"degree above {limits.MAX_DEGREE} is not supported (ill-conditioned and overfitted)"
        )
    if not 2 <= folds <= limits.MAX_FOLDS:
        raise ParamError("folds", f"folds must be 2 to {limits.MAX_FOLDS}")


def play_names(names: list[str]) -> list[str]:
    return [n for n in names if is_play_feature(n)]


def family_fit(family: str, names: list[str], degree: int, cold: dict | None):
    """``fit(X, y) -> model`` of a family over the feature columns ``names``."""
    if family in ("poly", "history"):
        return lambda X, y: fit_poly(X, y, names, degree, cold=cold, linear_in=play_names(names))
    return fit_gbm if family == "gbm" else fit_mlp


def announced(fit, before: Callable[[], None] | None):
    """``fit`` that calls ``before()`` first: a job's step (and its chance to be cancelled) per fit."""
    if before is None:
        return fit

    def announced_fit(X, y):
        before()
        return fit(X, y)
    return announced_fit


def fit_and_validate(ds: Dataset, degree: int, *, cold: dict | None, folds: int,
                     shuffle: bool, seed: int = 0, family: str = "poly", before_fit: Callable[[], None] | None = None):
    """The model on every row and its k-fold CV: ``folds + 1`` fits, each after ``before_fit()``."""
    names = ds.names
    if family in ("gbm", "mlp"):
        if folds > len(ds.y):
            raise ParamError("folds", f"folds ({folds}) exceed the {len(ds.y)} usable samples")
        fit = announced(family_fit(family, names, degree, None), before_fit)
        try:
            return fit(ds.X, ds.y), cross_validate(ds.X, ds.y, fit, folds=folds, shuffle=shuffle, seed=seed,
                                                   inputs=ds.input_names)
        except FitError as exc:
            raise ParamError("run_ids", str(exc)) from None
    p = len(term_exponents(names, degree, play_names(names)))
    need = p * (2 if cold else 1) + 1
    if len(ds.y) < need:
        raise ParamError("run_ids", f"{len(ds.y)} usable samples for {p} terms per regime: too few "
                         f"(degree {degree} needs more than {need - 1}); lower the degree or add runs")
    if folds > len(ds.y):
        raise ParamError("folds", f"folds ({folds}) exceed the {len(ds.y)} usable samples")
    fit = announced(family_fit(family, names, degree, cold), before_fit)
    try:
        model = fit(ds.X, ds.y)
        cv = cross_validate(ds.X, ds.y, fit, folds=folds, shuffle=shuffle, seed=seed, inputs=ds.input_names)
    except TooManyTerms as exc:             # the degree asks more than the data can determine
        raise ParamError("degree", str(exc)) from None
    except FitError as exc:                 # the rest: the regime split the request asked for
        raise ParamError("regimes", str(exc)) from None
    return model, cv


