"""One actuator's part of the control tick (:class:`~smasense.control.tick.ControlTick`): its readings
checked, its resistance, its current floor, and its command through its supervisor.

An :class:`ActuatorStep` holds what the checks need of the past (the last trusted resistance and
temperature, the recent commands and readback) for one coil; the tick owns one per actuator of the
layout and couples them (a fault on one floors all).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass, field

from smasense.control.coupling import CouplingRule, CouplingWatch
from smasense.control.supervisor import Supervisor
from smasense.control.thermal import WireEstimate, WireObserver
from smasense.control.trip import HardTrip, ReadbackChecks
from smasense.rig.base import RigDescription
from smasense.safety import floor_V as safe_floor_V

log = logging.getLogger(__name__)


@dataclass
class ActuatorStep:
    description: RigDescription
    trip: HardTrip
    current_floor_A: float = 0.2
    checks: ReadbackChecks = field(default_factory=ReadbackChecks)
    last_T: tuple[float, float] | None = None    # (T, t) of the last valid thermocouple reading
    last_R: float | None = None                   # the last trusted resistance (in band): the floor's
    last_R_seen: float | None = None              # the last measured one, trusted or not
    last_Vi: tuple[float, float, float] | None = None   # (V, i, t) of the last supply readback
    last_theta_t: float | None = None
    first_t: float | None = None                  # the first reading's time: "silent since start"
    T_history: deque = field(default_factory=lambda: deque(maxlen=512))   # recent (t, T): the supervisor's lead
    slope_window_s: float = 0.5
    blind_ticks: int = 0                          # ticks commanded to the floor for a missing reading
    tripped: bool = False                         # this tick's thermocouple read over the hard trip
    commands: deque = field(default_factory=lambda: deque(maxlen=64))   # recent (t, u) applied
    contradicted_since: float | None = None       # the readback has contradicted the command since then
    wire: WireObserver | None = None              # the observer of its supervisor's two-node model, if any
    T_wire_hat: float | None = None               # its estimate of the wire's temperature this tick
    coupling: CouplingWatch | None = None         # the thermocouple against the resistance (control/coupling.py)

    def __post_init__(self) -> None:
        d = self.description
        if self.coupling is None:
            self.coupling = CouplingWatch(CouplingRule(A_s_C=d.A_s_C), d.V_max_V, d.R_nominal_ohm)

    def estimate_wire(self, estimate: WireEstimate | None, T: float | None) -> float | None:
        """This tick's estimate of the wire's temperature under ``estimate`` (None, no two-node model: none),
        from this tick's reading ``T`` (None: predicted only) and the command applied since the last tick,
        as the model's input (V, or V^2/R across the last trusted resistance). A new model starts a new
        observer, at rest at the reading."""
        if estimate is None:
            self.wire = self.T_wire_hat = None
            return None
        if self.wire is None or self.wire.estimate is not estimate:
            self.wire = WireObserver(estimate)
        u_prev = None
        if self.commands:
            V = self.commands[-1][1]
            u_prev = V if estimate.model.input == "V" else V * V / self.last_R if self.last_R else None
        self.T_wire_hat = self.wire.step(T, u_prev)
        return self.T_wire_hat

    def measure(self, t: float, V: float | None, i: float | None, T: float | None, theta: float | None, *,
                camera_needed: bool = True) -> tuple[tuple[float | None, ...], str | None, bool]:
        """This actuator's ``(V, i, R, T)``, the reason to abort (or None), and whether the
        tick is blind (``camera_needed`` False: the controller reads another angle, and a silent camera
        is only a gap in the ground truth). ``V``, ``i`` and ``T`` are this actuator's supply readback and
        thermocouple at rig time ``t``, ``theta`` its limb's camera angle (None: nothing usable)."""
        d, checks = self.description, self.checks
        if self.first_t is None:
            self.first_t = t
        R = V / i if V is not None and i is not None and i > 1e-3 else None
        if R is not None and not math.isfinite(R):
            R = None
        if R is not None and V is not None and V >= checks.open_circuit_V:
            self.last_R_seen = R
        fault = self.trip.check(T, t, *(self.last_T or (None, None)))
        self.tripped = self.trip.over(T)
        if T is not None and fault is None:
            self.last_T = (T, t)
            self.T_history.append((t, T))
        if V is None or i is None:
            fault = fault or checks.silent("supply readback", t, self.last_Vi[2] if self.last_Vi else self.first_t)
        else:
            last_V, last_i = self.last_Vi[:2] if self.last_Vi else (None, None)
            bad = (checks.stuck_current(V, i, last_V, last_i) or checks.resistance(V, i, R, d.R_nominal_ohm)
                   or self._contradiction(V, i, t))
            self.last_Vi = (V, i, t)
            if bad is None and R is not None:
                self.last_R = R               # the floor is computed from trusted readings only
                if T is not None and fault is None and self.coupling is not None:
                    bad = self.coupling.check(t, V, i, R, T)
            fault = fault or bad
        camera = d.has_camera and camera_needed
        if camera:
            if theta is None:
                fault = fault or checks.silent(
                    "camera", t, self.first_t if self.last_theta_t is None else self.last_theta_t
                )
            else:
                self.last_theta_t = t
        blind = (T is None or V is None or i is None or R is None
                 or (camera and theta is None))
        return (V, i, R, T), fault, blind

    def applied(self, t_s: float, u: float) -> None:
        """The command applied at ``t_s`` (the tick records its own; a caller that overrides it, as the
        session does while the output is off, records what it applied instead)."""
        commands = self.commands
        if commands and commands[-1][0] == t_s:
            commands.pop()
        commands.append((t_s, u))
        horizon = t_s - self.checks.command_lag_s          # keep the window and the command in force before it
        while len(commands) > 2 and commands[1][0] < horizon:
            commands.popleft()

    def _contradiction(self, V: float, i: float, t: float) -> str | None:
        """A fault once the voltage readback has contradicted every recent command for ``stale_s``: a
        supply that does not do what it is told (two entries for one channel, a stuck output)."""
        checks = self.checks
        if not checks.contradicts(V, i, self.commands, t, self.description.I_max_A):
            self.contradicted_since = None
            return None
        if self.contradicted_since is None:
            self.contradicted_since = t
        if t - self.contradicted_since < checks.stale_s:
            return None
        u = self.commands[-1][1]
        return (f"supply readback {V:.3f} V contradicts the commanded {u:.3f} V for over {checks.stale_s} s "
                f"(another program or entry driving this channel, or a stuck output)")

    def T_slope(self) -> float:
        """dT/dt (degC/s), least squares over the last ``slope_window_s`` of valid readings (0 if too few)."""
        h = self.T_history
        if len(h) < 3:
            return 0.0
        t_end = h[-1][0]
        pts = [(t, T) for t, T in h if t_end - t <= self.slope_window_s]
        n = len(pts)
        if n < 3:
            return 0.0
        mt = sum(t for t, _ in pts) / n
        mT = sum(T for _, T in pts) / n
        sxx = sum((t - mt) ** 2 for t, _ in pts)
        return sum((t - mt) * (T - mT) for t, T in pts) / sxx if sxx > 0 else 0.0

    @property
    def floor_V(self) -> float:
        """Voltage that keeps ``current_floor_A`` flowing (3 % margin for readback error), across the
        last trusted resistance; before one, the lower of the nominal and the last measured one (a wrong
        nominal or readback can only lower the floor). Never over the cap of :mod:`smasense.safety`."""
        d = self.description
        R = self.last_R
        if R is None:
            R = d.R_nominal_ohm if self.last_R_seen is None else min(d.R_nominal_ohm, self.last_R_seen)
        return safe_floor_V(self.current_floor_A, R, d.V_max_V)

    def command(self, u_nom: float, *, supervisor: Supervisor | None = None, safe: bool = False) -> tuple[float, bool]:
        """The applied command and whether the supervisor limited it: supervisor, current floor,
        rig maximum; the floor when ``safe`` is asked for or the command is not a number."""
        floor = self.floor_V
        if safe or not math.isfinite(u_nom):
            return floor, False
        u = u_nom
        if supervisor is not None:
            if supervisor.guard == "wire":
                T = self.T_wire_hat          # the tick estimated it before the command (estimate_wire)
            else:
                T = self.last_T[0] if self.last_T else None
                if T is not None and supervisor.lead_s > 0.0:
                    T += supervisor.lead_s * max(0.0, self.T_slope())
            u = floor if T is None else supervisor.limit(u_nom, T, floor, self.last_R)
        u = min(max(u, floor), self.description.V_max_V)
        return u, u < min(max(u_nom, floor), self.description.V_max_V) - 1e-12
