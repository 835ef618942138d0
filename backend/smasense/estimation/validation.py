"""Cross-validation and error metrics (pure functions)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from smasense.estimation.poly import FitError

NORMALISED_FLOOR_N = 0.02   # |F| above this counts in the normalised error


def kfold_indices(n: int, folds: int, *, shuffle: bool = False, seed: int = 0) -> list[np.ndarray]:
    """Test-index sets of k folds: contiguous blocks in time order, or a seeded shuffle."""
    if folds < 2:
        raise FitError("folds must be >= 2")
    if folds > n:
        raise FitError(f"folds ({folds}) exceed the number of samples ({n})")
    order = np.random.default_rng(seed).permutation(n) if shuffle else np.arange(n)
    return [np.sort(part) for part in np.array_split(order, folds)]


def mae(e: np.ndarray) -> float:
    return float(np.mean(np.abs(e)))


def normalised_error(y: np.ndarray, y_hat: np.ndarray, floor_N: float = NORMALISED_FLOOR_N) -> float | None:
    """Mean of |e|/|y| over samples with |y| > floor_N (None when there are none)."""
    m = np.abs(y) > floor_N
    if not m.any():
        return None
    return float(np.mean(np.abs(y_hat[m] - y[m]) / np.abs(y[m])))


# A held-out row extrapolates when any checked input lies outside the range (min..max) its fold's
# training rows covered; a fold is marked when at least this share of its rows do.
EXTRAPOLATING_SHARE = 0.01
EXTRAPOLATION_RULE = ("a held-out row is outside when any input lies beyond the range its fold's training rows "
                      f"covered; a fold extrapolates when {EXTRAPOLATING_SHARE:.0%} or more of its rows are")


@dataclass
class CVResult:
    """Out-of-fold errors. The headline ``mae_N`` is over every held-out row (the paper's figure, in
    the target's unit); ``mae_inside`` leaves out the rows whose inputs lay outside their fold's
    training range, and ``inside`` marks the rows kept."""

    mae_N: float
    normalised: float | None
    per_fold: list[dict]
    predictions: np.ndarray      # out-of-fold predictions, shape (n,)
    floor_N: float
    inside: np.ndarray           # bool (n,): the row's inputs within its fold's training range
    mae_inside: float | None     # None when every row was outside

    @property
    def extrapolating_folds(self) -> list[int]:
        return [f["fold"] for f in self.per_fold if f["extrapolates"]]

    def extrapolation(self) -> dict:
        """What the headline figure rests on: how many held-out rows lay outside their training range,
        in which folds, and the error without them."""
        n = len(self.inside)
        n_out = int(n - self.inside.sum())
        return {"rule": EXTRAPOLATION_RULE, "headline": "mae over every held-out row; mae_inside without the "
                "rows outside their fold's training range", "n_outside": n_out,
                "share_outside": n_out / n if n else 0.0, "folds": self.extrapolating_folds,
                "mae_inside": self.mae_inside,
                "per_fold": [{k: f[k] for k in ("fold", "n_test", "n_outside", "outside", "mae_inside",
                                                "extrapolates")} for f in self.per_fold]}


def outside_range(X_train: np.ndarray, X_test: np.ndarray) -> np.ndarray:
    """bool (n_test, p): each test value beyond the min..max of its training column."""
    lo, hi = X_train.min(axis=0), X_train.max(axis=0)
    return (X_test < lo) | (X_test > hi)


def cross_validate(X: np.ndarray, y: np.ndarray, fit: Callable, *, folds: int = 3, shuffle: bool = False,
                   seed: int = 0, floor_N: float = NORMALISED_FLOOR_N,
                   inputs: Sequence[str] | None = None) -> CVResult:
    """k-fold CV of ``fit(X_train, y_train) -> model with .predict``; errors over all held-out samples.

    ``inputs`` names the leading columns of ``X`` whose training range each fold checks (default: every
    column, as ``x0``, ``x1``...); the columns after them (features derived from the inputs, such as the
    play operators') are not checked. Each fold reports its rows outside, per input, and its error
    without them.
    """
    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float)
    names = list(inputs) if inputs is not None else [f"x{j}" for j in range(X.shape[1])]
    checked = X[:, :len(names)]
    pred = np.full(len(y), np.nan)
    inside = np.ones(len(y), dtype=bool)
    per_fold = []
    for k, test in enumerate(kfold_indices(len(y), folds, shuffle=shuffle, seed=seed)):
        train = np.setdiff1d(np.arange(len(y)), test, assume_unique=True)
        model = fit(X[train], y[train])
        p = model.predict(X[test])
        pred[test] = p
        out = outside_range(checked[train], checked[test])
        row_out = out.any(axis=1)
        inside[test] = ~row_out
        e = p - y[test]
        per_fold.append({"fold": k, "n_test": int(len(test)), "mae_N": mae(e),
                         "normalised": normalised_error(y[test], p, floor_N),
                         "n_outside": int(row_out.sum()),
                         "outside": {name: int(out[:, j].sum()) for j, name in enumerate(names)},
                         "mae_inside": mae(e[~row_out]) if (~row_out).any() else None,
                         "extrapolates": bool(row_out.mean() >= EXTRAPOLATING_SHARE)})
    e = pred - y
    return CVResult(mae(e), normalised_error(y, pred, floor_N), per_fold, pred, floor_N, inside,
                    mae(e[inside]) if inside.any() else None)
