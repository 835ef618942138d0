"""Cross-validation and error metrics (pure functions)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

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


@dataclass
class CVResult:
    mae_N: float
    normalised: float | None
    per_fold: list[dict]
    predictions: np.ndarray      # out-of-fold predictions, shape (n,)
    floor_N: float


def cross_validate(X: np.ndarray, y: np.ndarray, fit: Callable, *, folds: int = 3, shuffle: bool = False,
                   seed: int = 0, floor_N: float = NORMALISED_FLOOR_N) -> CVResult:
    """k-fold CV of ``fit(X_train, y_train) -> model with .predict``; errors over all held-out samples."""
    y = np.asarray(y, dtype=float)
    pred = np.full(len(y), np.nan)
    per_fold = []
    for k, test in enumerate(kfold_indices(len(y), folds, shuffle=shuffle, seed=seed)):
        train = np.setdiff1d(np.arange(len(y)), test, assume_unique=True)
        model = fit(X[train], y[train])
        p = model.predict(X[test])
        pred[test] = p
        per_fold.append({"fold": k, "n_test": int(len(test)), "mae_N": mae(p - y[test]),
                         "normalised": normalised_error(y[test], p, floor_N)})
    return CVResult(mae(pred - y), normalised_error(y, pred, floor_N), per_fold, pred, floor_N)
