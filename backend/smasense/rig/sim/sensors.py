"""Sensor models of the simulated rig: each samples at its own rate, adds noise, holds its value."""

from __future__ import annotations

import math
from collections import deque

import numpy as np


def quantise(x: float, step: float) -> float:
    return round(round(x / step) * step, 9)



class SampledSensor:
    """A sensor that takes a new value every ``1/rate_hz`` and holds it in between.

    ``latency_s`` delays the value it reports (a camera's processing pipeline).
    """

    def __init__(self, rate_hz: float, latency_s: float = 0.0) -> None:
        self.period = 1.0 / rate_hz
        self.latency = latency_s
        self.next_t = 0.0
        self.value: float | None = None
        self._pipeline: deque[tuple[float, float | None]] = deque()

    def due(self, t: float) -> bool:
        return t + 1e-12 >= self.next_t

    def due_rows(self, t0: float, dt: float, n: int, t_end: float) -> list[int]:
        """Indices of the physics steps (ending at ``t0 + (j+1) dt``) at which this sensor is due
        up to ``t_end``: the first step end at or after each due time, each index once."""
        rows: list[int] = []
        d = self.next_t
        while d <= t_end + 1e-12:
            j = min(n - 1, max(0, math.ceil((d - t0) / dt - 1e-9) - 1))
            if not rows or rows[-1] != j:
                rows.append(j)
            d += self.period
        return rows

    def last_due_row(self, t0: float, dt: float, n: int, t_end: float) -> int:
        """The step index of the last due time up to ``t_end`` (the sensor is due at least once)."""
        d = self.next_t + self.period * math.floor((t_end + 1e-12 - self.next_t) / self.period)
        return min(n - 1, max(0, math.ceil((d - t0) / dt - 1e-9) - 1))

    def skip(self, t: float) -> None:
        """A measurement due at ``t`` was lost: the last value holds."""
        self.next_t += self.period * max(1, math.floor((t - self.next_t) / self.period) + 1)

    def take(self, t: float, value: float | None) -> None:
        """Record a measurement made at ``t`` (it becomes visible after the latency)."""
        self.next_t += self.period * max(1, math.floor((t - self.next_t) / self.period) + 1)
        if self.latency <= 0:
            self.value = value
        else:
            self._pipeline.append((t + self.latency, value))

    def visible(self, t: float) -> float | None:
        while self._pipeline and self._pipeline[0][0] <= t + 1e-12:
            self.value = self._pipeline.popleft()[1]
        return self.value


class Noise:
    """Seeded noise source; ``enabled=False`` makes every sensor ideal (still quantised).

    Draws come from blocks generated ahead (one numpy call per 8192 draws), which keeps the
    per-sample cost low in batch simulation; the sequence is still a pure function of the seed.
    """

    BLOCK = 8192

    def __init__(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)
        self.enabled = True
        self._normals: list[float] = []
        self._uniforms: list[float] = []

    def _normal(self) -> float:
        if not self._normals:
            self._normals = self.rng.standard_normal(self.BLOCK).tolist()
        return self._normals.pop()

    def _uniform(self) -> float:
        if not self._uniforms:
            self._uniforms = self.rng.random(self.BLOCK).tolist()
        return self._uniforms.pop()

    def normal(self, sigma: float) -> float:
        return sigma * self._normal() if self.enabled and sigma > 0 else 0.0

    def uniform(self, lo: float, hi: float) -> float:
        return lo + (hi - lo) * self._uniform()

    def chance(self, p: float) -> bool:
        return self.enabled and p > 0 and self._uniform() < p
