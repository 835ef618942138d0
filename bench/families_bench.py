"""Estimator families (issue 13): fit + 3-fold CV time per family on 24,000 samples beside
scikit-learn's own pipeline for the same model, and the live cost per tick per family.

    taskset -c 1 .venv/bin/python bench/families_bench.py

Data: 24,000 samples (20 minutes at 20 Hz) of a hysteretic set in the rig's units: T ramps between
random targets, R and a force-like target follow T and a play operator of T (tests/unit/test_families.py).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.common import best_of  # noqa: E402
from smasense.estimation.document import model_document  # noqa: E402
from smasense.estimation.evaluator import Evaluator  # noqa: E402
from smasense.estimation.learned import GBM_PARAMS, MLP_PARAMS, fit_gbm, fit_mlp  # noqa: E402
from smasense.estimation.play import PlaySpec, play_features  # noqa: E402
from smasense.estimation.poly import fit_poly  # noqa: E402
from smasense.estimation.validation import cross_validate  # noqa: E402
from tests.unit.test_families import hysteretic_set  # noqa: E402

SPEC = PlaySpec("T", (2.5, 7.5))


def main() -> int:
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    import warnings

    from sklearn.ensemble import HistGradientBoostingRegressor
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.linear_model import LinearRegression
    from sklearn.model_selection import KFold, cross_val_predict
    from sklearn.neural_network import MLPRegressor
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import PolynomialFeatures, StandardScaler

    warnings.simplefilter("ignore", ConvergenceWarning)
    T, R, y, _ = hysteretic_set(24_000, seed=1)
    theta = 20 + 10 * np.sin(np.arange(len(T)) * 0.05 / 7.0) + np.random.default_rng(2).normal(0, 0.3, len(T))
    base = np.column_stack([T, R, theta])
    H = play_features(T, SPEC.radii)
    X = np.column_stack([base, H])
    names = ["T", "R", "theta", *SPEC.names]
    fits = {
        "poly": (base, lambda a, b: fit_poly(a, b, names[:3], 3),
                 lambda: make_pipeline(StandardScaler(), PolynomialFeatures(3), LinearRegression())),
        "history": (X, lambda a, b: fit_poly(a, b, names, 3, linear_in=SPEC.names),
                    lambda: make_pipeline(StandardScaler(), PolynomialFeatures(3), LinearRegression())),
        "gbm": (X, fit_gbm, lambda: HistGradientBoostingRegressor(**GBM_PARAMS)),
        "mlp": (X, fit_mlp, lambda: make_pipeline(StandardScaler(), MLPRegressor(**MLP_PARAMS))),
    }
    print(
        "| family | fit + 3-fold CV, smasense (s) | scikit-learn's own pipeline (s) | CV MAE | live cost per tick (µs) |"  # noqa: E501
    )
    print("|---|---|---|---|---|")
    for family, (data, fit, pipe) in fits.items():
        repeat = 3 if family in ("poly", "history") else 1
        ours = best_of(lambda fit=fit, data=data: (fit(data, y), cross_validate(data, y, fit, folds=3)), repeat)
        theirs = best_of(
            lambda pipe=pipe, data=data: (pipe().fit(data, y), cross_val_predict(pipe(), data, y, cv=KFold(3))), repeat
        )
        mae = cross_validate(data, y, fit, folds=3).mae_N
        model = fit(data, y)
        doc = model_document(model, id=1, kind="contact_force", target="F_ext", classifier=None, training={},
                             validation={}, family=family, inputs=["T", "R", "theta"],
                             play=None if family == "poly" else SPEC)
        ev = Evaluator(doc)
        rows = [{"T": a, "R": b, "theta": c} for a, b, c in base[:5000].tolist()]
        for row in rows[:200]:
            ev(row)
        t = time.perf_counter()
        for row in rows:
            ev(row)
        per_tick = (time.perf_counter() - t) / len(rows) * 1e6
        note = " (PolynomialFeatures: all monomials, no multilinear cap)" if family == "history" else ""
        print(f"| {family} | {ours:.3f} | {theirs:.3f}{note} | {mae:.4f} | {per_tick:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
