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

import math

import numpy as np

from .document import FORMAT, family_of, feature_names, history_spec, model_from_document
from .history import PlayState, play_features

# --- scalar cores: plain floats, for the loop -----------------------------------------------------------
def _poly_core(doc: dict, names: list[str]):
    center = [doc["scaling"].get(n, {"center": 0.0})["center"] for n in names]
    scale = [doc["scaling"].get(n, {"scale": 1.0})["scale"] for n in names]
    regimes = []
    for r in doc["regimes"]:
        bounds = [(names.index(k), b.get("lt"), b.get("gt")) for k, b in (r["when"] or {}).items()]
        terms = [(w, [(i, k) for i, k in enumerate(e) if k]) for e, w in zip(r["exponents"], r["weights"])]
        regimes.append((bounds, terms))

    def core(x: list[float]) -> float | None:
        z = [(v - c) / s for v, c, s in zip(x, center, scale)]
        for bounds, terms in regimes:
            if all((lt is None or x[i] < lt) and (gt is None or x[i] > gt) for i, lt, gt in bounds):
                total = 0.0
                for w, factors in terms:
                    for i, k in factors:
                        w *= z[i] ** k
                    total += w
                return total
        return None
    return core


def _gbm_core(doc: dict):
    g = doc["gbm"]
    baseline = float(g["baseline"])
    trees = [(t["feature"], t["threshold"], t["left"], t["right"], t["leaf"], t["value"]) for t in g["trees"]]

    def core(x: list[float]) -> float:
        total = baseline
        for feature, threshold, left, right, leaf, value in trees:
            n = 0
            while not leaf[n]:
                n = left[n] if x[feature[n]] <= threshold[n] else right[n]
            total += value[n]
        return total
    return core


def _mlp_core(doc: dict):
    m = doc["mlp"]
    center, scale = m["center"], m["scale"]
    layers = [(layer["W"], layer["b"]) for layer in m["layers"]]
    yc, ys = float(m["y_center"]), float(m["y_scale"])
    tanh = math.tanh

    def core(x: list[float]) -> float:
        a = [(v - c) / s for v, c, s in zip(x, center, scale)]
        last = len(layers) - 1
        for k, (W, b) in enumerate(layers):
            out = list(b)
            for i, ai in enumerate(a):
                row = W[i]
                for j in range(len(out)):
                    out[j] += ai * row[j]
            a = out if k == last else [tanh(v) for v in out]
        return yc + ys * a[0]
    return core


def _core(doc: dict):
    fam = family_of(doc)
    if fam in ("poly", "history"):
        return _poly_core(doc, feature_names(doc))
    if fam == "gbm":
        return _gbm_core(doc)
    if fam == "mlp":
        return _mlp_core(doc)
    raise ValueError(f"unknown model family {fam!r}")


def _finite(v) -> bool:
    return v is not None and v == v and v not in (math.inf, -math.inf)


class Evaluator:
    """A document evaluated tick by tick (the live loop's estimator); see the module's contract."""

    def __init__(self, doc: dict) -> None:
        if doc.get("format") != FORMAT:
            raise ValueError(f"not a {FORMAT} document")
        self.doc = doc
        self.inputs = list(doc["inputs"])
        self.family = family_of(doc)
        self.spec = history_spec(doc)
        self._core = _core(doc)
        self.reset()

    def reset(self) -> None:
        """Forget the history: the next tick starts a run."""
        self._play = PlayState(self.spec.radii) if self.spec else None

    def __call__(self, values: dict) -> float | None:
        h: list[float] = []
        if self._play is not None:
            h = self._play.update(values.get(self.spec.driver))
            if h is None:
                return None
        x = []
        for name in self.inputs:
            v = values.get(name)
            if not _finite(v):
                return None
            x.append(float(v))
        return self._core(x + h)

    def series(self, columns: dict[str, np.ndarray]) -> np.ndarray:
        """One run's column arrays (time order) in, predictions out (NaN where missing)."""
        n = len(next(iter(columns.values())))
        X = np.column_stack([np.asarray(columns[c], dtype=float) for c in self.inputs]) if self.inputs else np.empty((n, 0))
        if self.spec is not None:
            X = np.column_stack([X, play_features(columns[self.spec.driver], self.spec.radii)])
        out = np.full(n, np.nan)
        ok = np.all(np.isfinite(X), axis=1)
        if ok.any():
            out[ok] = model_from_document(self.doc).predict(X[ok])
        return out
