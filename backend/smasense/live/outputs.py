"""What the operator commands of a session's outputs, from any thread, for the loop to read at its next tick:
the manual voltage per actuator, each actuator's active thermal supervisor, and the armed contact reflexes.

Each is replaced whole (a new dict), never changed in place, so the loop reads a consistent value without
a lock; the reflexes' hand-over to the loop (disarmed arms whose firings are still to report) takes the
session's run lock.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from functools import partial
from typing import Callable

from smasense.columns import Sample
from smasense.control.reflex import Cut, Reflex, ReflexArm, arm_for, decide_all
from smasense.control.supervisor import Supervisor
from smasense.errors import CommandRejected, ControlConflict, ParamError
from smasense.live.interlock import Interlock
from smasense.live.runs import MANUAL_KINDS, ActiveRun
from smasense.rig.base import RigDescription


@dataclass
class ActiveSupervisor:
    """The loop's supervisor outside runs that bring their own: a thermal model, T_max and gamma."""

    supervisor: Supervisor
    thermal_model_id: int

    def describe(self) -> dict:
        return {"thermal_model_id": self.thermal_model_id, **self.supervisor.describe()}


class OperatorCommands:
    """The operator's commands for a rig described by ``description``; ``active_run`` gives the run in
    progress (a run whose plan commands the rig refuses manual voltages)."""

    def __init__(self, description: RigDescription, interlock: Interlock, lock: threading.Lock,
                 active_run: Callable[[], ActiveRun | None]) -> None:
        self.description, self.interlock, self._lock, self._active_run = description, interlock, lock, active_run
        layout = description.layout
        self.actuators = [a.name for a in layout.actuators]
        self.limbs = [limb.name for limb in layout.limbs]
        self.manual_V: dict[str, float] = self.no_output()       # the operator's command, per actuator
        self.supervisors: dict[str, ActiveSupervisor] = {}       # each actuator's active supervisor
        self.reflexes: dict[str, ReflexArm] = {}    # armed contact reflexes by limb (POST /api/reflex)
        self._retired: list[tuple[str, ReflexArm]] = []   # disarmed or replaced: their firings still to report

    def no_output(self) -> dict[str, float]:
        return dict.fromkeys(self.actuators, 0.0)

    def drop(self) -> dict[str, float]:
        """The manual voltage back to nothing (every actuator at its floor); returns what it was."""
        dropped, self.manual_V = self.manual_V, self.no_output()
        return dropped

    # --- the manual voltage -------------------------------------------------------------------------
    def command_duty(self, duty: float | dict[str, float]) -> dict[str, float]:
        """The operator's output as PWM duty (0..1), on a board rig (docs/firmware.md): each duty as the
        voltage of the same mean power from the board's supply, ``V = V_s sqrt(d)``, then as
        :meth:`command_voltage`. Returns the duty in force per actuator."""
        V_s = self.description.details.get("supply_V")
        if V_s is None:
            raise CommandRejected("this rig's coils are on supplies: command a voltage ({\"voltage\": 1.5})")
        wanted = duty if isinstance(duty, dict) else (
            {self.actuators[0]: duty} if len(self.actuators) == 1 else None)
        if wanted is None:
            raise CommandRejected(f"this rig has {len(self.actuators)} actuators: give a duty per name "
                                  f"({self.actuators})")
        for name, d in wanted.items():
            if not isinstance(d, (int, float)) or not math.isfinite(d) or not 0.0 <= d <= 1.0:
                raise CommandRejected(f"{name}: duty must be within 0..1")
        cap = float(self.description.details.get("duty_cap", 1.0))
        over = {n: d for n, d in wanted.items() if d > cap + 1e-9}
        if over:
            raise CommandRejected(f"duty {over} above the board's cap {cap:g}")
        volts = self.command_voltage({n: min(V_s * math.sqrt(d), self.description.V_max_V) for n, d in wanted.items()})
        return {n: round((v / V_s) ** 2, 6) for n, v in volts.items()}

    def command_voltage(self, voltage_V: float | dict[str, float]) -> dict[str, float]:
        """The operator's output: a voltage per named actuator (the others keep their command), or one
        number where the rig has one actuator. Checked whole before anything changes; returns the command
        in force, per actuator."""
        d, names = self.description, self.actuators
        if isinstance(voltage_V, dict):
            if not voltage_V:
                raise CommandRejected(f"name at least one actuator and its voltage ({names})")
            wanted = voltage_V
        elif len(names) > 1:
            raise CommandRejected(f"this rig has {len(names)} actuators: give a voltage per name, "
                                  f"{{\"voltage\": {{\"{names[0]}\": 1.5}}}} ({names})")
        else:
            wanted = {names[0]: voltage_V}
        for name, v in wanted.items():
            if name not in names:
                raise CommandRejected(f"no actuator {name!r}; this rig has {names}")
            if not isinstance(v, (int, float)) or not math.isfinite(v) or not d.V_min_V <= v <= d.V_max_V:
                raise CommandRejected(f"{name}: voltage must be within the rig's limits {d.V_min_V}..{d.V_max_V} V")
        run = self._active_run()
        if run is not None and run.kind not in MANUAL_KINDS:
            raise ControlConflict(f"run {run.id} ({run.kind}) commands the rig; stop it first")
        self.manual_V = {**self.manual_V, **{k: float(v) for k, v in wanted.items()}}
        self.interlock.operator_acts()
        return self.manual_V

    # --- supervisors ----------------------------------------------------------------------------------
    def set_supervisor(self, active: ActiveSupervisor | None, actuator: str | None = None) -> None:
        """Make ``active`` the loop's supervisor (None releases it) of ``actuator`` (None: the rig's one
        actuator); takes effect at the next tick."""
        if actuator is None:
            if len(self.actuators) > 1:
                raise CommandRejected(f"this rig has {len(self.actuators)} actuators: name the one to supervise")
            actuator = self.actuators[0]
        if actuator not in self.actuators:
            raise CommandRejected(f"no actuator {actuator!r}; this rig has {self.actuators}")
        if active is None:
            self.supervisors = {k: v for k, v in self.supervisors.items() if k != actuator}
        else:
            self.supervisors = {**self.supervisors, actuator: active}

    # --- the contact reflex ---------------------------------------------------------------------------
    def arm_reflex(self, reflex: Reflex) -> dict:
        """Arm (or re-arm with a new limit) the contact reflex of ``reflex.limb``; from the next tick."""
        layout = self.description.layout
        if reflex.limb not in self.limbs:
            raise CommandRejected(f"no limb {reflex.limb!r}; this rig has {self.limbs}")
        if reflex.retract and layout.sides(reflex.limb) != {1, -1}:
            raise ParamError("retract", f"limb {reflex.limb!r} has coils on one side only: no coil can pull it back")
        if reflex.retract and reflex.retract_V > self.description.V_max_V:
            raise ParamError("retract_V", f"{reflex.retract_V:g} V is over the supply's {self.description.V_max_V:g} V")
        arm = arm_for(reflex, layout)
        with self._lock:
            old = self.reflexes.get(reflex.limb)
            if old is not None:
                self._retired = [*self._retired, (reflex.limb, old)]
            self.reflexes = {**self.reflexes, reflex.limb: arm}
        return self.reflex_state()

    def release_reflex(self, limb: str | None = None) -> dict:
        """Disarm one limb's reflex (None: every limb's); a cut limb is heated again from the next tick.
        Its firings, an open one included, are still annotated on their runs by the loop."""
        with self._lock:
            gone = [(k, v) for k, v in self.reflexes.items() if limb is None or k == limb]
            self._retired = [*self._retired, *gone]
            self.reflexes = {k: v for k, v in self.reflexes.items() if (k, v) not in gone}
        return self.reflex_state()

    def reflex_state(self) -> dict:
        return {"armed": {limb: arm.public() for limb, arm in self.reflexes.items()}, "limbs": list(self.limbs)}

    @property
    def has_retired(self) -> bool:
        return bool(self._retired)

    def take_retired(self) -> list[tuple[str, ReflexArm]]:
        """The loop's hand-over of disarmed reflexes: each closed (its open firing ended) once."""
        with self._lock:
            retired, self._retired = self._retired, []
        for _, arm in retired:
            arm.close()
        return retired

    @staticmethod
    def reflex_cut(reflexes: dict[str, ReflexArm], t_s: float) -> Callable[[Sample], Cut] | None:
        """The tick's ``cut`` callable: each armed limb's decision on this tick's sample."""
        if not reflexes:
            return None
        return partial(decide_all, reflexes, t_s)
