"""The control tick, one for every layout and for both the live session and batch simulation: measure,
estimate, check, command.

:meth:`ControlTick.tick` turns a rig reading into the tick's sample and the voltage to apply to each
actuator. The server's loop (:class:`~smasense.live.session.Session`) and ``smasense simulate``
(:func:`~smasense.control.batch.run_plan`) both call it, so the same seed and plan give the same
samples through either path, for one coil as for four.

Each actuator has its own :class:`~smasense.control.step.ActuatorStep` (its hard trip, readback checks,
current floor, resistance and temperature history), fed that actuator's V, i and T and its limb's
angle. What couples them is the safety rule of docs/contracts.md: **a fault or a blind reading on any
coil floors every coil of the rig on the tick that sees it**, an over-temperature on any coil turns
every coil off, and a supervisor bounds each actuator's own command from its own thermocouple.

Column names follow the layout (:mod:`smasense.layout`): bare for one coil (``T``, ``theta``),
``T.fwd``, ``u.limb0_rev``, ``theta.limb1`` with several.
"""

from __future__ import annotations

import logging
from typing import Callable, NamedTuple, Protocol

from smasense.beam import PAPER_LIMB, f_sma_from_theta_deg
from smasense.columns import Sample
from smasense.control.plans import Plan
from smasense.control.reflex import NO_CUT, Cut
from smasense.control.spikes import SpikeFilter
from smasense.control.step import ActuatorStep
from smasense.control.supervisor import Supervisor
from smasense.control.trip import HardTrip
from smasense.rig.base import Reading, RigDescription

log = logging.getLogger(__name__)

LIMB_COLUMNS = ("theta", "F_ext", "F_sma", "setpoint", "bend", "theta_hat", "F_hat")


class TickEstimator(Protocol):
    """What the tick asks of the live estimator: fill the estimated columns of a measured sample
    (``F_sma_hat``, ``F_hat``, ``contact``, ``theta_hat``) in place. May raise: the tick counts it and
    goes on."""

    def apply(self, sample: Sample) -> None: ...


class TickResult(NamedTuple):
    sample: Sample             # every layout column, without ``t``
    u: dict[str, float]        # the voltage to apply, per actuator
    fault: str | None          # why the run must abort (named by its actuator on a rig of several), or None
    blind: bool                # some coil's reading was missing: every coil is at its floor
    limiting: bool             # some supervisor lowered its actuator's command
    limited: tuple[str, ...]   # the actuators whose supervisor lowered the command
    cut: tuple[str, ...] = ()  # the limbs the contact reflex floored
    tripped: bool = False      # some coil read over the hard trip: every coil is off (0 V)
    retracting: tuple[str, ...] = ()   # the actuators a retracting reflex drove (their nominal its pulse)


class ControlTick:
    """The tick of a rig of any layout; one :class:`ActuatorStep` per actuator."""

    def __init__(self, description: RigDescription, trip: HardTrip, current_floor_A: float = 0.2) -> None:
        self.description, self.trip, self.current_floor_A = description, trip, current_floor_A
        layout = self.layout = description.layout
        self.steps = {a.name: ActuatorStep(description, trip, current_floor_A) for a in layout.actuators}
        self.estimator_errors = 0                  # ticks whose live estimate failed (the tick went on)
        self._limb_of = {a.name: a.limb for a in layout.actuators}
        col = layout.column
        self._cols = {a.name: {b: col(b, a.name) for b in ("V", "i", "R", "T", "u_nom", "u", "T_wire_hat", "T_wire")}
                      for a in layout.actuators}
        self._limb_cols = {limb.name: {b: col(b, limb.name) for b in LIMB_COLUMNS} for limb in layout.limbs}
        # F_sma = zeta sin^2(theta)/theta with each limb's own zeta when the rig states it (the simulator
        # does: the two-limb rig's 94 mm limbs are stiffer than the paper's), else the paper's limb
        zeta = description.details.get("zeta_N")
        self._zeta = {limb.name: float(zeta[limb.name]) if isinstance(zeta, dict) and limb.name in zeta
                      else PAPER_LIMB.zeta_N for limb in layout.limbs}
        self._columns = layout.columns()
        self._empty = dict.fromkeys(c for c in self._columns if c != "t")    # every tick's sample starts as this
        self._names = frozenset(self.steps), frozenset(self._limb_cols)     # what a plan may command
        # what measure() walks every tick, looked up once: each limb's columns and zeta, each actuator's
        # step and columns (and its limb's angle column)
        self._limb_rows = tuple((c["theta"], c["F_ext"], c["bend"], c["F_sma"], self._zeta[limb])
                                for limb, c in self._limb_cols.items())
        self._act_rows = tuple((name, step, self._cols[name]["V"], self._cols[name]["i"], self._cols[name]["R"],
                                self._cols[name]["T"], self._limb_cols[self._limb_of[name]]["theta"],
                                self._cols[name]["T_wire"])
                               for name, step in self.steps.items())
        # and what tick() walks: each actuator's step, limb, command columns and the thermocouple and wire-estimate
        # columns its two-node model reads and fills; each limb's setpoint column; whether names carry an actuator
        self._command_rows = tuple((name, step, self._limb_of[name], self._cols[name]["u_nom"], self._cols[name]["u"],
                                    self._cols[name]["T"], self._cols[name]["T_wire_hat"])
                                   for name, step in self.steps.items())
        self._several = len(self._act_rows) > 1
        self._setpoint_rows = tuple((limb, c["setpoint"]) for limb, c in self._limb_cols.items())
        # each limb's camera angle, its lone outlier frames dropped before the beam model and the estimators
        self.spikes = {limb: SpikeFilter() for limb in self._limb_cols}
        self._spike_rows = tuple((c["theta"], self.spikes[limb]) for limb, c in self._limb_cols.items())

    @property
    def blind_ticks(self) -> int:
        return max((s.blind_ticks for s in self.steps.values()), default=0)

    @property
    def floor_V(self) -> dict[str, float]:
        """Each actuator's floor voltage (the current floor across its own last trusted resistance)."""
        return {name: s.floor_V for name, s in self.steps.items()}

    def applied(self, t_s: float, u: dict[str, float]) -> None:
        """The voltages applied at ``t_s``, per actuator (see :meth:`ActuatorStep.applied`)."""
        for name, step, *_ in self._command_rows:
            step.applied(t_s, u.get(name, 0.0))

    def last_T(self, actuator: str) -> float | None:
        last = self.steps[actuator].last_T
        return last[0] if last else None

    def tick(self, reading: Reading, *, t_run_s: float | None, plan: Plan | None = None,
             manual_V: dict[str, float] | None = None, supervisors: dict[str, Supervisor] | None = None,
             estimator: TickEstimator | None = None, hold: bool = False, off: bool = False, angle: str = "theta",
             cut: Callable[[Sample], Cut] | None = None) -> TickResult:
        """One tick of every actuator: the sample, each actuator's command, and why to abort (or None).

        With a ``plan`` and a run time ``t_run_s`` the plan gives the nominal commands; otherwise the
        operator's ``manual_V`` (an actuator not in it: 0 V). ``hold`` (an emergency stop, a latched
        fault) puts every output at its floor, as does a fault or a blind tick; ``off`` (the session's
        interlock holds the output off) and an over-temperature on this tick put every output at 0 V.
        ``angle`` is the base column each limb's controller reads (``theta``, ``bend`` or ``theta_hat``):
        the camera is required only when it is ``theta``, and a limb the plan gives a setpoint is blind
        without it.
        ``cut`` (the contact reflex) names the limbs to floor this tick, after the estimate and before
        the command, and the actuators a retraction drives instead (their nominal its pulse's voltage,
        through their supervisor and floor like any command; a fault, a blind tick or a hold floors them too)."""
        sample, fault, blind = self.measure(reading, camera_needed=angle == "theta")
        if reading.fault is not None and fault is None:
            fault = reading.fault
        if estimator is not None:
            try:
                estimator.apply(sample)
            except Exception:                      # a bad model never stops the loop; it is counted
                self.estimator_errors += 1
                if self.estimator_errors == 1:
                    log.exception("live estimator failed (further failures are counted, not logged)")
        reflex = cut(sample) if cut is not None else NO_CUT
        cut_limbs, drive = reflex.limbs, reflex.drive or {}
        if plan is not None and t_run_s is not None:
            u_nom, setpoints = plan.command(t_run_s, sample)
            self._check_names(u_nom, setpoints)
        else:
            u_nom, setpoints = manual_V or {}, {}
        if angle != "theta" and any(sp is not None and sample.get(self._limb_cols[limb][angle]) is None
                                    for limb, sp in setpoints.items()):
            blind = True                       # a limb under control without the angle it is controlled on
        safe = fault is not None or blind or hold
        supervisors = supervisors or {}
        u, limited, tripped = {}, [], False
        for name, step, limb, c_u_nom, c_u, c_T, c_hat in self._command_rows:
            sup = supervisors.get(name)
            estimate = sup.wire if sup is not None else None
            if estimate is not None or step.wire is not None:   # the wire's estimate, where a two-node model is
                T = sample[c_T]                                 # active: before the command, which may guard it
                sample[c_hat] = step.estimate_wire(estimate, None if T is None else float(T))
            step.blind_ticks += blind
            pulled = name in drive if drive else False
            nominal = drive[name] if pulled else u_nom.get(name, 0.0)
            u[name], lim = step.command(nominal, supervisor=sup,
                                        safe=safe or (limb in cut_limbs and not pulled if cut_limbs else False))
            sample[c_u_nom], sample[c_u] = nominal, u[name]
            if lim:
                limited.append(name)
            tripped = tripped or step.tripped
        if tripped or off:                     # over-temperature on any coil: every coil off, not floored
            for name, _, _, _, c_u, _, _ in self._command_rows:
                u[name] = sample[c_u] = 0.0
        self.applied(reading.t_s, u)
        for limb, c_setpoint in self._setpoint_rows:
            sample[c_setpoint] = setpoints.get(limb)
        return TickResult(sample, u, fault, blind, bool(limited), tuple(limited), tuple(cut_limbs), tripped,
                          tuple(drive))

    def _check_names(self, u_nom: dict[str, float], setpoints: dict[str, float | None]) -> None:
        """A plan that names an actuator or limb this rig does not have is a plan for another rig."""
        actuators, limbs = self._names
        if u_nom.keys() <= actuators and setpoints.keys() <= limbs:
            return
        unknown = (u_nom.keys() - actuators) | (setpoints.keys() - limbs)
        if unknown:
            raise ValueError(f"the plan commands {sorted(unknown)}, which this rig's layout does not have "
                             f"(actuators {list(self.steps)}, limbs {list(self._limb_cols)})")

    def measure(
        self, reading: Reading, *, camera_needed: bool = True
    ) -> tuple[Sample, str | None, bool]:
        """Every layout column measured this tick, the first fault (named by its actuator on a rig of
        several), and whether any coil is blind."""
        values, t = reading.values, reading.t_s
        if self._spike_rows:
            values = dict(values)
            for c_theta, spikes in self._spike_rows:
                if c_theta in values:
                    values[c_theta] = spikes(values[c_theta])
        get = values.get
        sample: Sample = dict(self._empty)
        fault, blind = None, False
        for c_theta, c_F, c_bend, c_F_sma, zeta in self._limb_rows:
            theta = get(c_theta)
            sample[c_theta], sample[c_F], sample[c_bend] = theta, get(c_F), get(c_bend)
            sample[c_F_sma] = f_sma_from_theta_deg(theta, zeta) if theta is not None else None
        several = self._several
        for name, step, c_V, c_i, c_R, c_T, c_theta, c_T_wire in self._act_rows:
            (V, i, R, T), f, b = step.measure(t, get(c_V), get(c_i), get(c_T), get(c_theta),
                                              camera_needed=camera_needed)
            sample[c_V], sample[c_i], sample[c_R], sample[c_T], sample[c_T_wire] = V, i, R, T, get(c_T_wire)
            if f is not None and fault is None:
                fault = f"{name}: {f}" if several else f
            blind = blind or b
        return sample, fault, blind
