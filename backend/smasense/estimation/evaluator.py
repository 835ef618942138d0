"""The one evaluator of a ``smasense-model/1`` document, for every family.

The contract, met by this module, the exported Python module and the C header alike (tested
together in tests/unit/test_families.py on the same inputs):

- **missing input** (None, NaN or an infinity in any input the model reads): the output is missing
  (``None`` here and in Python, ``NAN`` in C) and nothing else happens, except that
- **history**: the play operators' state is updated on every tick whose driver value is finite,
  whether or not the other inputs are there (training computed the features the same way, on
  the whole run); a tick without the driver leaves the state as it was.
- **warm-up**: none. The first finite driver value starts the state at ``h = 0``; from then on the
  output is defined. A fresh :class:`Evaluator` (or ``reset()``) is a fresh run.
- **outside every regime** (a polynomial whose regimes do not cover the inputs): missing, as above.
- array paths (:meth:`Evaluator.series`) give NaN where the scalar path gives None.

Families: ``poly`` (the paper's polynomial, the default; documents without ``family`` are poly),
``history`` (the polynomial over the inputs and play-operator features), ``gbm`` and ``mlp`` (on
the same features as ``history``).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from smasense.estimation.cores import estimate, gbm_core, mlp_core, poly_core
from smasense.estimation.document import (
    FORMAT,
    family_of,
    feature_names,
    model_from_document,
    play_spec,
)
from smasense.estimation.play import play_features

CORES: dict[str, Callable[..., float]] = {"poly": poly_core, "history": poly_core, "gbm": gbm_core, "mlp": mlp_core}


def tables(doc: dict) -> tuple:
    """The document's numbers in the form its family's core takes (``cores.py``), prepared once."""
    fam, names = family_of(doc), feature_names(doc)
    if fam in ("poly", "history"):
        center = [doc["scaling"].get(n, {"center": 0.0})["center"] for n in names]
        scale = [doc["scaling"].get(n, {"scale": 1.0})["scale"] for n in names]
        regimes = [([(names.index(k), b.get("lt"), b.get("gt")) for k, b in (r["when"] or {}).items()],
                    [(w, [(i, k) for i, k in enumerate(e) if k]) for e, w in zip(r["exponents"], r["weights"])])
                   for r in doc["regimes"]]
        return center, scale, regimes
    if fam == "gbm":
        g = doc["gbm"]
        return float(g["baseline"]), [(t["feature"], t["threshold"], t["left"], t["right"], t["leaf"], t["value"])
                                      for t in g["trees"]]
    if fam == "mlp":
        m = doc["mlp"]
        return (m["center"], m["scale"], [(layer["W"], layer["b"]) for layer in m["layers"]],
                float(m["y_center"]), float(m["y_scale"]))
    raise ValueError(f"unknown model family {fam!r}")


def play_tables(doc: dict) -> tuple | None:
    spec = play_spec(doc)
    return (spec.driver, [float(r) for r in spec.radii]) if spec else None


class Evaluator:
    """A document evaluated tick by tick (the live loop's estimator); see the module's contract."""

    def __init__(self, doc: dict) -> None:
        if doc.get("format") != FORMAT:
            raise ValueError(f"not a {FORMAT} document")
        self.doc = doc
        self.inputs = list(doc["inputs"])
        self.family = family_of(doc)
        self.spec = play_spec(doc)
        self._play = play_tables(doc)
        core, args = CORES[self.family], tables(doc)
        self._core: Callable[[np.ndarray], float] = lambda x: core(x, *args)
        self.reset()

    def reset(self) -> None:
        """Forget the play operators' state: the next tick starts a run."""
        self._state: list[float] = []

    def __call__(self, values: dict) -> float | None:
        return estimate(values, self.inputs, self._play, self._state, self._core)

    def series(self, columns: dict[str, np.ndarray]) -> np.ndarray:
        """One run's column arrays (time order) in, predictions out (NaN where missing)."""
        n = len(next(iter(columns.values())))
        X = (
            np.column_stack([np.asarray(columns[c], dtype=float) for c in self.inputs])
            if self.inputs
            else np.empty((n, 0))
        )
        if self.spec is not None:
            X = np.column_stack([X, play_features(columns[self.spec.driver], self.spec.radii)])
        out = np.full(n, np.nan)
        ok = np.all(np.isfinite(X), axis=1)
        if ok.any():
            out[ok] = model_from_document(self.doc).predict(X[ok])
        return out
