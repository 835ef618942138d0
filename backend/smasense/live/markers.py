"""Automatic markers on a recording run: what happened, when, from the loop's own samples.

:class:`Markers` watches one run's ticks and says when something worth marking begins or ends:
setpoint changes, the supervisor limiting on and off, contact onset and release (from the active
estimator's ``contact`` level and, separately, from the force plate's ``F_ext``), and faults. The
session stores them with the run, beside the run's start and end and the operator's notes.
"""

from __future__ import annotations

from dataclasses import dataclass

from smasense.columns import CONTACT_LEVELS, Sample

KINDS = ("note", "run_start", "run_end", "setpoint", "supervisor", "contact", "fault")


@dataclass
class Markers:
    F_on_N: float = 0.05          # plate contact: on above this, off below F_off_N (hysteresis against noise)
    F_off_N: float = 0.02
    setpoint: float | None = None
    limiting: bool = False
    contact: int | None = None
    plate_contact: bool = False
    fault: str | None = None

    def observe(self, t_s: float, sample: Sample, *, limiting: bool, fault: str | None) -> list[dict]:
        out: list[dict] = []

        def mark(kind: str, text: str) -> None:
            out.append({"t": t_s, "kind": kind, "text": text})

        sp = sample.get("setpoint")
        if sp is not None and sp != self.setpoint:
            mark("setpoint", f"setpoint {sp:g} deg")
        self.setpoint = sp if sp is not None else self.setpoint
        if limiting != self.limiting:
            mark("supervisor", "supervisor limiting" if limiting else "supervisor released")
            self.limiting = limiting
        level = sample.get("contact")
        if level is not None and level != self.contact:
            if self.contact is not None or level > 0:
                mark("contact", f"estimated contact: {CONTACT_LEVELS[int(level)] if 0 <= level < len(CONTACT_LEVELS) else level}")
            self.contact = int(level)
        F = sample.get("F_ext")
        if F is not None:
            if not self.plate_contact and F > self.F_on_N:
                self.plate_contact = True
                mark("contact", f"force plate contact ({F:.3f} N)")
            elif self.plate_contact and F < self.F_off_N:
                self.plate_contact = False
                mark("contact", "force plate released")
        if fault != self.fault:
            if fault:
                mark("fault", fault)
            self.fault = fault
        return out
