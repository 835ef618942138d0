"""Causal hysteresis features: play operators driven by a measured signal (the ``history`` family).

SMA is hysteretic: at one temperature the wire is more or less transformed depending on whether it
got there heating or cooling. A memoryless polynomial of (T, R, θ) cannot tell the branches apart.
The play (backlash) operator is the elementary rate-independent hysteron (Krasnosel'skii and
Pokrovskii, *Systems with Hysteresis*, 1989; the building block of the Prandtl–Ishlinskii model,
Brokate and Sprekels, *Hysteresis and Phase Transitions*, 1996, ch. 2). With radius ``r``::

    p[k] = min(x[k] + r, max(x[k] - r, p[k-1])),   p[0] = x[0]
    h[k] = (x[k] - p[k]) / r  in [-1, 1]

``h`` is +1 once the driver has risen by 2r since it last turned, -1 once it has fallen by 2r, and
in between on a minor loop. The feature is:

- **causal**: ``h[k]`` depends on ``x[0..k]`` only, so the live loop computes exactly what training saw;
- **rate independent**: it depends on the sequence of values, not on time or the sample rate, so a
  model means the same at 5 Hz (the ezloophw files) and at 20 Hz (the rig). The radii are stated
  in the driver's unit (degC for T), not in samples or seconds.

Contract (every evaluator path): a missing driver value (None/NaN) leaves the state unchanged and
makes that tick's features missing (so the model's output is None/NaN); the first finite value
starts the state at ``h = 0`` (no warm-up period is needed or implied).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smasense.estimation.cores import finite, play_step
from smasense.layout import split_column

PREFIX = "play_"          # a feature named so is a play operator's output (in [-1, 1])


def is_play_feature(name: str) -> bool:
    return name.startswith(PREFIX)


class PlaySpecError(ValueError):
    pass


@dataclass(frozen=True)
class PlaySpec:
    driver: str = "T"
    radii: tuple[float, ...] = (2.0, 6.0)

    def __post_init__(self) -> None:
        if not self.radii or len(self.radii) > 8:
            raise PlaySpecError("give 1 to 8 play radii")
        if any(not (math.isfinite(r) and r > 0) for r in self.radii):
            raise PlaySpecError("play radii must be positive and finite")
        if len(set(self.radii)) != len(self.radii):
            raise PlaySpecError("play radii must be distinct")

    @property
    def names(self) -> list[str]:
        return [f"{PREFIX}{self.driver}_{r:g}" for r in self.radii]

    def document(self) -> dict:
        return {"feature": "play operator", "driver": self.driver, "radii": list(self.radii),
                "unit_of_radii": {"T": "degC", "R": "ohm", "theta": "deg"}.get(split_column(self.driver)[0], ""),
                "names": self.names, "state_start": "h = 0 at the first finite driver value",
                "missing": "a missing driver value keeps the state and makes the features missing"}

    @classmethod
    def from_document(cls, d: dict) -> "PlaySpec":
        return cls(d["driver"], tuple(float(r) for r in d["radii"]))


def play_features(x: np.ndarray, radii) -> np.ndarray:
    """``h`` of each radius for the series ``x`` (time order, one run), shape (n, len(radii));
    the loop's own step (``cores.play_step``), so training computes what the live loop will."""
    radii = [float(r) for r in radii]
    out = np.full((len(x), len(radii)), np.nan)
    state: list[float] = []
    for k, v in enumerate(np.asarray(x, dtype=float).tolist()):
        if finite(v):
            out[k] = play_step(state, v, radii)
    return out
