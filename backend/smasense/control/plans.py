"""Run plans: what a run commands at each tick. Plans are data, checked before anything moves.

Every plan meets :class:`Plan`: ``command(t_s, sample)`` returns each actuator's nominal command and
each limb's setpoint for run time ``t_s`` (``babbling`` drives the limbs of any layout; the thermal
calibration steps each actuator in turn), ``done(t_s)`` says when it is over, ``progress(t_s)`` what the
page shows. PI feedback keeps its state in the plan object. The live session and batch simulation tick
any plan alike; :class:`TrianglePlan` and :class:`PressTestPlan` are the paper reproduction's open-loop
cycles (the second pushes the simulated limb, so it needs the rig's :class:`~smasense.rig.base.SimControls`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple, Protocol, runtime_checkable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from smasense import limits
from smasense.columns import Sample
from smasense.layout import ONE_COIL, Layout
from smasense.rig.base import SimControls

COIL, LIMB = ONE_COIL.actuators[0].name, ONE_COIL.limbs[0].name   # the names one-coil plans command


class Command(NamedTuple):
    """A plan's command for one tick, by name: the nominal voltage of each actuator (V, before its
    supervisor; an actuator not named gets 0 V) and the setpoint each limb tracks (deg; a limb not named,
    or named with None, tracks no angle)."""

    u_nom: dict[str, float]
    setpoints: dict[str, float | None]


def one_coil(u_nom: float, setpoint: float | None = None) -> Command:
    """The command of a plan written for one actuator on one limb: the one-coil layout's names."""
    return Command({COIL: u_nom}, {} if setpoint is None else {LIMB: setpoint})


@runtime_checkable
class Plan(Protocol):
    """What a run commands, tick by tick, from its first tick (``t_s = 0``) until ``done``; any layout."""

    def command(self, t_s: float, sample: Sample) -> Command: ...
    def done(self, t_s: float) -> bool: ...
    def progress(self, t_s: float) -> dict: ...


@runtime_checkable
class Summarised(Protocol):
    """A plan that measures its run (its tracking error): the summary is stored with the run when it ends."""

    def summary(self) -> dict: ...


class ManualParams(BaseModel):
    """A manual or contact-test run: the operator commands the output; only the plate can be set up."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False)
    plate_mm: float | None = Field(None, ge=1.0, le=100.0, description="plate distance, mm (simulated rig only)")


class ThermalCalibrationParams(BaseModel):
    """Open-loop voltage steps under a conservative cap, each long enough to show the time constant."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    steps_V: list[float] | None = Field(None, max_length=limits.MAX_STEPS,
                                        description="voltages, held in order; default spans the rig's range")
    hold_s: float = Field(45.0, gt=1.0, le=3600.0, description="hold per step, s (3 time constants)")
    T_cap_C: float = Field(110.0, gt=30.0, le=150.0, description="output to the floor above this, degC")
    seed: int = Field(0, ge=0, le=limits.MAX_SEED)
    plate_mm: float | None = Field(None, ge=1.0, le=100.0)

    def steps(self, V_max: float) -> list[float]:
        if self.steps_V is not None:
            return list(self.steps_V)
        return [round(f * V_max, 3) for f in (0.35, 0.6, 0.2, 0.7, 0.45, 0.75, 0.3, 0.65, 0.1)]

    @field_validator("steps_V")
    @classmethod
    def _non_empty(cls, v):
        if v is not None and (not v or any(x < 0 or not math.isfinite(x) for x in v)):
            raise ValueError("steps_V must be a non-empty list of voltages >= 0")
        return v


class InlineThermalModel(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    a1: float
    a2: float
    a3: float
    dt_s: float = Field(..., gt=0.0)
    input: Literal["V", "P"] = "V"


@dataclass
class ThermalCalibrationPlan:
    """Open-loop voltage steps on each actuator in turn, the others at their floor, so each actuator's
    fit sees its own heating alone; a step whose thermocouple passes ``T_cap_C`` stays at the floor."""

    params: ThermalCalibrationParams
    V_max: float
    layout: Layout = ONE_COIL

    def __post_init__(self) -> None:
        self.steps = self.params.steps(self.V_max)
        bad = [v for v in self.steps if v > self.V_max]
        if bad:
            raise ValueError(f"steps_V {bad} exceed the rig's {self.V_max} V")
        self.actuators = [a.name for a in self.layout.actuators]
        self._T = {a: self.layout.column("T", a) for a in self.actuators}
        self._capped: tuple[int, int] = (-1, -1)

    @property
    def per_actuator_s(self) -> float:
        return len(self.steps) * self.params.hold_s

    @property
    def total_s(self) -> float:
        return len(self.actuators) * self.per_actuator_s

    def _at(self, t_s: float) -> tuple[int, int]:
        n = len(self.steps)
        k = min(int(t_s // self.params.hold_s), len(self.actuators) * n - 1)
        return k // n, k % n

    def command(self, t_s: float, sample: Sample) -> Command:
        a, k = self._at(t_s)
        name = self.actuators[a]
        T = sample.get(self._T[name])
        if T is not None and T > self.params.T_cap_C:
            self._capped = (a, k)                 # at the floor for the rest of this step
        u = dict.fromkeys(self.actuators, 0.0)
        u[name] = 0.0 if self._capped == (a, k) else self.steps[k]
        return Command(u, {})

    def done(self, t_s: float) -> bool:
        return t_s >= self.total_s

    def progress(self, t_s: float) -> dict:
        a, k = self._at(t_s)
        out = {"elapsed_s": t_s, "total_s": self.total_s, "step": k, "n_steps": len(self.steps),
               "voltage": self.steps[k]}
        return out | {"actuator": self.actuators[a]} if len(self.actuators) > 1 else out


@dataclass
class HoldPlan:
    """``V`` held on one actuator from ``start_s`` until ``duration_s`` (the others at 0 V): a step response,
    the worst case of a supervisor's overshoot, a safety check's test at V_max."""

    actuator: str
    V: float
    duration_s: float = 120.0
    start_s: float = 2.0

    def command(self, t_s: float, sample: Sample) -> Command:
        return Command({self.actuator: self.V if t_s >= self.start_s else 0.0}, {})

    def done(self, t_s: float) -> bool:
        return t_s >= self.duration_s

    def progress(self, t_s: float) -> dict:
        return {"t_s": t_s, "of_s": self.duration_s}


class PressTestPlan:
    """Simulated rig only: voltage holds with finger pushes (force pulses) of seeded random peak force.

    The finger-contact counterpart of the plate campaign (ground truth from the force sensor), for
    calibrating and checking a contact detector against the kind of contact it must detect.
    """

    def __init__(self, rig: SimControls, *, voltages=(2.1, 2.2, 2.3, 2.4, 2.5), hold_s: float = 60.0,
                 press_every_s: float = 12.0, press_s: float = 3.0, force_N=(0.03, 0.4), seed: int = 0) -> None:
        self.rig, self.voltages, self.hold_s = rig, list(voltages), hold_s
        self.press_every_s, self.press_s, self.force_N = press_every_s, press_s, force_N
        self.rng = np.random.default_rng(seed)
        self._next_press = press_every_s

    @property
    def total_s(self) -> float:
        return len(self.voltages) * self.hold_s

    def command(self, t_s: float, sample: Sample) -> Command:
        if t_s >= self._next_press and t_s < self.total_s - self.press_s:
            self.rig.push(float(self.rng.uniform(*self.force_N)), self.press_s)
            self._next_press += self.press_every_s
        return one_coil(self.voltages[min(int(t_s // self.hold_s), len(self.voltages) - 1)])

    def done(self, t_s: float) -> bool:
        return t_s >= self.total_s

    def progress(self, t_s: float) -> dict:
        return {"elapsed_s": t_s, "total_s": self.total_s}


class TrianglePlan:
    """A slow open-loop voltage triangle, ``V_lo`` -> ``V_hi`` -> ``V_lo`` over ``duration_s``: one
    quasi-static heating/cooling cycle of the free limb (the loops of the R-T-F planes)."""

    def __init__(self, V_lo: float = 0.5, V_hi: float = 2.55, duration_s: float = 1200.0) -> None:
        self.V_lo, self.V_hi, self.duration_s = V_lo, V_hi, duration_s

    def command(self, t_s: float, sample: Sample) -> Command:
        x = 1.0 - abs(2.0 * t_s / self.duration_s - 1.0)
        return one_coil(self.V_lo + (self.V_hi - self.V_lo) * max(0.0, x))

    def done(self, t_s: float) -> bool:
        return t_s >= self.duration_s

    def progress(self, t_s: float) -> dict:
        return {"elapsed_s": t_s, "total_s": self.duration_s}
