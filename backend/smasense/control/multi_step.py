"""The control tick of a rig with several actuators: every check of the one-coil tick, per actuator.

Each actuator has its own :class:`~smasense.control.step.ControlStep` (its hard trip, readback checks,
current floor, resistance and temperature history), fed that actuator's V, i and T and its limb's
angle. What couples them is the safety rule of docs/contracts.md: **a fault or a blind reading on any coil
floors every coil of the rig on the tick that sees it**, and a supervisor bounds each actuator's own
command from its own thermocouple.

Column names follow the layout (:mod:`smasense.layout`): ``T.fwd``, ``u.limb0_rev``, ``theta.limb1``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Callable, NamedTuple, Protocol

from smasense.columns import Sample
from smasense.control.step import ControlStep, TickEstimator
from smasense.control.supervisor import Supervisor
from smasense.control.trip import HardTrip
from smasense.estimation.beam import PAPER_LIMB, f_sma_from_theta_deg
from smasense.rig.base import MultiReading, Reading, RigDescription

log = logging.getLogger(__name__)


class MultiCommand(NamedTuple):
    u_nom: dict[str, float]                  # V per actuator, before its supervisor
    setpoints: dict[str, float | None]       # deg per limb (None: the limb tracks no angle)


class MultiPlan(Protocol):
    """A run's commands for a rig with several actuators (every actuator and limb by name)."""

    def command(self, t_s: float, sample: Sample) -> MultiCommand: ...
    def done(self, t_s: float) -> bool: ...
    def progress(self, t_s: float) -> dict: ...


class MultiTickResult(NamedTuple):
    sample: Sample             # every layout column, without ``t``
    u: dict[str, float]        # the voltage to apply, per actuator
    fault: str | None          # the first actuator's fault, named ("limb0_fwd: over-temperature ...")
    blind: bool                # some coil's reading was missing: every coil is at its floor
    limiting: bool             # some supervisor lowered its actuator's command
    limited: tuple[str, ...]   # the actuators whose supervisor lowered the command
    cut: tuple[str, ...] = ()  # the limbs the contact reflex floored
    tripped: bool = False      # some coil read over the hard trip: every coil is off (0 V)


@dataclass
class MultiControlStep:
    description: RigDescription
    trip: HardTrip
    current_floor_A: float = 0.2
    steps: dict[str, ControlStep] = field(init=False)

    def __post_init__(self) -> None:
        layout = self.description.layout
        self.layout = layout
        self.steps = {a.name: ControlStep(self.description, self.trip, self.current_floor_A) for a in layout.actuators}
        self._limb_of = {a.name: a.limb for a in layout.actuators}
        col = layout.column
        self._cols = {a.name: {b: col(b, a.name) for b in ("V", "i", "R", "T", "u_nom", "u")} for a in layout.actuators}
        self._limb_cols = {limb.name: {b: col(b, limb.name) for b in ("theta", "F_ext", "F_sma", "setpoint", "bend",
                                                                      "theta_hat", "F_hat")}
                           for limb in layout.limbs}
        # F_sma = zeta sin^2(theta)/theta with each limb's own zeta when the rig states it (the simulator
        # does: the two-limb rig's 94 mm limbs are stiffer than the paper's), else the paper's limb
        zeta = self.description.details.get("zeta_N")
        self._zeta = {limb.name: float(zeta[limb.name]) if isinstance(zeta, dict) and limb.name in zeta
                      else PAPER_LIMB.zeta_N for limb in layout.limbs}
        self._columns = layout.columns()

    @property
    def estimator_errors(self) -> int:
        return sum(s.estimator_errors for s in self.steps.values())

    @property
    def blind_ticks(self) -> int:
        return max((s.blind_ticks for s in self.steps.values()), default=0)

    @property
    def floor_V(self) -> dict[str, float]:
        """Each actuator's floor voltage (the current floor across its own last trusted resistance)."""
        return {name: s.floor_V for name, s in self.steps.items()}

    def applied(self, t_s: float, u: dict[str, float]) -> None:
        """The voltages applied at ``t_s``, per actuator (see :meth:`ControlStep.applied`)."""
        for name, step in self.steps.items():
            step.applied(t_s, u.get(name, 0.0))

    def last_T(self, actuator: str) -> float | None:
        last = self.steps[actuator].last_T
        return last[0] if last else None

    def tick(self, reading: MultiReading, *, t_run_s: float | None, plan: MultiPlan | None = None,
             manual_V: dict[str, float] | None = None, supervisors: dict[str, Supervisor | None] | None = None,
             estimator: TickEstimator | None = None, hold: bool = False, angle: str = "theta",
             cut: Callable[[Sample], tuple[str, ...]] | None = None) -> MultiTickResult:
        """One tick of every actuator. ``angle``: the base column each limb's controller reads (``theta``,
        ``bend``, ``theta_hat``; a limb the plan gives a setpoint is blind without it); ``cut``: the limbs
        the contact reflex floors this tick."""
        sample, fault, blind = self.measure(reading, camera_needed=angle == "theta")
        if estimator is not None:
            try:
                estimator.apply(sample)
            except Exception:
                first = self.steps[next(iter(self.steps))]
                first.estimator_errors += 1
                if first.estimator_errors == 1:
                    log.exception("live estimator failed (further failures are counted, not logged)")
        cut_limbs = cut(sample) if cut is not None else ()
        manual_V = manual_V or {}
        if plan is not None and t_run_s is not None:
            u_nom, setpoints = plan.command(t_run_s, sample)
        else:
            u_nom, setpoints = {n: manual_V.get(n, 0.0) for n in self.steps}, {}
        if angle != "theta" and any(sp is not None and sample.get(self._limb_cols[limb][angle]) is None
                                    for limb, sp in setpoints.items()):
            blind = True                       # a limb under control without the angle it is controlled on
        safe = fault is not None or blind or hold
        supervisors = supervisors or {}
        u, limited = {}, []
        for name, step in self.steps.items():
            step.blind_ticks += blind
            nominal = u_nom.get(name, 0.0)
            u[name], lim = step.command(nominal, supervisor=supervisors.get(name),
                                        safe=safe or self._limb_of[name] in cut_limbs)
            sample[self._cols[name]["u_nom"]], sample[self._cols[name]["u"]] = nominal, u[name]
            if lim:
                limited.append(name)
        tripped = any(step.tripped for step in self.steps.values())
        if tripped:                            # over-temperature on any coil: every coil off, not floored
            for name in u:
                u[name] = sample[self._cols[name]["u"]] = 0.0
        self.applied(reading.t_s, u)
        for limb, cols in self._limb_cols.items():
            sample[cols["setpoint"]] = setpoints.get(limb)
        return MultiTickResult(sample, u, fault, blind, bool(limited), tuple(limited), tuple(cut_limbs), tripped)

    def measure(self, reading: MultiReading, *, camera_needed: bool = True) -> tuple[Sample, str | None, bool]:
        """Every layout column measured this tick, the first fault (named by its actuator), and
        whether any coil is blind."""
        values = reading.values
        sample: Sample = dict.fromkeys(c for c in self._columns if c != "t")
        fault, blind = None, False
        for limb, cols in self._limb_cols.items():
            theta = values.get(cols["theta"])
            sample[cols["theta"]], sample[cols["F_ext"]] = theta, values.get(cols["F_ext"])
            sample[cols["bend"]] = values.get(cols["bend"])
            sample[cols["F_sma"]] = f_sma_from_theta_deg(theta, self._zeta[limb]) if theta is not None else None
        for name, step in self.steps.items():
            c = self._cols[name]
            limb = self._limb_cols[self._limb_of[name]]
            one = Reading(reading.t_s, values.get(c["V"]), values.get(c["i"]), values.get(c["T"]),
                          values.get(limb["theta"]), values.get(limb["F_ext"]))
            s, f, b = step.measure(one, camera_needed=camera_needed)
            for base in ("V", "i", "R", "T"):
                sample[c[base]] = s[base]
            if f is not None and fault is None:
                fault = f"{name}: {f}"
            blind = blind or b
        return sample, fault, blind

