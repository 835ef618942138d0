"""The thermocouple checked against the wire's own resistance: a junction that has come off the wire.

The hard trip (:mod:`smasense.control.trip`) trusts the thermocouple: a junction that no longer touches the
wire reads near the room while the wire runs far past the trip. The wire tells on it through its
resistance. NiTi transforms to austenite only above its austenite start ``A_s`` (the alloy's datasheet:
Dynalloy's HT Flexinol starts at 88-90 degC stress-free, higher under load), and the transformation drops
the resistance far below the martensite's: on the paper's coil R goes 1.80 ohm cold, 1.93 at the hot
martensite's peak, 1.62 transformed (16 % below the peak; the cold wire is 7 % below it, the martensite's
own temperature coefficient, Song, Kubica & Gorbet, CANSMART 2011). A coil being heated whose resistance
has fallen 12 % below its peak of the last two minutes has transformed: its wire is past ``A_s``. A
thermocouple on it must then read at least a share of ``A_s``'s rise over the room: the junction of the
paper's rig reads 0.75-0.9 of the wire's rise (docs/physics.md 9.4), the identified twin's weakest 0.33;
one come off the wire, 0.05 (the attack). The check asks for 0.15 of it, the contradiction held for longer
than the junction's lag, and trusts nothing but the supply's readback and the reading itself: no thermal
model, no fitted value. Both resistances of the ratio are read at a quarter of V_max or more, where the
supply's voltage offset (10 mV on the paper's DP832) moves R by about 1 %.

A pure state machine over one actuator's readings (:class:`CouplingWatch`), fed by its
:class:`~smasense.control.step.ActuatorStep` on every tick; O(1) a tick (a monotonic queue for the window's
peak resistance).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field


@dataclass(frozen=True)
class CouplingRule:
    """When the resistance says *transformed* and the thermocouple says *cold*, for ``hold_s``."""

    A_s_C: float = 88.0             # the alloy's austenite start, stress-free (datasheet; Dynalloy HT Flexinol)
    drop: float = 0.12              # R this far below its peak of the window: transformed (cold is 7 % below)
    share_min: float = 0.15         # the least share of A_s's rise over the room an attached junction shows
    window_s: float = 120.0         # how far back the peak resistance is taken
    rest_creep_K_s: float = 1.0 / 600.0   # the room's reading (the lowest seen) may rise this fast: 0.1 K a minute
    hold_s: float = 3.0             # the contradiction must last this long: past the junction's lag (2.6 s)
    heating_share: float = 0.05     # heating: V i above this share of V_max^2 / R_nominal (the floor is ~1 %)
    min_V_share: float = 0.25       # R is read only above this share of V_max (below, the readback's offset blurs it)


@dataclass
class CouplingWatch:
    """One actuator's watch; :meth:`check` returns the fault's reason, or None."""

    rule: CouplingRule
    V_max_V: float
    R_nominal_ohm: float
    _R_peak: deque = field(default_factory=deque)      # (t, R), decreasing R: the window's peak first
    T_rest: float | None = None                        # the room's reading: the lowest seen, creeping up slowly
    _t_last: float | None = None
    _R_recent: deque = field(default_factory=lambda: deque(maxlen=3))
    since: float | None = None                         # the contradiction has held since then

    def check(self, t: float, V: float, i: float, R: float, T: float) -> str | None:
        rule = self.rule
        horizon = t - rule.window_s
        if self.T_rest is None or self._t_last is None:
            self.T_rest = T
        else:
            self.T_rest = min(T, self.T_rest + rule.rest_creep_K_s * max(t - self._t_last, 0.0))
        self._t_last = t
        if V < rule.min_V_share * self.V_max_V:
            self.since = None
            return None
        recent = self._R_recent
        recent.append(R)
        R_now = sorted(recent)[len(recent) // 2]       # the median of the last three: one bad readback is not a drop
        peak = self._R_peak
        while peak and peak[-1][1] <= R_now:
            peak.pop()
        peak.append((t, R_now))
        while peak[0][0] < horizon:
            peak.popleft()
        R_peak, T_rest = peak[0][1], self.T_rest
        heating = V * i >= rule.heating_share * self.V_max_V ** 2 / self.R_nominal_ohm
        rise_min = rule.share_min * (rule.A_s_C - T_rest)
        if not (heating and R_now <= (1.0 - rule.drop) * R_peak and rise_min > 0 and T - T_rest < rise_min):
            self.since = None
            return None
        if self.since is None:
            self.since = t
        if t - self.since < rule.hold_s:
            return None
        return (f"thermocouple reads {T:.1f} degC ({T - T_rest:+.1f} K over the room's {T_rest:.1f}) while the coil "
                f"takes {V * i:.2f} W and its resistance has fallen {100 * (1 - R_now / R_peak):.0f} % from "
                f"{R_peak:.3f} ohm (the wire past its {rule.A_s_C:.0f} degC austenite start): "
                "thermocouple off the wire?")
