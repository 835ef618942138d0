"""Motor babbling on a rig of any layout: one request, one PI per limb, its signed command mapped to the limb's
coils (the group's scheme for a pair, docs/contracts.md "Rigs with several actuators"; one coil is the layout
of one, and its request is the same one with a list of setpoints).

A limb's PI output ``c`` (V, signed) heats its ``+1`` actuator when positive and its ``-1`` actuator
when negative; ``co_contraction`` adds a bias to both, so both coils stay warm and the limb stiffens
(docs/physics.md 10, phenomenon 21). Every actuator's command then passes its own supervisor in the tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

from smasense import limits
from smasense.columns import Sample
from smasense.control.plans import Command, InlineThermalModel
from smasense.control.tracking import ANGLE_COLUMN, ThetaSource, Tracking
from smasense.errors import ParamError
from smasense.layout import ONE_COIL, Layout

MAX_ANGLE_DEG = 80.0


class BabblingParams(BaseModel):
    """Motor babbling on a rig of any layout: seeded or given bending-angle setpoints per limb, held in
    turn under each actuator's temperature supervisor, one PI per limb.

    On a rig of one limb (one coil, the pair) ``setpoints`` may be a list: that limb's. A limb bends the
    way its coils pull: with coils on side +1 only (one coil) its setpoints are 0..80 deg, on side -1
    only -80..0, with a coil on each side -80..80 (signed). ``setpoint_range`` left out draws each limb's
    from the range its coils give: 10..40 deg on one side (the paper's), -30..30 with a coil on each.
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    limbs: list[str] | None = Field(None, max_length=16, description="the limbs to babble (default: every limb); "
                                    "the others are held at their floor")
    mode: Literal["antagonist", "co_contraction"] = Field("antagonist", description="antagonist: one coil of a "
                                                          "pair at a time; co_contraction: both, with bias_V")
    bias_V: float = Field(
        0.0, ge=0.0, le=10.0, description="co_contraction: the voltage both coils get besides the PI's"
    )
    T_max: float = Field(
        100.0, gt=30.0, le=limits.T_MAX_RANGE_C[1], description="every actuator's supervisor limit, degC"
    )
    gamma: float = Field(0.8, gt=0.0, le=1.0, description="supervisor discount, (0, 1]")
    lead_s: float = Field(0.0, ge=0.0, le=60.0, description="thermocouple lag compensation: the supervisor sees "
                          "T + lead_s dT/dt (0: the paper's law)")
    guard: Literal["thermocouple", "wire"] = Field("thermocouple", description="what each supervisor bounds: the "
                                                   "thermocouple's reading (the paper's) or the wire's estimate (a "
                                                   "two_node thermal model's)")
    thermal_model: InlineThermalModel | None = Field(None, description="one model for every actuator, given directly")
    thermal_model_id: limits.RecordId | None = Field(
        None, description="a rig of one actuator: its stored thermal model (default: its active supervisor's, "
        "else the latest fitted for it)")
    thermal_model_ids: dict[str, limits.RecordId] | None = Field(
        None, max_length=64, description="a stored thermal model per actuator; default: each actuator's active "
        "supervisor's, else the latest fitted on it")
    setpoints: (dict[str, Annotated[list[float], Field(max_length=limits.MAX_SETPOINTS)]]
                | Annotated[list[float], Field(max_length=limits.MAX_SETPOINTS)] | None) = Field(
        None, description="deg per limb ({\"limb0\": [...]}); on a rig of one limb a list is that limb's "
        "([20, 35]); overrides setpoint_range")
    setpoint_range: tuple[float, float] | None = Field(
        None, description="deg, [lo, hi] for every babbled limb; default: what its coils give (10..40 on one "
        "side, -30..30 with a coil on each)")
    n_setpoints: int = Field(10, ge=1, le=limits.MAX_SETPOINTS)
    hold_s: float = Field(60.0, gt=0.5, le=3600.0, description="hold per setpoint, s")
    duration_s: float | None = Field(None, gt=0.0, le=limits.MAX_RUN_S, validate_default=True,
                                     description="default: the longest limb's setpoints (or n_setpoints) x hold_s")
    rate_hz: float | None = Field(None, gt=0.0, le=5000.0, description="control rate; default the loop's")
    seed: int = Field(0, ge=0, le=limits.MAX_SEED)
    kp: float = Field(0.04, ge=0.0, le=10.0, description="V/deg")
    ki: float = Field(0.004, ge=0.0, le=10.0, description="V/(deg s)")
    plate_mm: float | None = Field(None, ge=1.0, le=100.0, description="the plate's distance, mm (a simulated rig "
                                   "of one limb; with several, PUT /api/rig/sim places it)")
    theta_source: ThetaSource = Field("camera", description="each limb's angle for its PI: camera (theta), bend "
                                      "(the bend sensor) or estimate (theta_hat, its pose model's from T and R); "
                                      "the camera records theta as ground truth whatever the source")

    @field_validator("setpoints", mode="before")
    @classmethod
    def _setpoints(cls, v):
        """Checked before the union is tried, so an error names ``setpoints`` and says what is wrong."""
        if v is None:
            return v
        if isinstance(v, dict) and len(v) > 16:
            raise ValueError("setpoints: at most 16 limbs")
        if not isinstance(v, (dict, list)):
            raise ValueError("setpoints: a list of angles (deg), or one per limb ({\"limb0\": [...]})")
        for limb, sps in (v.items() if isinstance(v, dict) else [("", v)]):
            where = f"[{limb}]" if limb else ""
            if not isinstance(sps, list) or not sps or len(sps) > limits.MAX_SETPOINTS or any(
                    isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
                    or abs(x) > MAX_ANGLE_DEG for x in sps):
                raise ValueError(f"setpoints{where} must be 1..{limits.MAX_SETPOINTS} angles within "
                                 f"+-{MAX_ANGLE_DEG:g} deg")
        return v

    @field_validator("setpoint_range")
    @classmethod
    def _range(cls, r):
        if r is None:
            return r
        lo, hi = r
        if not lo < hi or lo < -MAX_ANGLE_DEG or hi > MAX_ANGLE_DEG:
            raise ValueError(f"setpoint_range must be [lo, hi] with lo < hi within +-{MAX_ANGLE_DEG:g} deg")
        return r

    @field_validator("duration_s")
    @classmethod
    def _duration(cls, d: float | None, info: ValidationInfo) -> float | None:
        """Default: every setpoint held once; given or not, at most ``limits.MAX_RUN_S``."""
        if d is None:
            hold, given = info.data.get("hold_s"), info.data.get("setpoints")
            if hold is None:
                return None                    # hold_s itself was refused; its error says why
            sets = given.values() if isinstance(given, dict) else [given] if given else []
            d = max(len(s) for s in sets) * hold if sets else info.data.get("n_setpoints", 0) * hold
            if d > limits.MAX_RUN_S:
                raise ValueError(f"setpoints x hold_s = {d:g} s: a run lasts at most {limits.MAX_RUN_S:g} s")
        return d

    def check_layout(self, layout: Layout) -> list[str]:
        """The limbs to babble, checked against the rig: the names, and each limb's setpoints against the
        way its coils bend it (ParamError naming the field). A list of setpoints becomes the one limb's;
        ``thermal_model_id`` is the rig's one actuator's."""
        names = [limb.name for limb in layout.limbs]
        limbs = self.limbs or names
        unknown = [x for x in limbs if x not in names]
        if unknown:
            raise ParamError("params.limbs", f"no limb {unknown[0]!r}; this rig has {names}")
        if isinstance(self.setpoints, list):       # a list names no limb: it is the one limb's, if one fits
            if len(limbs) != 1:
                raise ParamError("params.setpoints", f"this run babbles {len(limbs)} limbs {limbs}: give setpoints "
                                 f"per limb, {{\"{limbs[0]}\": [...]}}")
            self.setpoints = {limbs[0]: self.setpoints}
        unknown = [x for x in (self.setpoints or {}) if x not in limbs]
        if unknown:
            raise ParamError("params.setpoints", f"no babbled limb {unknown[0]!r}; this run babbles {limbs}")
        acts = [a.name for a in layout.actuators]
        bad = [a for a in (self.thermal_model_ids or {}) if a not in acts]
        if bad:
            raise ParamError("params.thermal_model_ids", f"no actuator {bad[0]!r}; this rig has {acts}")
        if self.thermal_model_id is not None and len(acts) != 1:
            raise ParamError("params.thermal_model_id", f"this rig has {len(acts)} actuators: give thermal_model_ids, "
                             "a model per actuator, or thermal_model for all")
        for limb in limbs:
            lo, hi, way = bend_range(layout, limb)
            given = (self.setpoints or {}).get(limb)
            if given is not None:
                out = [x for x in given if not lo <= x <= hi]
                if out:
                    raise ParamError("params.setpoints", f"{limb} bends {way} ({lo:g}..{hi:g} deg): not {out[0]:g}")
            elif self.setpoint_range is not None and not lo <= self.setpoint_range[0] < self.setpoint_range[1] <= hi:
                raise ParamError("params.setpoint_range", f"{limb} bends {way}: its setpoints lie within "
                                 f"{lo:g}..{hi:g} deg")
        return limbs

    def setpoint_lists(self, limbs: list[str], layout: Layout) -> dict[str, list[float]]:
        """Each babbled limb's setpoints: given, or drawn uniformly from ``setpoint_range`` (default: the
        range its coils give) and rounded to 0.01 deg. One babbled limb draws from the seed's own stream,
        several each from their own, ``(seed, j)`` for the j-th."""
        out = {}
        for j, limb in enumerate(limbs):
            if isinstance(self.setpoints, dict) and limb in self.setpoints:
                out[limb] = list(self.setpoints[limb])
                continue
            lo, hi = self.setpoint_range or default_range(layout, limb)
            rng = np.random.default_rng(self.seed if len(limbs) == 1 else [self.seed, j])
            out[limb] = [float(x) for x in np.round(rng.uniform(lo, hi, self.n_setpoints), 2)]
        return out


def bend_range(layout: Layout, limb: str) -> tuple[float, float, str]:
    """The angles limb ``limb``'s coils can hold it at (deg) and the way it bends, said in words."""
    sides = layout.sides(limb)
    if sides == {1}:
        return 0.0, MAX_ANGLE_DEG, "toward positive angles only (its coils are on side +1)"
    if sides == {-1}:
        return -MAX_ANGLE_DEG, 0.0, "toward negative angles only (its coils are on side -1)"
    return -MAX_ANGLE_DEG, MAX_ANGLE_DEG, "both ways (a coil on each side)"


def default_range(layout: Layout, limb: str) -> tuple[float, float]:
    """Where babbling draws a limb's setpoints when none are given: the paper's 10..40 deg for a limb its
    coils bend one way (mirrored on side -1), -30..30 for one with a coil on each side."""
    sides = layout.sides(limb)
    return (10.0, 40.0) if sides == {1} else (-40.0, -10.0) if sides == {-1} else (-30.0, 30.0)


def _duration(duration_s: float | None) -> float:
    if duration_s is None:                     # the parameters' validator sets it from the setpoints and holds
        raise ValueError("babbling parameters without a duration: build them through their model")
    return float(duration_s)


@dataclass
class _PI:
    """A limb's PI on its angle error, its output bounded to what the limb's coils can give: ``[lo, hi]``
    V, signed (a limb with a coil on each side: ``-V_max..V_max``; with coils on one side: ``0..V_max``).
    Anti-windup by clamping: the integral moves only while the output is inside the bounds."""

    kp: float
    ki: float
    lo: float
    hi: float
    dt_s: float
    integral: float = 0.0
    last: float = 0.0

    def __call__(self, error: float | None) -> float:
        if error is None:                      # lost frame: hold the command
            return self.last
        integral = self.integral + self.ki * error * self.dt_s
        if self.lo <= self.kp * error + integral <= self.hi:     # integrate only while unsaturated
            self.integral = integral
        self.last = min(max(self.kp * error + self.integral, self.lo), self.hi)
        return self.last


@dataclass
class BabblingPlan:
    """Motor babbling on a rig of any layout: each babbled limb holds its setpoints in turn, and its PI
    output drives its coils (positive heats the ``+1`` side, negative the ``-1`` side).

    A new setpoint restarts the integral of a limb with coils on both sides: its signed command would
    otherwise have to unwind the last hold's integral (tens of seconds at ki) before the opposite coil
    could heat. A limb with coils on one side keeps it: the integral is the effort that holds the bend,
    and the next setpoint starts from it."""

    params: BabblingParams
    V_max: float
    dt_s: float
    layout: Layout = ONE_COIL
    limbs: list[str] = field(init=False)
    setpoints: dict[str, list[float]] = field(init=False)

    def __post_init__(self) -> None:
        p = self.params
        self.limbs = p.check_layout(self.layout)
        self.setpoints = p.setpoint_lists(self.limbs, self.layout)
        self._actuators = {limb.name: [(a.name, a.side) for a in self.layout.actuators if a.limb == limb.name]
                           for limb in self.layout.limbs}
        sides = {limb: self.layout.sides(limb) for limb in self.limbs}
        self._pi = {limb: _PI(p.kp, p.ki, -self.V_max if -1 in sides[limb] else 0.0,
                              self.V_max if 1 in sides[limb] else 0.0, self.dt_s) for limb in self.limbs}
        self._reset = {limb: len(sides[limb]) > 1 for limb in self.limbs}
        self._last_sp: dict[str, float] = {}
        self.angle_column = ANGLE_COLUMN[p.theta_source]          # the base column each limb's PI reads
        self._theta = {limb: self.layout.column(ANGLE_COLUMN[p.theta_source], limb) for limb in self.limbs}
        self._truth = {limb: self.layout.column("theta", limb) for limb in self.limbs}
        self.tracking = {limb: Tracking(p.theta_source, p.hold_s) for limb in self.limbs}
        self._last_hold = max(math.ceil(self.total_s / p.hold_s) - 1, 0)
        # what command() walks every tick, per babbled limb, and every actuator at rest
        self._rows = tuple((limb, self.setpoints[limb], self._pi[limb], self.tracking[limb], self._theta[limb],
                            self._truth[limb], self._actuators[limb], self._reset[limb]) for limb in self.limbs)
        self._off = {a.name: 0.0 for a in self.layout.actuators}
        self._total_s = self.total_s

    @property
    def total_s(self) -> float:
        return _duration(self.params.duration_s)

    def hold_index(self, t_s: float) -> int:
        """The hold under way at run time ``t_s``; the tick that ends the run stays in the last one."""
        return min(int(t_s // self.params.hold_s), self._last_hold)

    def setpoint_at(self, t_s: float, limb: str | None = None) -> float:
        """Limb ``limb``'s setpoint at run time ``t_s`` (None: the only babbled limb)."""
        if limb is None:
            (limb,) = self.limbs
        sps = self.setpoints[limb]
        return sps[self.hold_index(t_s) % len(sps)]

    def command(self, t_s: float, sample: Sample) -> Command:
        u = dict(self._off)
        sps: dict[str, float | None] = {}
        bias = self.params.bias_V if self.params.mode == "co_contraction" else None
        hold = min(int(t_s // self.params.hold_s), self._last_hold)
        for limb, sp_list, pi, tracking, c_theta, c_truth, actuators, reset in self._rows:
            sp = sp_list[hold % len(sp_list)]
            if self._last_sp.get(limb) != sp:
                if reset:
                    pi.integral = 0.0
                self._last_sp[limb] = sp
            theta = sample.get(c_theta)
            tracking.observe(t_s, sp, sample.get(c_truth), theta)
            c = pi(None if theta is None else sp - theta)
            for name, side in actuators:
                drive = max(side * c, 0.0)
                if bias is not None:
                    drive += bias
                u[name] = min(drive, self.V_max)
            sps[limb] = sp
        return Command(u, sps)

    def done(self, t_s: float) -> bool:
        return t_s >= self._total_s

    def summary(self) -> dict:
        return {"limbs": {limb: tr.summary() for limb, tr in self.tracking.items()}}

    def progress(self, t_s: float) -> dict:
        return {"elapsed_s": t_s, "total_s": self.total_s,
                "setpoints": {limb: self.setpoint_at(t_s, limb) for limb in self.limbs},
                "setpoint_index": self.hold_index(t_s)}
