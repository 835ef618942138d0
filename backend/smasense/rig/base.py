"""The Rig protocol: what the session needs of a rig, real or simulated."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from types import EllipsisType
from typing import NamedTuple, Protocol

from smasense.layout import ONE_COIL, Layout


class RigError(RuntimeError):
    """A rig could not do what it was asked (disconnected, faulted, ...)."""


class DeviceNotConnectedError(RigError):
    pass


class Reading(NamedTuple):
    """One acquisition of a rig of any layout: the time on the rig's clock and every measured column by
    the layout's name: ``V``, ``i``, ``T`` of each actuator and ``theta``, ``F_ext``, ``bend`` of each limb
    (bare on a rig of one coil; ``T.fwd``, ``theta.limb0`` on a rig of several). A column that is None or
    absent gave nothing usable this tick. (A tuple: built on every tick, it must be cheap.)"""

    t_s: float
    values: dict[str, float | None]
    fault: str | None = None       # what the rig itself found wrong this read (a supply's protection changed)


@dataclass(frozen=True)
class RigDescription:
    kind: str                      # "sim" or "hardware"
    name: str
    V_min_V: float
    V_max_V: float
    R_nominal_ohm: float           # used for the current floor before the first reading
    has_force_plate: bool
    details: dict = field(default_factory=dict)
    has_camera: bool = True        # a tick without an angle is then a blind tick (see control.trip)
    layout: Layout = ONE_COIL      # its actuators and limbs (the column names they give)
    has_bend: bool = False         # a bend sensor per limb (the ``bend`` columns; theta_source "bend")
    I_max_A: float | None = None   # the supply's current limit, when it has one: below the command at it is no fault
    A_s_C: float = 88.0            # the alloy's austenite start, stress-free (datasheet): the thermocouple's check
    thermocouple_lag_s: float = 0.0   # the junction's time constant, where stated: the supervisor's default lead


class Clock(Protocol):
    # True when time stands still while the loop waits (the simulator's): the loop may then wait for
    # storage to catch up. A clock without it is taken as real time, where the loop never waits.
    virtual: bool

    def now(self) -> float: ...
    def sleep_until(self, t_s: float) -> None: ...


class SimControls(Protocol):
    """What only a simulated limb can do: move its plate, be pushed, have faults injected.

    Offered by the simulated rigs, and by a hardware rig whose instruments are the emulator's
    (``smasense emulate``); ``Rig.sim`` is None on a real bench. ``limb`` names the limb acted on (None:
    the only one), ``side`` the plate's side (+1: where the limb bends toward positive theta), ``at_mm``
    and ``plate_at_mm`` where along the limb the load touches (None: its tip; docs/physics.md 11);
    ``actuator`` the coil a per-coil fault is for. ``plate_mm=...`` (and ``plate_at_mm=...``) leave the
    plate as it is; None removes it.
    """

    def scenario(self) -> dict: ...
    def set_scenario(self, *, plate_mm: float | None | EllipsisType = ..., T_amb_C: float | None = None,
                     noise: bool | None = None, limb: str | None = None, side: int = 1,
                     plate_at_mm: float | None | EllipsisType = ...) -> dict: ...
    def push(self, force_N: float, duration_s: float, limb: str | None = None, at_mm: float | None = None) -> None: ...
    def press(self, depth_mm: float, duration_s: float, stiffness_N_per_mm: float = 0.8, limb: str | None = None,
              side: int = 1, at_mm: float | None = None) -> None: ...
    def set_faults(self, actuator: str | None = None, limb: str | None = None, **changes) -> dict: ...


class Rig(Protocol):
    """A rig of any layout (its description's layout names the actuators). ``apply`` takes a voltage per
    named actuator (the others keep theirs), or one number for all of them (0: all off). ``read`` gives a
    :class:`Reading` of the layout's columns."""

    @property
    def clock(self) -> Clock:
        """The rig's time: real on hardware, virtual on the simulator."""

    @property
    def sim(self) -> SimControls | None:
        """What only a simulated limb can do; None on a real bench."""

    def describe(self) -> RigDescription: ...
    def apply(self, voltages: "dict[str, float] | float") -> None: ...
    def read(self) -> Reading: ...
    def close(self) -> None: ...


def one_voltage(voltages: "dict[str, float] | float", actuator: str = ONE_COIL.actuators[0].name) -> float | None:
    """The voltage a rig of one actuator is told to apply: the number, or its actuator's entry of a
    dict (None: the dict leaves it as it is). A dict naming any other actuator is refused."""
    if not isinstance(voltages, dict):
        return float(voltages)
    other = set(voltages) - {actuator}
    if other:
        raise RigError(f"this rig has one actuator ({actuator}), not {sorted(other)}")
    return None if actuator not in voltages else float(voltages[actuator])


class WallClock:
    """Real time, for hardware: seconds since construction."""

    virtual = False

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0

    def sleep_until(self, t_s: float) -> None:
        delay = t_s - self.now()
        if delay > 0:
            time.sleep(delay)


class SimClock:
    """Virtual time for the simulator: advanced by the loop, paced at ``speed`` x real time.

    ``speed=None`` never waits (batch simulation). Time only moves in ``sleep_until``, so a run
    is a deterministic function of the commands given at each tick.
    """

    virtual = True

    def __init__(self, speed: float | None = 1.0) -> None:
        self.speed = speed
        self._now = 0.0
        self._wall0 = time.monotonic()
        self._sim0 = 0.0

    def now(self) -> float:
        return self._now

    def sleep_until(self, t_s: float) -> None:
        if t_s <= self._now:
            return
        if self.speed is not None:
            wall_target = self._wall0 + (t_s - self._sim0) / self.speed
            delay = wall_target - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.5:  # fell far behind (machine busy): re-anchor instead of rushing
                self._wall0, self._sim0 = time.monotonic(), t_s
        self._now = t_s
