"""Motor babbling on a rig of any layout: one PI per limb, its signed command mapped to the limb's coils (the
group's scheme for a pair, docs/contracts.md "Rigs with several actuators"; one coil is the layout of one).

A limb's PI output ``c`` (V, signed) heats its ``+1`` actuator when positive and its ``-1`` actuator
when negative; ``co_contraction`` adds a bias to both, so both coils stay warm and the limb stiffens
(docs/physics.md 10, phenomenon 21). Every actuator's command then passes its own supervisor in the tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from smasense import limits
from smasense.columns import Sample
from smasense.control.plans import BabblingParams, Command, InlineThermalModel
from smasense.control.tracking import ANGLE_COLUMN, ThetaSource, Tracking
from smasense.errors import ParamError
from smasense.layout import ONE_COIL, Layout

MAX_ANGLE_DEG = 80.0


class LimbBabblingParams(BaseModel):
    """Babbling on a rig with several actuators: signed setpoints per limb, one PI per limb."""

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
    gamma: float = Field(0.8, gt=0.0, le=1.0)
    lead_s: float = Field(0.0, ge=0.0, le=60.0)
    thermal_model: InlineThermalModel | None = Field(None, description="one model for every actuator, given directly")
    thermal_model_ids: dict[str, limits.RecordId] | None = Field(
        None, max_length=64, description="a thermal model per actuator; default: each actuator's active supervisor, "
        "else its latest thermal model")
    setpoints: (dict[str, Annotated[list[float], Field(max_length=limits.MAX_SETPOINTS)]]
                | Annotated[list[float], Field(max_length=limits.MAX_SETPOINTS)] | None) = Field(
        None, description="deg per limb, signed ({\"limb0\": [...]}); on a rig of one limb (the pair) a list "
        "is that limb's; overrides setpoint_range")
    setpoint_range: tuple[float, float] = Field((-30.0, 30.0), description="deg, [lo, hi], signed")
    n_setpoints: int = Field(10, ge=1, le=limits.MAX_SETPOINTS)
    hold_s: float = Field(60.0, gt=0.5, le=3600.0)
    duration_s: float | None = Field(None, gt=0.0, le=limits.MAX_RUN_S)
    seed: int = Field(0, ge=0, le=limits.MAX_SEED)
    kp: float = Field(0.04, ge=0.0, le=10.0, description="V/deg")
    ki: float = Field(0.004, ge=0.0, le=10.0, description="V/(deg s)")
    theta_source: ThetaSource = Field("camera", description="each limb's angle for its PI: camera (theta.<limb>), "
                                      "bend (bend.<limb>) or estimate (theta_hat.<limb>, its pose model's)")

    @field_validator("setpoints")
    @classmethod
    def _setpoints(cls, v):
        if v is None:
            return v
        if isinstance(v, dict) and len(v) > 16:
            raise ValueError("setpoints: at most 16 limbs")
        for limb, sps in (v.items() if isinstance(v, dict) else [("", v)]):
            if not sps or len(sps) > limits.MAX_SETPOINTS or any(
                    not math.isfinite(x) or abs(x) > MAX_ANGLE_DEG for x in sps):
                where = f"[{limb}]" if limb else ""
                raise ValueError(f"setpoints{where} must be 1..{limits.MAX_SETPOINTS} angles within "
                                 f"+-{MAX_ANGLE_DEG:g} deg")
        return v

    @field_validator("setpoint_range")
    @classmethod
    def _range(cls, r):
        lo, hi = r
        if not lo < hi or lo < -MAX_ANGLE_DEG or hi > MAX_ANGLE_DEG:
            raise ValueError(f"setpoint_range must be [lo, hi] with lo < hi within +-{MAX_ANGLE_DEG:g} deg")
        return r

    @model_validator(mode="after")
    def _duration(self):
        if self.duration_s is None:
            sets = self.setpoints.values() if isinstance(self.setpoints, dict) else [self.setpoints or []]
            n = max((len(s) for s in sets), default=0) if self.setpoints else self.n_setpoints
            if n * self.hold_s > limits.MAX_RUN_S:
                raise ValueError(
                    f"setpoints x hold_s = {n * self.hold_s:g} s: a run lasts at most {limits.MAX_RUN_S:g} s"
                )
            self.duration_s = n * self.hold_s
        if self.thermal_model is not None and self.thermal_model_ids:
            raise ValueError("give thermal_model or thermal_model_ids, not both")
        return self

    def check_layout(self, layout: Layout) -> list[str]:
        """The limbs to babble, checked against the rig (ValueError naming the unknown ones)."""
        names = [limb.name for limb in layout.limbs]
        limbs = self.limbs or names
        if isinstance(self.setpoints, list):       # a list names no limb: it is the one limb's, if one fits
            if len(limbs) != 1:
                raise ParamError("params.setpoints", f"this run babbles {len(limbs)} limbs {limbs}: give setpoints "
                                 f"per limb, {{\"{limbs[0]}\": [...]}}")
            self.setpoints = {limbs[0]: self.setpoints}
        unknown = [x for x in limbs + list((self.setpoints or {}).keys()) if x not in names]
        if unknown:
            raise ValueError(f"no limb {unknown[0]!r}; this rig has {names}")
        acts = [a.name for a in layout.actuators]
        bad = [a for a in (self.thermal_model_ids or {}) if a not in acts]
        if bad:
            raise ValueError(f"no actuator {bad[0]!r}; this rig has {acts}")
        return limbs

    def setpoint_lists(self, limbs: list[str]) -> dict[str, list[float]]:
        out = {}
        for j, limb in enumerate(limbs):
            if isinstance(self.setpoints, dict) and limb in self.setpoints:
                out[limb] = list(self.setpoints[limb])
            else:
                lo, hi = self.setpoint_range
                rng = np.random.default_rng([self.seed, j])
                out[limb] = [float(x) for x in np.round(rng.uniform(lo, hi, self.n_setpoints), 2)]
        return out


def _duration(duration_s: float | None) -> float:
    if duration_s is None:                     # the parameters' validator sets it from the setpoints and holds
        raise ValueError("babbling parameters without a duration: build them through their model")
    return float(duration_s)


def limb_params(p: BabblingParams, limb: str) -> LimbBabblingParams:
    """The one-coil request (unsigned setpoints on the rig's one limb) as the babbling of that limb: the
    same setpoints (drawn as the one-coil request draws them), holds, gains and angle source."""
    return LimbBabblingParams(setpoints={limb: p.setpoint_list()}, hold_s=p.hold_s, duration_s=p.duration_s,
                              seed=p.seed, kp=p.kp, ki=p.ki, T_max=p.T_max, gamma=p.gamma, lead_s=p.lead_s,
                              theta_source=p.theta_source)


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
    output drives its coils (positive heats the ``+1`` side, negative the ``-1`` side). ``params`` is the
    limbs' request, or the one-coil request (:class:`~smasense.control.plans.BabblingParams`) on the
    layout of one limb.

    A new setpoint restarts the integral of a limb with coils on both sides: its signed command would
    otherwise have to unwind the last hold's integral (tens of seconds at ki) before the opposite coil
    could heat. A limb with coils on one side keeps it: the integral is the effort that holds the bend,
    and the next setpoint starts from it."""

    params: LimbBabblingParams | BabblingParams
    V_max: float
    dt_s: float
    layout: Layout = ONE_COIL
    limbs: list[str] = field(init=False)
    setpoints: dict[str, list[float]] = field(init=False)

    def __post_init__(self) -> None:
        if isinstance(self.params, BabblingParams):
            if len(self.layout.limbs) != 1:
                raise ParamError("params.setpoints", f"this rig has {len(self.layout.limbs)} limbs: give setpoints "
                                 f"per limb, {{\"{self.layout.limbs[0].name}\": [...]}}")
            self.params = limb_params(self.params, self.layout.limbs[0].name)
        p = self.params
        self.limbs = p.check_layout(self.layout)
        self.setpoints = p.setpoint_lists(self.limbs)
        self._coils = {limb.name: [(a.name, a.side) for a in self.layout.actuators if a.limb == limb.name]
                       for limb in self.layout.limbs}
        sides = {limb: {side for _, side in coils} for limb, coils in self._coils.items()}
        self._pi = {limb: _PI(p.kp, p.ki, -self.V_max if -1 in sides[limb] else 0.0,
                              self.V_max if 1 in sides[limb] else 0.0, self.dt_s) for limb in self.limbs}
        self._reset = {limb: len(sides[limb]) > 1 for limb in self.limbs}
        self._last_sp: dict[str, float] = {}
        self.angle_column = ANGLE_COLUMN[p.theta_source]          # the base column each limb's PI reads
        self._theta = {limb: self.layout.column(ANGLE_COLUMN[p.theta_source], limb) for limb in self.limbs}
        self._truth = {limb: self.layout.column("theta", limb) for limb in self.limbs}
        self.tracking = {limb: Tracking(p.theta_source, p.hold_s) for limb in self.limbs}
        self._last_hold = max(math.ceil(self.total_s / p.hold_s) - 1, 0)

    @property
    def lp(self) -> LimbBabblingParams:
        assert isinstance(self.params, LimbBabblingParams)        # converted at construction
        return self.params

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
        u = {a.name: 0.0 for a in self.layout.actuators}
        sps: dict[str, float | None] = {}
        p = self.lp
        for limb in self.limbs:
            sp = self.setpoint_at(t_s, limb)
            if self._last_sp.get(limb) != sp:
                if self._reset[limb]:
                    self._pi[limb].integral = 0.0
                self._last_sp[limb] = sp
            theta = sample.get(self._theta[limb])
            self.tracking[limb].observe(t_s, sp, sample.get(self._truth[limb]), theta)
            c = self._pi[limb](None if theta is None else sp - theta)
            for name, side in self._coils[limb]:
                drive = max(side * c, 0.0)
                if p.mode == "co_contraction":
                    drive += p.bias_V
                u[name] = min(drive, self.V_max)
            sps[limb] = sp
        return Command(u, sps)

    def done(self, t_s: float) -> bool:
        return t_s >= self.total_s

    def summary(self) -> dict:
        return {"limbs": {limb: tr.summary() for limb, tr in self.tracking.items()}}

    def progress(self, t_s: float) -> dict:
        return {"elapsed_s": t_s, "total_s": self.total_s,
                "setpoints": {limb: self.setpoint_at(t_s, limb) for limb in self.limbs},
                "setpoint_index": self.hold_index(t_s)}
