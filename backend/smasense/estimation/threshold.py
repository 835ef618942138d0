"""Threshold calibration of the binary contact detector, and the live three-level classifier.

``C = 1 if F_hat > F_thresh else 0`` against ground truth ``F_ext > contact_floor_N``; sweeps report
precision, recall and F1 per threshold (paper section VI.A).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def confusion(truth: np.ndarray, predicted: np.ndarray) -> tuple[int, int, int, int]:
    truth, predicted = np.asarray(truth, bool), np.asarray(predicted, bool)
    tp = int(np.sum(truth & predicted))
    fp = int(np.sum(~truth & predicted))
    fn = int(np.sum(truth & ~predicted))
    tn = int(np.sum(~truth & ~predicted))
    return tp, fp, fn, tn


def scores(tp: int, fp: int, fn: int) -> tuple[float, float, float]:
    """Precision, recall, F1; 0 where undefined (no positive predictions or no positives)."""
    pre = tp / (tp + fp) if tp + fp else 0.0
    rec = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * pre * rec / (pre + rec) if pre + rec else 0.0
    return pre, rec, f1


def sweep(F_hat: np.ndarray, F_ext: np.ndarray, contact_floor_N: float, thresholds: np.ndarray) -> dict:
    truth = np.asarray(F_ext) > contact_floor_N
    rows: dict[str, list[float]] = {
        "threshold_N": [],
        "precision": [],
        "recall": [],
        "f1": [],
        "tp": [],
        "fp": [],
        "fn": [],
    }
    for thr in thresholds:
        tp, fp, fn, _ = confusion(truth, np.asarray(F_hat) > thr)
        pre, rec, f1 = scores(tp, fp, fn)
        for k, v in zip(rows, (float(thr), pre, rec, f1, tp, fp, fn)):
            rows[k].append(v)
    return rows


def default_thresholds(F_hat: np.ndarray, n: int = 200) -> np.ndarray:
    hi = float(np.nanpercentile(F_hat, 99.5)) if len(F_hat) else 1.0
    return np.linspace(0.0, max(hi, 0.05), n)


def best(curve: dict, objective: str, min_recall: float = 0.05) -> dict:
    """The threshold maximising ``objective`` ("f1" or "precision"); precision needs some recall."""
    vals = np.array(curve[objective])
    if objective == "precision":
        vals = np.where(np.array(curve["recall"]) >= min_recall, vals, -1.0)
    k = int(np.argmax(vals))
    return {key: curve[key][k] for key in ("threshold_N", "precision", "recall", "f1")}


@dataclass
class ContactClassifier:
    """Three levels (none, contact, high) from F_hat, with optional release aids.

    ``hysteresis``: leave a level only below ``hysteresis`` x its threshold (against chatter).
    ``release_fraction``: leave contact as soon as a falling F_hat is below ``1 - release_fraction``
    of the episode's peak: a release shows as a sustained fall of the estimate long before a lagging
    estimate crosses the threshold. After such a release the detector re-arms when F_hat goes back
    below the threshold, or rises again by a fifth of that peak.
    """

    thresholds_N: tuple[float, float]
    hysteresis: float = 1.0
    release_fraction: float | None = None
    level: int = 0

    def __post_init__(self) -> None:
        self._peak = 0.0
        self._last: float | None = None
        self._released_at: float | None = None

    def reset(self) -> None:
        self.level, self._peak, self._last, self._released_at = 0, 0.0, None, None

    def update(self, F_hat: float | None) -> int | None:
        if F_hat is None:
            return None
        c, h = self.thresholds_N
        last, self._last = self._last, F_hat
        if self._released_at is not None:
            if F_hat <= c or F_hat > self._released_at + 0.2 * self._peak:
                self._released_at, self._peak = None, 0.0
            else:
                self.level = 0
                return 0
        target = 2 if F_hat > h else 1 if F_hat > c else 0
        if target < self.level:
            keep = self.thresholds_N[self.level - 1] * self.hysteresis
            if F_hat > keep:
                target = self.level
        if target > 0:
            self._peak = max(self._peak, F_hat)
            falling = last is not None and F_hat < last
            if (self.release_fraction is not None and falling and self.level > 0
                    and F_hat < (1.0 - self.release_fraction) * self._peak):
                self._released_at = F_hat
                target = 0
        else:
            self._peak = 0.0
        self.level = target
        return target

    def classify_series(self, F_hat: np.ndarray) -> np.ndarray:
        self.reset()
        return np.array([self.update(float(f)) for f in F_hat])


def classifier_of(doc: dict | None) -> ContactClassifier | None:
    """A contact_force document's calibrated classifier with its release options; None before calibration."""
    cls = (doc or {}).get("classifier") or {}
    thresholds = cls.get("thresholds_N") or []
    if not thresholds:
        return None
    release = cls.get("release") or {}
    high = thresholds[1] if len(thresholds) > 1 else float("inf")
    return ContactClassifier((thresholds[0], high), hysteresis=release.get("hysteresis", 1.0),
                             release_fraction=release.get("release_fraction"))


def release_delays_s(truth_contact: np.ndarray, predicted: np.ndarray, t: np.ndarray) -> list[float]:
    """For each end of a true contact episode, seconds until the detector shows no contact."""
    truth_contact = np.asarray(truth_contact, bool)
    predicted = np.asarray(predicted) > 0
    ends = np.flatnonzero(truth_contact[:-1] & ~truth_contact[1:]) + 1
    out = []
    for k in ends:
        after = np.flatnonzero(~predicted[k:])
        if after.size:
            out.append(float(t[k + after[0]] - t[k]))
    return out
