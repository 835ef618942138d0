"""Automatic markers on a recording run: what happened, when, from the loop's own samples.

:class:`Markers` watches one run's ticks and says when something worth marking begins or ends:
setpoint changes, the supervisor limiting on and off, contact onset and release (from the active
estimator's ``contact`` level and, separately, from the force plate's ``F_ext``), and faults. The
session stores them with the run, beside the run's start and end and the operator's notes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from smasense.columns import CONTACT_LEVELS, Sample

RIG_WIDE = ("supervisor", "fault")      # marked once for the rig, whatever its limbs


@dataclass
class Markers:
    F_on_N: float = 0.05          # plate contact: on above this, off below F_off_N (hysteresis against noise)
    F_off_N: float = 0.02
    setpoint: float | None = None
    limiting: bool = False
    contact: int | None = None
    plate_contact: bool = False
    fault: str | None = None
    # the limb this watches on a rig with several (its columns, and the prefix of its markers' text)
    columns: dict[str, str] = field(
        default_factory=lambda: {"setpoint": "setpoint", "contact": "contact", "F_ext": "F_ext"}
    )
    label: str = ""

    @classmethod
    def for_layout(cls, layout) -> "Markers | LimbMarkers":
        """One limb's markers on the one-coil rig (bare columns); one set per limb otherwise."""
        if layout.single or len(layout.limbs) == 1:
            name = layout.limbs[0].name
            return cls(columns={b: layout.column(b, name) for b in ("setpoint", "contact", "F_ext")})
        return LimbMarkers([cls(columns={b: layout.column(b, limb.name) for b in ("setpoint", "contact", "F_ext")},
                                label=f"{limb.name}: ") for limb in layout.limbs])

    def observe(self, t_s: float, sample: Sample, *, limiting: bool, fault: str | None) -> list[dict]:
        out: list[dict] = []
        cols, label = self.columns, self.label

        def mark(kind: str, text: str) -> None:       # the rig's own markers carry no limb's label
            out.append({"t": t_s, "kind": kind, "text": (label if kind not in RIG_WIDE else "") + text})

        sp = sample.get(cols["setpoint"])
        if sp is not None and sp != self.setpoint:
            mark("setpoint", f"setpoint {sp:g} deg")
        self.setpoint = sp if sp is not None else self.setpoint
        if limiting != self.limiting:
            mark("supervisor", "supervisor limiting" if limiting else "supervisor released")
            self.limiting = limiting
        level = sample.get(cols["contact"])
        if level is not None and level != self.contact:
            if self.contact is not None or level > 0:
                mark(
                    "contact",
                    f"estimated contact: {CONTACT_LEVELS[int(level)] if 0 <= level < len(CONTACT_LEVELS) else level}",
                )
            self.contact = int(level)
        F = sample.get(cols["F_ext"])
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


@dataclass
class LimbMarkers:
    """A rig with several limbs: each limb's setpoint and contact markers, named by the limb; the
    supervisor's and the faults' once for the rig."""

    limbs: list[Markers]

    def observe(self, t_s: float, sample: Sample, *, limiting: bool, fault: str | None) -> list[dict]:
        first, *rest = self.limbs
        out = first.observe(t_s, sample, limiting=limiting, fault=fault)
        for m in rest:
            out += m.observe(t_s, sample, limiting=m.limiting, fault=m.fault)    # the rig-wide ones: once, above
        return out
