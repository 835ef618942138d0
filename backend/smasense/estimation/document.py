"""The model file ``smasense-model/1`` (docs/contracts.md): building a document from a fitted model of any
family, and reading it back into that model. Evaluation is ``evaluator.py``; the exported Python module and C
header are ``codegen.py``'s.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np

from smasense.estimation.learned import GBMModel, MLPModel
from smasense.estimation.play import PlaySpec
from smasense.estimation.poly import PolyModel, Regime, Scaling
from smasense.layout import split_column

FORMAT = "smasense-model/1"
UNITS = {"T": "degC", "R": "ohm", "theta": "deg", "F_ext": "N", "F_sma": "N", "V": "V", "i": "A"}


def target_unit(target: str) -> str:
    """The unit of a column, bare or named for a coil or limb (``T.limb0_fwd``: degC)."""
    return UNITS.get(split_column(target)[0], "")


class Family(StrEnum):
    """The estimator families: the paper's memoryless polynomial, and three that see the past."""

    POLY = "poly"          # the paper's polynomial over the inputs, with its cold/hot regimes
    HISTORY = "history"    # the polynomial over the inputs and play-operator features
    GBM = "gbm"            # gradient-boosted trees on those same features
    MLP = "mlp"            # a small neural network on those same features


FAMILIES: tuple[str, ...] = tuple(f.value for f in Family)


def family_of(doc: dict) -> str:
    return doc.get("family") or "poly"


def feature_names(doc: dict) -> list[str]:
    """What the family's core reads: the inputs, then the play-operator features (if any)."""
    return list(doc.get("features") or doc["inputs"])


def play_spec(doc: dict) -> PlaySpec | None:
    return PlaySpec.from_document(doc["history"]) if doc.get("history") else None


# --- documents <-> models ----------------------------------------------------------------------------
def model_part(model) -> dict:
    """The family-specific part of a document for a fitted model."""
    if isinstance(model, PolyModel):
        return {"degree": model.degree,
                "scaling": {n: {"center": float(c), "scale": float(s)}
                            for n, c, s in zip(model.inputs, model.scaling.center, model.scaling.scale)},
                "regimes": [{"name": r.name, "when": r.when, "exponents": r.exponents.tolist(),
                             "weights": [float(w) for w in r.weights]} for r in model.regimes]}
    if isinstance(model, GBMModel):
        return {"gbm": {"baseline": model.baseline, "trees": model.trees}, "regimes": []}
    if isinstance(model, MLPModel):
        return {"mlp": {"activation": "tanh", "y_center": model.y_center, "y_scale": model.y_scale,
                        "center": model.scaling.center.tolist(), "scale": model.scaling.scale.tolist(),
                        "layers": [{"W": W.tolist(), "b": b.tolist()} for W, b in model.layers]}, "regimes": []}
    raise TypeError(f"not a model: {type(model).__name__}")


def model_from_document(doc: dict):
    """The array model of a document's core (over :func:`feature_names`)."""
    if doc.get("format") != FORMAT:
        raise ValueError(f"not a {FORMAT} document")
    names = feature_names(doc)
    fam = family_of(doc)
    if fam in ("poly", "history"):
        scaling = Scaling(np.array([doc["scaling"].get(n, {"center": 0.0})["center"] for n in names], dtype=float),
                          np.array([doc["scaling"].get(n, {"scale": 1.0})["scale"] for n in names], dtype=float))
        regimes = [
            Regime(r["name"], r["when"], np.array(r["exponents"], dtype=int), np.array(r["weights"], dtype=float))
            for r in doc["regimes"]
        ]
        return PolyModel(names, int(doc.get("degree") or 0), scaling, regimes)
    if fam == "gbm":
        return GBMModel(float(doc["gbm"]["baseline"]), doc["gbm"]["trees"])
    if fam == "mlp":
        m = doc["mlp"]
        return MLPModel(
            Scaling(np.array(m["center"]), np.array(m["scale"])),
            [(np.array(layer["W"], dtype=float), np.array(layer["b"], dtype=float)) for layer in m["layers"]],
            float(m["y_center"]),
            float(m["y_scale"]),
        )
    raise ValueError(f"unknown model family {fam!r}")



def model_document(model, *, id: int | None, kind: str, target: str, classifier: dict | None, training: dict,
                   validation: dict, family: str = "poly", inputs: list[str] | None = None,
                   play: PlaySpec | None = None) -> dict:
    """A document for ``model`` (fitted over ``inputs`` and then ``play``'s features)."""
    if family not in FAMILIES:
        raise ValueError(f"unknown model family {family!r}")
    inputs = list(inputs if inputs is not None else model.inputs)
    features = inputs + (play.names if play else [])
    return {"format": FORMAT, "id": id, "kind": kind, "family": family, "target": target, "inputs": inputs,
            **({"features": features, "history": play.document()} if play else {}),
            "units": {k: target_unit(k) for k in [*inputs, target]},
            **model_part(model), "classifier": classifier, "training": training, "validation": validation}
