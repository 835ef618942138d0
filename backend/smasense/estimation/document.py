"""Read a ``smasense-model/1`` document back into a PolyModel (for the live loop and for tests)."""

from __future__ import annotations

import numpy as np

from .export import FORMAT
from .poly import PolyModel, Regime, Scaling


def model_from_document(doc: dict) -> PolyModel:
    if doc.get("format") != FORMAT:
        raise ValueError(f"not a {FORMAT} document")
    inputs = list(doc["inputs"])
    scaling = Scaling(np.array([doc["scaling"].get(n, {"center": 0.0})["center"] for n in inputs], dtype=float),
                      np.array([doc["scaling"].get(n, {"scale": 1.0})["scale"] for n in inputs], dtype=float))
    regimes = [Regime(r["name"], r["when"], np.array(r["exponents"], dtype=int), np.array(r["weights"], dtype=float))
               for r in doc["regimes"]]
    return PolyModel(inputs, int(doc.get("degree") or 0), scaling, regimes)


class FastPredictor:
    """Scalar evaluation of a model document for the control loop: plain floats, no numpy per tick."""

    def __init__(self, doc: dict) -> None:
        self.inputs = list(doc["inputs"])
        self.center = [doc["scaling"].get(n, {"center": 0.0})["center"] for n in self.inputs]
        self.scale = [doc["scaling"].get(n, {"scale": 1.0})["scale"] for n in self.inputs]
        self.regimes = []
        for r in doc["regimes"]:
            bounds = [(self.inputs.index(k), b.get("lt"), b.get("gt")) for k, b in (r["when"] or {}).items()]
            terms = [(w, [(i, k) for i, k in enumerate(e) if k]) for e, w in zip(r["exponents"], r["weights"])]
            self.regimes.append((bounds, terms))

    def __call__(self, values: dict) -> float | None:
        x = []
        for name in self.inputs:
            v = values.get(name)
            if v is None:
                return None
            x.append(v)
        z = [(v - c) / s for v, c, s in zip(x, self.center, self.scale)]
        for bounds, terms in self.regimes:
            if all((lt is None or x[i] < lt) and (gt is None or x[i] > gt) for i, lt, gt in bounds):
                total = 0.0
                for w, factors in terms:
                    for i, k in factors:
                        w *= z[i] ** k
                    total += w
                return total
        return None
