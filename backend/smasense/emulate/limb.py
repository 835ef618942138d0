"""The emulated bench: a simulated rig of any layout on a scaled wall clock, and a supply output per coil.

Instruments ask it for the latest reading (each sensor updates at its own simulated rate, with the
simulator's noise, lag and quantisation) and set the supply's outputs; physics advances lazily to
"now" on every call, exactly as the simulated rig does for the server.
"""

from __future__ import annotations

import math
import threading
import time

from smasense.layout import Layout
from smasense.rig.factory import simulated_rig
from smasense.rig.sim import SimParams
from smasense.rig.sim.kernel import CouplingParams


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


class EmulatedBench:
    """The simulated rig named ``rig`` (``sim``, ``sim:pair``, ``sim:two-limbs``, as ``smasense serve
    --rig``) on a scaled wall clock; every instrument reads the same advance. ``channels`` numbers the
    supply's outputs from 1, one per actuator in the layout's order."""

    def __init__(self, rig: str = "sim", *, seed: int | None = None, speed: float = 1.0,
                 params: SimParams | None = None, coupling: CouplingParams | None = None,
                 bench_seed: int | None = 0) -> None:
        self.clock = ScaledWallClock(speed)
        self.rig = simulated_rig(rig, params, coupling, seed=seed, clock=self.clock, instrument_seed=bench_seed)
        self.name = rig
        self.layout: Layout = self.rig.describe().layout
        self._lock = threading.RLock()
        self._values: dict | None = None
        self._values_t = -1.0
        self.channels = {k + 1: EmulatedChannel(self, a.name) for k, a in enumerate(self.layout.actuators)}

    @property
    def V_max_V(self) -> float:
        return self.rig.params.V_max_V

    def values(self) -> dict:
        """Every sensor's latest value by the layout's column names (one physics advance serves every
        query in the same ms)."""
        with self._lock:
            now = time.monotonic()
            if self._values is None or now - self._values_t > 0.001:
                self._values, self._values_t = self.rig.read().values, now
            return self._values

    def value(self, column: str):
        """A reader of one column, for an instrument."""
        return lambda: self.values()[column]

    def theta_deg(self, limb: str):
        """A reader of one limb's true angle (what its camera renders)."""
        def theta() -> float:
            self.values()                            # advance the physics to now
            return math.degrees(self.rig.limb(limb).theta)
        return theta

    def invalidate(self) -> None:
        with self._lock:
            self._values = None


class EmulatedChannel:
    """One supply output driving one coil (what :class:`~smasense.emulate.scpi.ScpiInstrument` needs of a
    channel). With the output on, the coil gets the set voltage (at most the supply's maximum)."""

    PAIR_S = 0.5    # a current query this soon after a voltage query answers from that measurement

    def __init__(self, bench: EmulatedBench, actuator: str) -> None:
        self.bench, self.actuator = bench, actuator
        self.output_on, self.voltage_set_V, self.current_limit_A = False, 0.0, 2.0
        col = bench.layout.column
        self._V, self._i = col("V", actuator), col("i", actuator)
        self._pair: tuple[float, float] | None = None
        self._pair_t = -1.0

    @property
    def V_max_V(self) -> float:
        return self.bench.V_max_V

    def set_output(self, *, voltage_V: float | None = None, on: bool | None = None) -> None:
        with self.bench._lock:
            if voltage_V is not None:
                self.voltage_set_V = voltage_V
            if on is not None:
                self.output_on = on
            self.bench.rig.apply({self.actuator: min(self.voltage_set_V, self.V_max_V) if self.output_on else 0.0})
            self.bench.invalidate()
            self._pair = None

    def measured(self, fresh: bool = True) -> tuple[float, float]:
        """The supply's readback (V, A): the simulator's readback model; 0 with the output off.

        A supply measures its voltage and current together; a driver asks for them in two queries
        (voltage first, ``fresh``; then current). The current query answers from the voltage query's
        measurement, as from a real supply: a second physics read between them could straddle a
        readback update after a voltage step and pair the new voltage with the old current, an R = V/i
        no wire has (seen on a loaded machine, the queries tens of ms apart)."""
        with self.bench._lock:
            now = time.monotonic()
            if fresh or self._pair is None or now - self._pair_t > self.PAIR_S:
                c = self.bench.values()
                self._pair = (0.0, 0.0) if not self.output_on else (c[self._V] or 0.0, c[self._i] or 0.0)
                self._pair_t = now
            return self._pair
