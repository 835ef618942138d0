"""The hard trip: trusts no model. Output goes to the floor when the thermocouple says too hot,
says nothing for too long, or says something physically implausible."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class HardTrip:
    trip_C: float = 160.0
    stale_s: float = 1.0            # no thermocouple reading for this long trips
    plausible_C: tuple[float, float] = (-20.0, 400.0)
    max_jump_C: float = 40.0        # between consecutive readings: a broken junction, not physics

    def check(self, T_C: float | None, t_s: float, last_T_C: float | None, last_T_t_s: float | None) -> str | None:
        """The reason to trip, or ``None``. ``last_*``: the previous valid reading and its time."""
        if T_C is None:
            if last_T_t_s is not None and t_s - last_T_t_s > self.stale_s:
                return f"thermocouple silent for {t_s - last_T_t_s:.2f} s (limit {self.stale_s} s)"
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
