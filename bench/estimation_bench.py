"""Estimator cost (issue 5): fit + 3-fold CV on 24,000 samples and the full T_max sweep, against
scikit-learn doing the same work in the same process; and the live prediction cost per tick.

    python bench/estimation_bench.py
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import best_of  # noqa: E402
from smasense.estimation.document import model_document  # noqa: E402
from smasense.estimation.evaluator import Evaluator  # noqa: E402
from smasense.estimation.live_estimator import LiveEstimator  # noqa: E402
from smasense.estimation.poly import fit_poly  # noqa: E402
from smasense.estimation.validation import cross_validate  # noqa: E402


def data(n=24_000, seed=0):
    rng = np.random.default_rng(seed)
    T = rng.uniform(25, 160, n)
    R = 1.65 + 0.2 * rng.random(n)
    theta = rng.uniform(0, 45, n)
    F = np.maximum(0, 0.002 * (T - 90)) * (theta < 25) + rng.normal(0, 0.005, n)
    return np.column_stack([T, R, theta]), F


def main() -> int:
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    from sklearn.linear_model import LinearRegression
    from sklearn.model_selection import KFold, cross_val_predict
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import PolynomialFeatures, StandardScaler

    X, y = data()
    inputs = ["T", "R", "theta"]
    def ours_fit_cv():
        return fit_poly(X, y, inputs, 3), cross_validate(X, y, lambda a, b: fit_poly(a, b, inputs, 3), folds=3)

    def pipe():
        return make_pipeline(StandardScaler(), PolynomialFeatures(3), LinearRegression())

    def sk_fit_cv():
        return (pipe().fit(X, y), cross_val_predict(pipe(), X, y, cv=KFold(3)))
    t_ours, t_sk = best_of(ours_fit_cv), best_of(sk_fit_cv)

    levels = np.arange(60, 131, 5)

    def ours_sweep():
        for T_max in levels:
            m = X[:, 0] <= T_max
            for cols, names in (([0, 2], ["T", "theta"]), ([1, 2], ["R", "theta"])):
                cross_validate(X[m][:, cols], y[m], lambda a, b, names=names: fit_poly(a, b, names, 3), folds=3)

    def sk_sweep():
        for T_max in levels:
            m = X[:, 0] <= T_max
            for cols in ([0, 2], [1, 2]):
                cross_val_predict(pipe(), X[m][:, cols], y[m], cv=KFold(3))

    s_ours, s_sk = best_of(ours_sweep, 3), best_of(sk_sweep, 3)

    model = fit_poly(X, y, inputs, 3)
    doc = model_document(model, id=1, kind="contact_force", target="F_ext",
                         classifier={"thresholds_N": [0.04, 0.1], "levels": ["none", "contact", "high"]},
                         training={}, validation={})
    live = LiveEstimator(None, doc)
    fast = Evaluator(doc)
    sample = {"T": 110.0, "R": 1.7, "theta": 20.0, "F_hat": None, "contact": None}
    n = 20_000
    t = time.perf_counter()
    for _ in range(n):
        live.apply(sample)
    per_tick = (time.perf_counter() - t) / n
    t = time.perf_counter()
    for _ in range(n):
        fast(sample)
    per_pred = (time.perf_counter() - t) / n
    out = {
        "fit_plus_3fold_cv_24000x3_deg3": {"smasense_s": round(t_ours, 4), "sklearn_s": round(t_sk, 4),
                                          "ratio_smasense_over_sklearn": round(t_ours / t_sk, 2)},
        "tmax_sweep_15_levels_2_models_3fold": {"smasense_s": round(s_ours, 4), "sklearn_s": round(s_sk, 4),
                                                "ratio_smasense_over_sklearn": round(s_ours / s_sk, 2)},
        "live_prediction": {"per_tick_us_predict_and_classify": round(per_tick * 1e6, 1),
                            "per_prediction_us": round(per_pred * 1e6, 1), "terms": len(model.regimes[0].weights)},
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
