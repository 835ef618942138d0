"""The live estimator: fills theta_hat, F_sma_hat, F_hat and contact on every tick from the active models.

The pose model runs first, so a contact model may read ``theta_hat`` (contact with no camera in the loop).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from smasense.columns import Sample
from smasense.errors import ParamError
from smasense.estimation.evaluator import Evaluator
from smasense.estimation.threshold import classifier_of
from smasense.layout import split_column

if TYPE_CHECKING:
    import numpy as np


def check_live(doc: dict, columns: tuple[str, ...]) -> None:
    """Refuse a model the live loop could not feed: one that reads columns this rig's layout does not have."""
    missing = [c for c in doc["inputs"] if c not in columns]
    if missing:
        raise ParamError("model", f"model {doc.get('id')} reads {missing}, which this rig does not record "
                         f"(its columns: {[c for c in columns if split_column(c)[0] in ('T', 'R', 'theta')]})")


# how far past the range of its training rows an input may be before the contact model's estimate is not
# given: a tenth of the range on each side (the thermocouple's resting reading a little below the coolest
# training row is no extrapolation; the angle of free motion past every plate of the campaign is)
RANGE_MARGIN = 0.1
# inputs that contact itself moves: a push bends the limb past every angle of the free runs, which is what the
# model is there to see, so an angle outside its range is named but the estimate is given; the thermal inputs
# (T, R), which contact does not move, outside theirs withhold it
CONTACT_MOVES = ("theta", "theta_hat", "bend")


def trained_ranges(doc: dict | None) -> list[tuple[str, float, float]]:
    """(input, lo, hi) for each measured input of a model whose document records its training range (older
    documents do not: nothing is checked)."""
    ranges = ((doc or {}).get("training") or {}).get("input_range") or {}
    out = []
    for name, (lo, hi) in ranges.items():
        m = RANGE_MARGIN * (hi - lo)
        out.append((name, lo - m, hi + m))
    return out


def withheld_rows(doc: dict, values: dict) -> "np.ndarray":
    """The rows a contact model gives no estimate for, live and offline alike: a thermal input (not an angle,
    :data:`CONTACT_MOVES`) outside its training range. ``values``: each input's column as an array."""
    import numpy as np

    n = len(next(iter(values.values()))) if values else 0
    mask = np.zeros(n, dtype=bool)
    if doc.get("kind") != "contact_force":
        return mask
    for name, lo, hi in trained_ranges(doc):
        v = values.get(name)
        if v is not None and split_column(name)[0] not in CONTACT_MOVES:
            v = np.asarray(v, dtype=float)
            mask |= np.isfinite(v) & ((v < lo) | (v > hi))
    return mask


class LiveEstimator:
    """Holds the active no-contact and contact-force models; cheap to call from the loop thread.

    While the contact model's inputs are outside what it was trained on (:func:`trained_ranges`),
    :attr:`outside` names them and :attr:`outside_ticks` counts the ticks (``GET /api/rig`` -> ``estimator``);
    where a thermal input is among them (not an angle, :data:`CONTACT_MOVES`) it does not guess: ``F_hat``
    and ``contact`` are None (unknown)."""

    def __init__(self, no_contact: dict | None = None, contact_force: dict | None = None,
                 pose: dict | None = None) -> None:
        self.no_contact = no_contact
        self.contact_force = contact_force
        self.pose = pose
        self._g = Evaluator(no_contact) if no_contact else None
        self._f = Evaluator(contact_force) if contact_force else None
        self._p = Evaluator(pose) if pose else None
        self._classifier = classifier_of(contact_force)
        self._ranges = trained_ranges(contact_force)
        self.outside: list[str] = []          # the contact model's inputs outside its training range, last tick
        self.outside_ticks = 0

    @classmethod
    def from_active(cls, active: dict[str, dict]) -> "LiveEstimator":
        return cls(active.get("no_contact"), active.get("contact_force"), active.get("pose"))

    def describe(self) -> dict | None:
        if not (self.no_contact or self.contact_force or self.pose):
            return None
        return {"no_contact_model_id": (self.no_contact or {}).get("id"),
                "contact_force_model_id": (self.contact_force or {}).get("id"),
                "pose_model_id": (self.pose or {}).get("id"),
                "families": {k: (d.get("family") or "poly") for k, d in (("no_contact", self.no_contact),
                                                                         ("contact_force", self.contact_force),
                                                                         ("pose", self.pose)) if d},
                "thresholds_N": ((self.contact_force or {}).get("classifier") or {}).get("thresholds_N"),
                "outside_training": list(self.outside), "outside_ticks": self.outside_ticks}

    def estimate(self, sample: Sample, theta_hat: str = "theta_hat") -> Sample:
        """The estimated columns for a tick's sample, by their bare names (``theta_hat``, ``F_sma_hat``,
        ``F_hat``, ``contact``). The pose estimate is written into ``sample`` (as ``theta_hat``, the
        limb's column on a rig with several) before the contact model reads it."""
        out: Sample = {}
        if self._p is not None:
            out["theta_hat"] = sample[theta_hat] = self._p(sample)
        if self._g is not None:
            out["F_sma_hat"] = self._g(sample)
        if self._f is not None:
            outside = [name for name, lo, hi in self._ranges
                       if (v := sample.get(name)) is not None and not lo <= v <= hi]
            self.outside = outside
            if outside:
                self.outside_ticks += 1
            F_hat = self._f(sample)            # evaluated on every tick: a history family's state moves on
            if any(split_column(name)[0] not in CONTACT_MOVES for name in outside):
                # a thermal state the model was never trained in: no guess, and the status says why
                out["F_hat"] = None
                if self._classifier is not None:
                    out["contact"] = None
            else:
                out["F_hat"] = F_hat
                if self._classifier is not None:
                    out["contact"] = self._classifier.update(F_hat)
        return out

    def apply(self, sample: Sample) -> None:
        sample.update(self.estimate(sample))

    def estimates(self, kind: str, limb: str | None = None) -> bool:
        """Whether an active model of ``kind`` fills its column (the one-coil rig has one limb)."""
        return {"no_contact": self._g, "contact_force": self._f, "pose": self._p}[kind] is not None


class LimbEstimators:
    """The live estimator of a rig of any layout: each limb's active models (a :class:`LiveEstimator` per
    limb) fill that limb's ``theta_hat``, ``F_hat`` and ``contact`` and the ``F_sma_hat`` of the limb's
    ``+1`` actuator. A model's limb is its target's (``F_ext.limb0``; bare on a rig of one limb); its inputs
    are read by name from the tick's sample (``T.limb0_fwd``, ``R.limb0_rev``; ``T``, ``R`` on one coil)."""

    def __init__(self, docs: list[dict], layout) -> None:
        self.layout = layout
        self.by_limb: dict[str, LiveEstimator] = {}
        self._cols: dict[str, dict[str, str]] = {}
        limbs = {limb.name: limb for limb in layout.limbs}
        for name in limbs:
            owner = split_column(layout.column("F_ext", name))[1]      # None: a layout with one limb (bare names)
            chosen = {d["kind"]: d for d in docs if split_column(d["target"])[1] == owner}
            if not chosen:
                continue
            self.by_limb[name] = LiveEstimator(
                chosen.get("no_contact"), chosen.get("contact_force"), chosen.get("pose")
            )
            plus = next((a.name for a in layout.actuators if a.limb == name and a.side == 1), limbs[name].actuators[0])
            self._cols[name] = {
                "F_hat": layout.column("F_hat", name),
                "contact": layout.column("contact", name),
                "F_sma_hat": layout.column("F_sma_hat", plus),
                "theta_hat": layout.column("theta_hat", name),
            }

    def describe(self) -> dict | None:
        if not self.by_limb:
            return None
        return {"limbs": {name: est.describe() for name, est in self.by_limb.items()}}

    def estimates(self, kind: str, limb: str | None = None) -> bool:
        """Whether an active model of ``kind`` fills its column on ``limb`` (None: the rig's only limb)."""
        if limb is None and len(self.layout.limbs) == 1:
            limb = self.layout.limbs[0].name
        est = self.by_limb.get(limb) if limb is not None else None
        return est is not None and est.estimates(kind)

    def apply(self, sample: Sample) -> None:
        for name, est in self.by_limb.items():
            cols = self._cols[name]
            for base, v in est.estimate(sample, cols["theta_hat"]).items():
                sample[cols[base]] = v


def live_estimator(storage, layout) -> LimbEstimators:
    """The live estimator a rig's loop runs: the active models of each of its limbs."""
    return LimbEstimators(storage.active_model_documents(), layout)
