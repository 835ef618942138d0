"""The live estimator: fills F_sma_hat, F_hat and contact on every tick from the active models."""

from __future__ import annotations

from smasense.columns import Sample
from smasense.errors import ParamError
from smasense.estimation.evaluator import Evaluator
from smasense.estimation.threshold import ContactClassifier
from smasense.layout import split_column


def check_live(doc: dict, columns: tuple[str, ...]) -> None:
    """Refuse a model the live loop could not feed: one that reads columns this rig's layout does not have."""
    missing = [c for c in doc["inputs"] if c not in columns]
    if missing:
        raise ParamError("model", f"model {doc.get('id')} reads {missing}, which this rig does not record "
                         f"(its columns: {[c for c in columns if split_column(c)[0] in ('T', 'R', 'theta')]})")


class LiveEstimator:
    """Holds the active no-contact and contact-force models; cheap to call from the loop thread."""

    def __init__(self, no_contact: dict | None = None, contact_force: dict | None = None) -> None:
        self.no_contact = no_contact
        self.contact_force = contact_force
        self._g = Evaluator(no_contact) if no_contact else None
        self._f = Evaluator(contact_force) if contact_force else None
        cls = (contact_force or {}).get("classifier") or {}
        thresholds = cls.get("thresholds_N") or []
        self._classifier = None
        if thresholds:
            release = cls.get("release") or {}
            high = thresholds[1] if len(thresholds) > 1 else float("inf")
            self._classifier = ContactClassifier((thresholds[0], high), hysteresis=release.get("hysteresis", 1.0),
                                                 release_fraction=release.get("release_fraction"))

    @classmethod
    def from_active(cls, active: dict[str, dict]) -> "LiveEstimator":
        return cls(active.get("no_contact"), active.get("contact_force"))

    def describe(self) -> dict | None:
        if not (self.no_contact or self.contact_force):
            return None
        return {"no_contact_model_id": (self.no_contact or {}).get("id"),
                "contact_force_model_id": (self.contact_force or {}).get("id"),
                "families": {k: (d.get("family") or "poly") for k, d in (("no_contact", self.no_contact),
                                                                         ("contact_force", self.contact_force)) if d},
                "thresholds_N": ((self.contact_force or {}).get("classifier") or {}).get("thresholds_N")}

    def apply(self, sample: Sample) -> None:
        if self._g is not None:
            sample["F_sma_hat"] = self._g(sample)
        if self._f is not None:
            f_hat = self._f(sample)
            sample["F_hat"] = f_hat
            if self._classifier is not None:
                sample["contact"] = self._classifier.update(f_hat)
