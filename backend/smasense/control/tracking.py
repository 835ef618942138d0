"""Where a run's controller reads its angle, and how well it tracked (docs/contracts.md, "Proprioception").

``theta_source`` picks the column a babbling PI feeds back: ``camera`` (``theta``), ``bend`` (the bend
sensor) or ``estimate`` (``theta_hat``, the active pose model's output from T and R alone). Whatever the
source, the camera keeps recording ``theta`` as ground truth, and :class:`Tracking` measures, tick by
tick, the error against that truth: the figure that says whether proprioception can replace the camera.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Literal

ThetaSource = Literal["camera", "bend", "estimate"]
ANGLE_COLUMN: dict[str, str] = {"camera": "theta", "bend": "bend", "estimate": "theta_hat"}
SETTLED_FRACTION = 0.5     # the error is judged over the second half of each hold (after the step response)


@dataclass
class _Acc:
    n: int = 0
    total: float = 0.0

    def add(self, x: float) -> None:
        self.n += 1
        self.total += x

    @property
    def mean(self) -> float | None:
        return self.total / self.n if self.n else None


@dataclass
class Tracking:
    """Running tracking statistics of one limb (means of absolute errors, deg).

    ``truth``: |setpoint - camera theta| over the settled half of each hold; ``source``: the same
    against the angle the controller used; ``estimate_error``: |source - theta| on every tick where both
    exist; ``drift``: the mean signed error of the source in the run's first and last ``window_s``.
    """

    source: ThetaSource
    hold_s: float
    window_s: float = 300.0
    truth: _Acc = field(default_factory=_Acc)
    fed: _Acc = field(default_factory=_Acc)
    estimate_error: _Acc = field(default_factory=_Acc)
    first: _Acc = field(default_factory=_Acc)
    last: deque = field(default_factory=deque)     # (t, signed error) of the trailing window
    last_sum: float = 0.0
    t_end: float = 0.0

    def observe(self, t_s: float, setpoint: float | None, theta: float | None, fed: float | None) -> None:
        self.t_end = t_s
        settled = (t_s % self.hold_s) >= SETTLED_FRACTION * self.hold_s
        if setpoint is not None and settled:
            if theta is not None:
                self.truth.add(abs(setpoint - theta))
            if fed is not None:
                self.fed.add(abs(setpoint - fed))
        if self.source != "camera" and theta is not None and fed is not None and math.isfinite(fed):
            e = fed - theta
            self.estimate_error.add(abs(e))
            if t_s < self.window_s:
                self.first.add(e)
            self.last.append((t_s, e))
            self.last_sum += e
            while self.last[0][0] < t_s - self.window_s:
                self.last_sum -= self.last.popleft()[1]

    def summary(self) -> dict:
        out: dict[str, object] = {"theta_source": self.source, "angle_column": ANGLE_COLUMN[self.source],
               "tracking_error_deg": self.truth.mean, "tracking_error_source_deg": self.fed.mean,
               "settled_fraction": SETTLED_FRACTION, "n_settled": self.truth.n}
        if self.source != "camera":
            last = self.last_sum / len(self.last) if self.last else None
            first = self.first.mean
            out.update({"source_error_deg": self.estimate_error.mean,
                        "drift": {"window_s": self.window_s, "first_mean_error_deg": first, "last_mean_error_deg": last,
                                  "change_deg": None if first is None or last is None or self.t_end < 2 * self.window_s
                                  else last - first}})
        return out
