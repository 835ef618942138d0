"""The contact reflex (docs/contracts.md, "Proprioception and the contact reflex"): when a limb's estimated
external force passes a limit, that limb's heating goes to the floor until the estimate falls back; on a limb
with a coil on each side it may also drive the opposite coil for a bounded pulse, to pull the limb off.

:class:`Reflex` is the law, frozen and checked; :class:`ReflexArm` is one armed reflex's state in the
loop, with the measurements of each firing (:class:`Firing`). The tick asks :meth:`ReflexArm.cut`
once per tick with that tick's sample; a cut limb's actuators are commanded through the same safe path
as a fault (:meth:`smasense.control.step.ActuatorStep.command` with ``safe=True``), so the floor keeps
current flowing for the resistance reading and nothing here can raise a command: the reflex only ever
lowers it, and the hard trip and the supervisor stay in force beneath it. A retracting reflex asks the
tick to drive the coils opposite the contact at ``retract_V`` for at most ``retract_s`` (:class:`Cut`): that
command too goes through the coil's own supervisor, its floor and the hard trip.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import NamedTuple

from smasense.columns import Sample

KEPT_FIRINGS = 200
MAX_RETRACT_S = 10.0      # the longest pulse a retraction drives the opposite coil for


class Cut(NamedTuple):
    """What the armed reflexes ask of one tick: the limbs whose actuators go to their floor, and the actuators
    a retraction drives instead (nominal volts, through their own supervisor and floor)."""

    limbs: tuple[str, ...] = ()
    drive: dict[str, float] | None = None


NO_CUT = Cut()


@dataclass(frozen=True)
class Reflex:
    """Law: on a tick whose ``F_hat`` exceeds ``limit_N`` while the contact indicator says contact (level
    1 or 2 of the calibrated classifier; where the model has none, the estimate alone) the limb is cut (its
    actuators at their floor) on that same tick; it stays cut for at least ``hold_s`` and until ``F_hat``
    falls below ``release_fraction * limit_N`` or the indicator says no contact. An estimate that drifts
    over the limit at rest, under the calibrated threshold, says no contact and fires nothing.
    The hold is there because the estimate can fall before the force
    does: a memoryless model reads the cooling thermocouple as a released limb while the wire's
    hysteresis still holds the force (seen on the simulator: with no hold the reflex re-heated within a
    second and chattered on the limit).
    A tick with no estimate (no model yet, an estimator that failed) keeps the state it finds: a cut
    limb stays cut.

    With ``confirm_s`` above zero the estimate must stay over the limit, the indicator saying contact, for
    that long (every tick of it) before the cut: a lone tick of the estimate's error over the limit fires
    nothing, at the cost of that much more detection latency.

    Guarantee: the first tick that meets the law (with ``confirm_s`` 0, the first whose estimate passes the
    limit) is already floored (zero ticks of delay in the loop); what remains is the estimate's own delay
    (the detection latency), ``confirm_s``, and the wire's cooling, which the reflex cannot hurry.
    """

    limit_N: float
    limb: str
    release_fraction: float = 0.8
    onset_N: float = 0.01          # contact onset on the force plate, for the detection latency
    hold_s: float = 10.0           # the least time a cut lasts
    retract: bool = False          # also drive the coils opposite the contact (a limb with a coil on each side)
    retract_V: float = 0.0         # their nominal voltage during the pulse
    retract_s: float = 2.0         # the pulse's length at most; it ends earlier when the cut is released
    retract_R_drop: float = 0.08   # ... and, coil by coil, once its resistance has fallen this fraction below its
                                   # value at the pulse's start: the wire has transformed (the cold-to-hot drop is
                                   # 8-15 %, docs/physics.md 2), and heating it further only heats it
    confirm_s: float = 0.0         # the estimate must stay over the limit (the indicator saying contact) this long
                                   # before the cut: 0 cuts on the first tick over it

    def __post_init__(self) -> None:
        if not (math.isfinite(self.limit_N) and 0.0 < self.limit_N <= 10.0):
            raise ValueError("limit_N must be in (0, 10] N")
        if not 0.0 < self.release_fraction <= 1.0:
            raise ValueError("release_fraction must be in (0, 1]")
        if not (math.isfinite(self.onset_N) and 0.0 < self.onset_N < self.limit_N):
            raise ValueError("onset_N must be positive and below limit_N")
        if not (math.isfinite(self.hold_s) and 0.0 <= self.hold_s <= 600.0):
            raise ValueError("hold_s must be in [0, 600] s")
        if self.retract and not (math.isfinite(self.retract_V) and self.retract_V > 0.0):
            raise ValueError("retract_V must be a positive voltage")
        if not (math.isfinite(self.retract_s) and 0.0 < self.retract_s <= MAX_RETRACT_S):
            raise ValueError(f"retract_s must be in (0, {MAX_RETRACT_S:g}] s")
        if not 0.0 < self.retract_R_drop < 0.5:
            raise ValueError("retract_R_drop must be in (0, 0.5)")
        if not (math.isfinite(self.confirm_s) and 0.0 <= self.confirm_s <= 5.0):
            raise ValueError("confirm_s must be in [0, 5] s")

    def describe(self) -> dict:
        return {"limb": self.limb, "limit_N": self.limit_N, "release_fraction": self.release_fraction,
                "onset_N": self.onset_N, "hold_s": self.hold_s, "confirm_s": self.confirm_s, "retract": self.retract,
                **({"retract_V": self.retract_V, "retract_s": self.retract_s, "retract_R_drop": self.retract_R_drop}
                   if self.retract else {})}


@dataclass
class Firing:
    """One firing: when, how late, and how the measured force fell after the cut (times in s, rig time;
    ``cut_latency_s`` in wall seconds, from the reading to the floored command's return). The force at
    the cut, its fall and its rise are of the plate's force low-passed over ``ReflexArm.smooth_s``."""

    t_s: float
    F_hat_N: float
    F_at_cut_N: float | None
    detection_latency_s: float | None = None   # force-plate onset to the estimate passing the limit
    cut_latency_s: float | None = None
    fall_50_s: float | None = None             # from the cut to the measured force at 50 % of its value at the cut
    fall_10_s: float | None = None
    peak_after_cut_N: float | None = None
    released_t_s: float | None = None
    run_id: int | None = None                  # the run it fired in (None: outside a run, session time)
    run_ids: list[int] = field(default_factory=list)   # every run it overlaps: that one, and any that started
                                                       # while it held the limb
    reported_for: set[int] = field(default_factory=set)   # the runs it has been annotated on
    refire: bool = False                       # the same contact fired before (no detection latency of its own)
    complete: bool = False
    retracted_with: tuple[str, ...] = ()       # the coils the retraction drove (none: no retraction)
    retract_s: float | None = None             # how long it drove them
    retract_peak_T_C: float | None = None      # their thermocouples' peak during the pulse

    def overlaps(self, run_id: int) -> None:
        if run_id not in self.run_ids:
            self.run_ids.append(run_id)

    @property
    def rise_after_cut_N(self) -> float | None:
        """How far the measured force rose above its value at the cut (0: it only fell). A rise is a
        failure of the reflex to be explained (a push that went on, a limb still heating)."""
        if self.F_at_cut_N is None or self.peak_after_cut_N is None:
            return None
        return max(0.0, self.peak_after_cut_N - self.F_at_cut_N)

    def public(self) -> dict:
        return {"t_s": self.t_s, "F_hat_N": self.F_hat_N, "F_at_cut_N": self.F_at_cut_N,
                "detection_latency_s": self.detection_latency_s, "cut_latency_s": self.cut_latency_s,
                "fall_50_s": self.fall_50_s, "fall_10_s": self.fall_10_s, "peak_after_cut_N": self.peak_after_cut_N,
                "rise_after_cut_N": self.rise_after_cut_N, "released_t_s": self.released_t_s, "refire": self.refire,
                "run_id": self.run_id, "run_ids": list(self.run_ids), "complete": self.complete,
                "retracted_with": list(self.retracted_with), "retract_s": self.retract_s,
                "retract_peak_T_C": self.retract_peak_T_C}

    def text(self, label: str = "") -> str:
        def s(v, unit="s", fmt=".2f"):
            return "n/a" if v is None else f"{v:{fmt}} {unit}"
        rise = self.rise_after_cut_N
        detection = ("re-fired during the same contact" if self.refire else
                     f"detection {s(self.detection_latency_s)} after the plate's onset")
        return (
            f"{label}reflex fired: F_hat {self.F_hat_N:.3f} N; {detection}, cut {s(None if self.cut_latency_s is None else self.cut_latency_s * 1e3, 'ms', '.1f')}; "  # noqa: E501
            f"measured force to 50 % in {s(self.fall_50_s)}, to 10 % in {s(self.fall_10_s)}; "
            + ("no rise after the cut" if not rise else f"ROSE {rise:.3f} N after the cut")
            + (f"; retracted with {', '.join(self.retracted_with)} for {s(self.retract_s)} "
               f"(its thermocouple's peak {s(self.retract_peak_T_C, 'degC', '.1f')})" if self.retracted_with else "")
        )


@dataclass
class ReflexArm:
    """An armed reflex in the loop: its law, whether the limb is cut, and its firings (newest last)."""

    reflex: Reflex
    columns: dict[str, str]          # the limb's F_hat, F_ext and contact (the indicator's level) column names
    # a retraction's: the limb's coils by side, each with its thermocouple's and resistance's columns, and the
    # limb's angle column
    sides: dict[int, tuple[tuple[str, str, str], ...]] = field(default_factory=dict)
    theta_column: str = "theta"
    cut_now: bool = False
    # the newest firings (a reflex that chatters for hours must not grow the loop's memory or its per-tick work)
    firings: deque = field(default_factory=lambda: deque(maxlen=KEPT_FIRINGS))
    onset_t: float | None = None     # when the plate's force last rose past onset_N (None: below it)
    onset_fired: bool = False        # a firing has already answered this contact (later ones re-fire)
    settle_s: float = 60.0           # a firing's fall is measured for at most this long after the cut
    smooth_s: float = 0.25           # the plate's force is low-passed for the fall and rise (its noise is not a rise)
    unjudged_ticks: int = 0          # ticks with no estimate (none, or inputs outside its training): the cut held
    over_since: float | None = None  # the first tick of the estimate's present stretch over the limit (None: under it)
    F_smooth: float | None = None
    _t_last: float | None = None
    _retract: tuple[tuple[tuple[str, str, str], ...], float] | None = None   # (coils, pulse end) while on
    _R_start: dict[str, float | None] = field(default_factory=dict)   # each pulling coil's R when its pulse began
    _pulling: set[str] = field(default_factory=set)                   # the coils still pulling

    def cut(self, t_s: float, sample: Sample) -> bool:
        """This tick's decision (and the bookkeeping of the plate's onset and of an open firing)."""
        r = self.reflex
        F_ext = sample.get(self.columns["F_ext"])
        if F_ext is not None and math.isfinite(F_ext):
            if self.F_smooth is None or self._t_last is None:
                self.F_smooth = float(F_ext)
            else:
                a = 1.0 - math.exp(-max(t_s - self._t_last, 0.0) / self.smooth_s)
                self.F_smooth += a * (float(F_ext) - self.F_smooth)
            self._t_last = t_s
        F_meas = self.F_smooth if F_ext is not None else None
        if F_ext is not None:
            if F_ext > r.onset_N:
                if self.onset_t is None:
                    self.onset_t, self.onset_fired = t_s, False
            else:
                self.onset_t = None
        self._follow(t_s, F_meas)
        F_hat = sample.get(self.columns["F_hat"])
        if F_hat is None or not math.isfinite(F_hat):
            self.unjudged_ticks += 1             # nothing to judge by: neither fire nor release
            return self.cut_now
        level = sample.get(self.columns["contact"]) if "contact" in self.columns else None
        says = level is None or level >= 1               # no classifier: the estimate alone
        over = F_hat > r.limit_N and says
        since = self.over_since = (t_s if self.over_since is None else self.over_since) if over else None
        if not self.cut_now and since is not None and t_s - since >= r.confirm_s - 1e-9:
            self.cut_now = True
            if self.firings:
                self.firings[-1].complete = True         # a new firing ends the last one's measurement
            onset = self.onset_t
            first = onset is not None and not self.onset_fired
            self.onset_fired = self.onset_fired or onset is not None
            self.firings.append(Firing(t_s, float(F_hat), F_meas,
                                       detection_latency_s=t_s - onset if first and onset is not None else None,
                                       peak_after_cut_N=F_meas,
                                       refire=self.onset_t is not None and not first))
            self._start_retraction(t_s, sample)
        elif (self.cut_now and (F_hat < r.release_fraction * r.limit_N or level == 0)
              and t_s - self.firings[-1].t_s >= r.hold_s):
            self.cut_now = False
            if self.firings and self.firings[-1].released_t_s is None:
                self.firings[-1].released_t_s = t_s
        return self.cut_now

    def _start_retraction(self, t_s: float, sample: Sample) -> None:
        """On a firing: the coils on the side opposite the limb's bend (the bend the contact stopped) pull it
        back, from this tick for ``retract_s``. No angle this tick, or no coil on that side: no retraction."""
        r = self.reflex
        theta = sample.get(self.theta_column)
        if not r.retract or theta is None or not math.isfinite(theta) or theta == 0.0:
            return
        coils = self.sides.get(-1 if theta > 0.0 else 1, ())
        if coils:
            self._retract = (coils, t_s + r.retract_s)
            self._R_start = {name: sample.get(c_R) for name, _, c_R in coils}
            self._pulling = {name for name, _, _ in coils}
            f = self.firings[-1]
            f.retracted_with, f.retract_s = tuple(name for name, _, _ in coils), 0.0

    def retraction(self, t_s: float, sample: Sample) -> dict[str, float]:
        """The coils a retraction drives on this tick, and their nominal voltage: none once the pulse is over
        or the cut released, and not a coil whose resistance has fallen ``retract_R_drop`` below its value at
        the pulse's start (it has transformed: the pull is made). The pulse's length and its coils' peak
        thermocouple go on the firing."""
        if self._retract is None:
            return {}
        coils, until = self._retract
        f = self.firings[-1]
        if not self.cut_now or t_s >= until - 1e-9:
            self._retract = None
            return {}
        drive = {}
        for name, c_T, c_R in coils:
            if name not in self._pulling:
                continue
            T, R = sample.get(c_T), sample.get(c_R)
            if T is not None and math.isfinite(T):
                f.retract_peak_T_C = T if f.retract_peak_T_C is None else max(f.retract_peak_T_C, T)
            R0 = self._R_start.get(name)
            if R0 is None:                             # no reading when the pulse began: the first one since
                self._R_start[name] = R0 = R
            if R is not None and R0 is not None and R <= (1.0 - self.reflex.retract_R_drop) * R0:
                self._pulling.discard(name)            # transformed: this coil's pull is made
                continue
            drive[name] = self.reflex.retract_V
        if not drive:
            self._retract = None
            return {}
        f.retract_s = t_s - f.t_s
        return drive

    def decide(self, t_s: float, sample: Sample) -> tuple[bool, dict[str, float]]:
        """This tick's cut and the retraction's drive on it."""
        cut = self.cut(t_s, sample)
        return cut, self.retraction(t_s, sample)

    def _follow(self, t_s: float, F_ext: float | None) -> None:
        if not self.firings or self.firings[-1].complete:
            return
        f = self.firings[-1]
        if F_ext is not None and f.F_at_cut_N is not None:
            f.peak_after_cut_N = max(f.peak_after_cut_N or F_ext, F_ext)
            if f.fall_50_s is None and F_ext <= 0.5 * f.F_at_cut_N:
                f.fall_50_s = t_s - f.t_s
            if f.fall_10_s is None and F_ext <= 0.1 * f.F_at_cut_N:
                f.fall_10_s = t_s - f.t_s
        if (
            f.fall_10_s is not None
            or t_s - f.t_s > self.settle_s
            or f.F_at_cut_N is None
            and f.released_t_s is not None
        ):
            f.complete = True

    def close(self) -> None:
        """The reflex was disarmed or re-armed: its open firing ends at the last tick it saw, its fall
        measured as far as it got (the loop calls this, then reports the firings on their runs)."""
        self.cut_now = False
        self._retract = None
        for f in self.firings:
            if f.released_t_s is None:
                f.released_t_s = self._t_last if self._t_last is not None else f.t_s
            f.complete = True

    def overlap(self, run_id: int) -> None:
        """A run is recording while this tick's cut holds the limb: the firing is that run's too."""
        if self.cut_now and self.firings:
            self.firings[-1].overlaps(run_id)

    def unreported_runs(self) -> set[int]:
        return {rid for f in self.firings for rid in f.run_ids if rid not in f.reported_for}

    def take_for_run(self, run_id: int, completed_only: bool = False) -> list[Firing]:
        """The firings overlapping ``run_id`` not yet reported on it, each returned once per run: every one
        (the run is ending), or those whose measurement has completed."""
        taken = [f for f in self.firings if run_id in f.run_ids and run_id not in f.reported_for
                 and (f.complete or not completed_only)]
        for f in taken:
            f.reported_for.add(run_id)
        return taken

    def take_completed(self, run_id: int) -> list[Firing]:
        """Firings overlapping ``run_id`` whose measurement has completed, each returned once per run."""
        return self.take_for_run(run_id, completed_only=True)

    def public(self) -> dict:
        return {
            **self.reflex.describe(),
            "cut": self.cut_now,
            "unjudged_ticks": self.unjudged_ticks,
            "firings": [f.public() for f in list(self.firings)[-50:]],
        }


def decide_all(reflexes: dict[str, ReflexArm], t_s: float, sample: Sample) -> Cut:
    """Every armed limb's decision on this tick's sample (the tick's ``cut``)."""
    limbs: list[str] = []
    drive: dict[str, float] = {}
    for limb, arm in reflexes.items():
        cut, pulls = arm.decide(t_s, sample)
        if cut:
            limbs.append(limb)
        drive.update(pulls)
    return Cut(tuple(limbs), drive or None)


def arm_for(reflex: Reflex, layout) -> ReflexArm:
    """An armed reflex on ``layout``'s limb ``reflex.limb``: its columns, and its coils by side for a retraction."""
    col = layout.column
    sides: dict[int, list[tuple[str, str, str]]] = {}
    for a in layout.actuators:
        if a.limb == reflex.limb:
            sides.setdefault(a.side, []).append((a.name, col("T", a.name), col("R", a.name)))
    return ReflexArm(reflex, {b: col(b, reflex.limb) for b in ("F_hat", "F_ext", "contact")},
                     sides={side: tuple(v) for side, v in sides.items()}, theta_column=col("theta", reflex.limb))
