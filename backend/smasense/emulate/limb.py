"""The emulated limb: the simulator's physics and sensor models on a scaled wall clock.

Instruments ask it for the latest reading (each sensor updates at its own simulated rate, with the
simulator's noise, lag and quantisation) and set the supply's output; physics advances lazily to
"now" on every call, exactly as the simulated rig does for the server.
"""

from __future__ import annotations

import threading
import time

from smasense.rig.base import Reading
from smasense.rig.sim import SimParams, SimulatedRig


class ScaledWallClock:
    """Simulated seconds = wall seconds x ``speed`` since construction."""

    virtual = False                   # the emulated limb moves on whether or not the loop waits

    def __init__(self, speed: float = 1.0) -> None:
        if not speed > 0:
            raise ValueError("speed must be > 0")
        self.speed = speed
        self._t0 = time.monotonic()

    def now(self) -> float:
        return (time.monotonic() - self._t0) * self.speed

    def sleep_until(self, t_s: float) -> None:
        delay = (t_s - self.now()) / self.speed
        if delay > 0:
            time.sleep(delay)


class EmulatedLimb:
    def __init__(self, *, seed: int | None = None, speed: float = 1.0, params: SimParams | None = None) -> None:
        self.clock = ScaledWallClock(speed)
        self.rig = SimulatedRig(params, seed=seed, clock=self.clock)
        self.output_on = False
        self.voltage_set_V = 0.0
        self.current_limit_A = 2.0
        self._lock = threading.RLock()
        self._reading: Reading | None = None
        self._reading_t = -1.0
        self._pair: tuple[float, float] | None = None
        self._pair_t = -1.0

    @property
    def V_max_V(self) -> float:
        return self.rig.p.V_max_V

    def reading(self) -> Reading:
        """The sensors as they are now (one physics advance serves every instrument asking in the same ms)."""
        with self._lock:
            now = time.monotonic()
            if self._reading is None or now - self._reading_t > 0.001:
                self._reading, self._reading_t = self.rig.read(), now
            return self._reading

    def set_output(self, *, voltage_V: float | None = None, on: bool | None = None) -> None:
        with self._lock:
            if voltage_V is not None:
                self.voltage_set_V = voltage_V
            if on is not None:
                self.output_on = on
            self.rig.apply(min(self.voltage_set_V, self.V_max_V) if self.output_on else 0.0)
            self._reading = None
            self._pair = None

    PAIR_S = 0.5    # a current query this soon after a voltage query answers from that measurement

    def measured(self, fresh: bool = True) -> tuple[float, float]:
        """The supply's readback (V, A): the simulator's readback model; 0 with the output off.

        A supply measures its voltage and current together; a driver asks for them in two queries
        (voltage first, ``fresh``; then current). The current query answers from the voltage query's
        measurement, as from a real supply: a second physics read between them could straddle a
        readback update after a voltage step and pair the new voltage with the old current, an R = V/i
        no wire has (seen on a loaded machine, the queries tens of ms apart)."""
        with self._lock:
            now = time.monotonic()
            if fresh or self._pair is None or now - self._pair_t > self.PAIR_S:
                r = self.reading()
                self._pair = (0.0, 0.0) if not self.output_on else ((r.V_V or 0.0), (r.i_A or 0.0))
                self._pair_t = now
            return self._pair
