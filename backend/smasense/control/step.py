"""The control tick, one function for the live session and batch simulation: measure, estimate,
check, command.

:meth:`ControlStep.tick` turns a rig reading into the tick's sample and the command to apply. The
server's loop (:class:`~smasense.session.Session`) and ``smasense simulate``
(:func:`~smasense.simulate.run_plan`) both call it, so the same seed and plan give the same samples
through either path.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

from ..columns import COLUMNS, Sample
from ..estimation.beam import f_sma_from_theta_deg
from ..rig.base import Reading, RigDescription
from .supervisor import Supervisor
from .trip import HardTrip

log = logging.getLogger(__name__)


@dataclass
class ControlStep:
    description: RigDescription
    trip: HardTrip
    current_floor_A: float = 0.2
    last_T: tuple[float, float] | None = None    # (T, t) of the last valid thermocouple reading
    last_R: float | None = None
    estimator_errors: int = 0                     # ticks whose live estimate failed (the tick went on)

    def tick(self, reading: Reading, *, t_run_s: float | None, plan: Any = None, manual_V: float = 0.0,
             supervisor: Supervisor | None = None, estimator: Any = None,
             hold: bool = False) -> tuple[Sample, float, str | None]:
        """One control tick: the sample (without ``t``), the command to apply, and a hard-trip reason.

        With a ``plan`` and a run time ``t_run_s`` the plan gives the nominal command; otherwise
        the operator's ``manual_V``. ``hold`` (an emergency stop) puts the output at the floor.
        """
        sample, trip = self.measure(reading)
        if estimator is not None:
            try:
                estimator.apply(sample)
            except Exception:                      # a bad model never stops the loop; it is counted
                self.estimator_errors += 1
                if self.estimator_errors == 1:
                    log.exception("live estimator failed (further failures are counted, not logged)")
        setpoint = None
        if plan is not None and t_run_s is not None:
            u_nom, setpoint = plan.command(t_run_s, sample)
        else:
            u_nom = manual_V
        u = self.command(u_nom, supervisor=supervisor, tripped=trip is not None or hold)
        sample["u_nom"], sample["u"], sample["setpoint"] = u_nom, u, setpoint
        return sample, u, trip

    def measure(self, reading: Reading) -> tuple[Sample, str | None]:
        """The sample's measured columns, and the hard trip's reason to trip (or None)."""
        V, i = reading.V_V, reading.i_A
        R = V / i if V is not None and i is not None and i > 1e-3 else None
        if R is not None and math.isfinite(R):
            self.last_R = R
        reason = self.trip.check(reading.T_C, reading.t_s, *(self.last_T or (None, None)))
        if reading.T_C is not None and reason is None:
            self.last_T = (reading.T_C, reading.t_s)
        sample: Sample = dict.fromkeys(COLUMNS)
        sample.update(V=V, i=i, R=R, T=reading.T_C, theta=reading.theta_deg, F_ext=reading.F_ext_N)
        if reading.theta_deg is not None:
            sample["F_sma"] = f_sma_from_theta_deg(reading.theta_deg)
        return sample, reason

    @property
    def floor_V(self) -> float:
        """Voltage that keeps ``current_floor_A`` flowing (3 % margin for readback error)."""
        R = self.last_R or self.description.R_nominal_ohm
        return min(self.description.V_max_V, self.current_floor_A * R * 1.03)

    def command(self, u_nom: float, *, supervisor: Supervisor | None = None, tripped: bool = False) -> float:
        """The applied command: supervisor limit, current floor, rig maximum; the floor when tripped."""
        floor = self.floor_V
        if tripped or not math.isfinite(u_nom):
            return floor
        u = u_nom
        if supervisor is not None:
            T = self.last_T[0] if self.last_T else None
            u = floor if T is None else supervisor.limit(u_nom, T, floor)
        return min(max(u, floor), self.description.V_max_V)
