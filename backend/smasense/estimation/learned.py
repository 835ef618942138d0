"""Learned families over the same features as ``history``: gradient-boosted trees and a small MLP.

Both are fitted with scikit-learn and then *written out* as plain numbers (tree nodes; layer
weights), so that the document, the live loop, the exported Python module and the C header all
evaluate the same arithmetic without scikit-learn (``evaluator.py``, ``codegen.py``).

- ``gbm``: ``HistGradientBoostingRegressor`` (squared error, 150 trees of at most 15 leaves,
  learning rate 0.1, no early stopping so a fit is deterministic). Its trees split on raw feature
  values (``x <= threshold`` goes left), so a tree walk over the node table reproduces it.
- ``mlp``: ``MLPRegressor`` with one hidden layer of 16 tanh units, L-BFGS, L2 1e-4, on standardised
  features and target. Chosen as the smallest network that is smooth (tanh, so it interpolates
  between training points like the polynomial rather than in steps like the trees), exports to a
  few hundred numbers, and runs in microseconds per tick in pure Python.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smasense.estimation.poly import FitError, Scaling, training_arrays

GBM_PARAMS = {"max_iter": 150, "learning_rate": 0.1, "max_leaf_nodes": 15, "min_samples_leaf": 20,
              "early_stopping": False, "random_state": 0}
MLP_PARAMS = {"hidden_layer_sizes": (16,), "activation": "tanh", "solver": "lbfgs", "alpha": 1e-4,
              "max_iter": 400, "random_state": 0}


def _check(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    X, y = training_arrays(X, y)
    if X.shape[0] < 50:
        raise FitError(f"{X.shape[0]} samples: too few for a learned model (at least 50)")
    return X, y


@dataclass(frozen=True)
class GBMModel:
    """Trees as node tables: feature, threshold, left, right, is_leaf, value; plus the baseline."""

    baseline: float
    trees: list[
        dict
    ]  # {"feature": [...], "threshold": [...], "left": [...], "right": [...], "leaf": [...], "value": [...]}

    def predict(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, dtype=float))
        out = np.full(X.shape[0], self.baseline)
        rows = np.arange(X.shape[0])
        for tree in self.trees:
            feature, threshold = np.asarray(tree["feature"]), np.asarray(tree["threshold"])
            left, right, leaf, value = (np.asarray(tree[k]) for k in ("left", "right", "leaf", "value"))
            node = np.zeros(X.shape[0], dtype=int)
            active = ~leaf[node].astype(bool)
            while active.any():
                n = node[active]
                go_left = X[rows[active], feature[n]] <= threshold[n]
                node[active] = np.where(go_left, left[n], right[n])
                active = ~leaf[node].astype(bool)
            out += value[node]
        bad = ~np.all(np.isfinite(X), axis=1)
        out[bad] = np.nan
        return out


def fit_gbm(X: np.ndarray, y: np.ndarray) -> GBMModel:
    from sklearn.ensemble import HistGradientBoostingRegressor

    X, y = _check(X, y)
    m = HistGradientBoostingRegressor(**GBM_PARAMS).fit(X, y)
    trees = []
    for (predictor,) in m._predictors:        # one predictor per iteration for a regressor
        nodes = predictor.nodes
        trees.append({"feature": nodes["feature_idx"].astype(int).tolist(),
                      "threshold": nodes["num_threshold"].astype(float).tolist(),
                      "left": nodes["left"].astype(int).tolist(), "right": nodes["right"].astype(int).tolist(),
                      "leaf": nodes["is_leaf"].astype(int).tolist(), "value": nodes["value"].astype(float).tolist()})
    return GBMModel(float(np.ravel(m._baseline_prediction)[0]), trees)


@dataclass(frozen=True)
class MLPModel:
    """``y = y_center + y_scale * (W2 tanh(W1 z + b1) + b2)`` with ``z`` the standardised features."""

    scaling: Scaling
    layers: list[tuple[np.ndarray, np.ndarray]]     # (W [n_in, n_out], b [n_out]) per layer
    y_center: float
    y_scale: float

    def predict(self, X: np.ndarray) -> np.ndarray:
        a = self.scaling.apply(np.atleast_2d(np.asarray(X, dtype=float)))
        for k, (W, b) in enumerate(self.layers):
            a = a @ W + b
            if k < len(self.layers) - 1:
                a = np.tanh(a)
        return self.y_center + self.y_scale * a[:, 0]


def fit_mlp(X: np.ndarray, y: np.ndarray) -> MLPModel:
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPRegressor

    X, y = _check(X, y)
    scaling = Scaling.fit(X)
    yc, ys = float(np.mean(y)), float(np.std(y)) or 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)     # the iteration cap is part of the family
        m = MLPRegressor(**MLP_PARAMS).fit(scaling.apply(X), (y - yc) / ys)
    layers = [(np.asarray(W, dtype=float), np.asarray(b, dtype=float)) for W, b in zip(m.coefs_, m.intercepts_)]
    return MLPModel(scaling, layers, yc, ys)
