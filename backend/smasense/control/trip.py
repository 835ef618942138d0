"""The hard trip: trusts no model. The output goes off when the thermocouple says too hot, and to the
floor when it says nothing for too long or something physically implausible."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class HardTrip:
    trip_C: float = 160.0
    stale_s: float = 1.0            # no thermocouple reading for this long trips
    plausible_C: tuple[float, float] = (-20.0, 400.0)
    max_jump_C: float = 40.0        # between consecutive readings: a broken junction, not physics

    def over(self, T_C: float | None) -> bool:
        """The reading is over the trip: the output goes off (0 V), not to the floor, and stays off until
        the operator acts (the session's interlock latches it)."""
        return T_C is not None and T_C > self.trip_C

    def check(self, T_C: float | None, t_s: float, last_T_C: float | None, last_T_t_s: float | None) -> str | None:
        """The reason to trip, or ``None``. ``last_*``: the previous valid reading and its time."""
        if T_C is None:
            if last_T_t_s is not None and t_s - last_T_t_s > self.stale_s:
                return f"thermocouple silent for over {self.stale_s} s"      # stable text: one fault, not one a tick
            if last_T_t_s is None and t_s > self.stale_s:
                return "no thermocouple reading since start"
            return None
        lo, hi = self.plausible_C
        if not lo <= T_C <= hi:
            return f"implausible thermocouple reading {T_C:.1f} degC"
        if last_T_C is not None and abs(T_C - last_T_C) > self.max_jump_C:
            return f"thermocouple jumped {T_C - last_T_C:+.1f} degC in one tick"
        if T_C > self.trip_C:
            return f"over-temperature: {T_C:.1f} degC above the {self.trip_C:.1f} degC trip"
        return None


@dataclass(frozen=True)
class ReadbackChecks:
    """What the supply's readback and the camera must look like for a tick to be trusted.

    A tick missing a reading the loop needs (T, V and i, the angle when the rig has a camera) is
    *blind*: its output goes to the floor, whatever was asked. Blind for longer than ``stale_s``,
    or a readback that cannot be right (resistance out of band, current frozen while the voltage
    moves), is a fault: the run aborts.
    """

    stale_s: float = 1.0
    R_band: tuple[float, float] = (0.5, 2.0)     # times the rig's nominal resistance
    stuck_min_dV_V: float = 0.1                  # a voltage step this large (and 10 %) must move the current

    open_circuit_V: float = 0.1                  # this much across the wire must drive a measurable current

    def resistance(self, V: float, i: float, R_ohm: float | None, R_nominal_ohm: float) -> str | None:
        if V < self.open_circuit_V:        # output (nearly) off: V/i is readback noise
            return None
        if R_ohm is None:
            return f"no current at {V:.3f} V: wire open or current readback stuck at {i:.4f} A"
        lo, hi = self.R_band
        if not lo * R_nominal_ohm <= R_ohm <= hi * R_nominal_ohm:
            return (
                f"resistance readback {R_ohm:.3f} ohm outside {lo * R_nominal_ohm:.2f}..{hi * R_nominal_ohm:.2f} ohm "
                f"(supply readback wrong)"
            )
        return None

    def stuck_current(self, V: float | None, i: float | None, last_V: float | None, last_i: float | None) -> str | None:
        if V is None or i is None or last_V is None or last_i is None:
            return None
        if abs(V - last_V) >= max(self.stuck_min_dV_V, 0.1 * abs(last_V)) and i == last_i:
            return f"current readback stuck at {i:.4f} A while the voltage moved {last_V:.3f} -> {V:.3f} V"
        return None

    contradiction_V: float = 0.1                 # the readback may miss the command by this (and 5 %) ...
    command_lag_s: float = 0.5                   # ... against any command of this long before the reading

    def contradicts(self, V: float, i: float, commands, t_s: float, I_max_A: float | None) -> bool:
        """The voltage readback is none of the commands of the last ``command_lag_s`` (``commands``:
        recent ``(t, u)``, oldest first), beyond the tolerance; a supply at its current limit may read
        below the command. The common case first, at once: the readback is the last command."""
        if not commands:
            return False
        last = commands[-1][1]
        if abs(V - last) <= max(self.contradiction_V, 0.05 * last):
            return False
        recent = [u for t, u in commands if t >= t_s - self.command_lag_s]
        before = [u for t, u in commands if t < t_s - self.command_lag_s]
        if before:
            recent.append(before[-1])           # the command still in force when the window opened
        if not recent:
            return False
        lo, hi = min(recent), max(recent)
        tol = max(self.contradiction_V, 0.05 * hi)
        if V > hi + tol:
            return True
        if V < lo - tol:
            return not (I_max_A is not None and i >= 0.95 * I_max_A)
        return False

    def silent(self, what: str, t_s: float, last_t_s: float | None) -> str | None:
        if last_t_s is not None and t_s - last_t_s > self.stale_s:
            return f"{what} silent for over {self.stale_s} s"
        return None
