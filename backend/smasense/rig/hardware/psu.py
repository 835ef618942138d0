"""SCPI programmable power supply: one output channel, its command set a profile table.

The driver is declarations (docs/style.md, "Layers" 1): each quantity is a :class:`Control` (get and set) or a
:class:`Measurement` (get only) whose SCPI text comes from the supply's row in :data:`PROFILES`,
so adding a supply is adding a row. Strict validators: a value outside the range raises; nothing
clips silently. The transport is handed in; the driver never opens a port itself.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from pydantic import Field

from smasense.layout import ONE_COIL
from smasense.rig.base import RigError
from smasense.rig.hardware.kinds import Entry, Kind, register
from smasense.rig.hardware.transports import Transport


class ValidationError(ValueError):
    pass


def strict_range(value: float, lo: float, hi: float, name: str) -> float:
    if not lo <= value <= hi:
        raise ValidationError(f"{name} = {value} outside [{lo}, {hi}]")
    return value


def _on(reply: str) -> bool:
    return reply.strip().upper() in ("1", "ON")


# profile -> quantity -> (query, setting); "{ch}" is the channel, "{value}" the value sent
PROFILES: dict[str, dict[str, tuple[str, str | None]]] = {
    # the protection commands of each dialect: VOLTage:PROTection[:LEVel], :STATe, :TRIPped? and :CLEar, the
    # same for CURRent (Keysight E3632A/E3633A user's guides; Rigol DP800 programming guide, on [:SOURce<n>:])
    "generic": {
        "voltage_setpoint": ("VOLT?", "VOLT {value:.4f}"),
        "current_limit": ("CURR?", "CURR {value:.4f}"),
        "output_enabled": ("OUTP?", "OUTP {value}"),
        "voltage": ("MEAS:VOLT?", None),
        "current": ("MEAS:CURR?", None),
        "ovp_level": ("VOLT:PROT?", "VOLT:PROT {value:.4f}"),
        "ovp_enabled": ("VOLT:PROT:STAT?", "VOLT:PROT:STAT {value}"),
        "ovp_tripped": ("VOLT:PROT:TRIP?", None),
        "ocp_level": ("CURR:PROT?", "CURR:PROT {value:.4f}"),
        "ocp_enabled": ("CURR:PROT:STAT?", "CURR:PROT:STAT {value}"),
        "ocp_tripped": ("CURR:PROT:TRIP?", None),
    },
    "rigol_dp800": {
        "voltage_setpoint": (":SOUR{ch}:VOLT?", ":SOUR{ch}:VOLT {value:.3f}"),
        "current_limit": (":SOUR{ch}:CURR?", ":SOUR{ch}:CURR {value:.3f}"),
        "output_enabled": (":OUTP? CH{ch}", ":OUTP CH{ch},{value}"),
        "voltage": (":MEAS:VOLT? CH{ch}", None),
        "current": (":MEAS:CURR? CH{ch}", None),
        "ovp_level": (":SOUR{ch}:VOLT:PROT?", ":SOUR{ch}:VOLT:PROT {value:.3f}"),
        "ovp_enabled": (":SOUR{ch}:VOLT:PROT:STAT?", ":SOUR{ch}:VOLT:PROT:STAT {value}"),
        "ovp_tripped": (":SOUR{ch}:VOLT:PROT:TRIP?", None),
        "ocp_level": (":SOUR{ch}:CURR:PROT?", ":SOUR{ch}:CURR:PROT {value:.3f}"),
        "ocp_enabled": (":SOUR{ch}:CURR:PROT:STAT?", ":SOUR{ch}:CURR:PROT:STAT {value}"),
        "ocp_tripped": (":SOUR{ch}:CURR:PROT:TRIP?", None),
    },
    "keysight_e36xx": {                          # E36312A / E36313A channel-list syntax
        "voltage_setpoint": ("VOLT? (@{ch})", "VOLT {value:.4f},(@{ch})"),
        "current_limit": ("CURR? (@{ch})", "CURR {value:.4f},(@{ch})"),
        "output_enabled": ("OUTP? (@{ch})", "OUTP {value},(@{ch})"),
        "voltage": ("MEAS:VOLT? (@{ch})", None),
        "current": ("MEAS:CURR? (@{ch})", None),
        "ovp_level": ("VOLT:PROT? (@{ch})", "VOLT:PROT {value:.4f},(@{ch})"),
        "ovp_enabled": ("VOLT:PROT:STAT? (@{ch})", "VOLT:PROT:STAT {value},(@{ch})"),
        "ovp_tripped": ("VOLT:PROT:TRIP? (@{ch})", None),
        # no over-current level: with the protection on, the output goes off when it enters constant current,
        # at the current limit (CURRent:PROTection:STATe and :DELay, no :LEVel: an extract of the E36300
        # programming guide; the guide itself not at hand here)
        "ocp_enabled": ("CURR:PROT:STAT? (@{ch})", "CURR:PROT:STAT {value},(@{ch})"),
        "ocp_tripped": ("CURR:PROT:TRIP? (@{ch})", None),
    },
}
# the supply's own protection, programmed at connect from the rig file's limits: over-voltage at V_max plus
# 2 % and 50 mV (above a supply's programming accuracy, DP800 0.02 % + 2 mV, so a command at V_max never trips
# it); over-current, where the dialect has a level, at current_limit_A plus 2 % and 50 mA: the supply's
# constant-current regulation holds the current at the limit, and the protection turns the output off when it
# does not (a current at the limit plus the readback's error and noise must not trip a healthy run)
OVP_REL, OVP_ABS_V = 0.02, 0.05
OCP_REL, OCP_ABS_A = 0.02, 0.05
READBACK_TOL = (0.005, 0.01)     # a level read back within 0.5 % and 10 mV (mA) of what was sent: the supply rounds


PROTECTION_ITEMS = {"ovp_V": ("over-voltage level", "ovp_level"), "ovp_on": ("over-voltage protection", "ovp_enabled"),
                    "ocp_A": ("over-current level", "ocp_level"), "ocp_on": ("over-current protection", "ocp_enabled")}


def protection_differs(key: str, read, programmed) -> str | None:
    """How one protection quantity read back differs from what was programmed at connect (None: it does not):
    a level beyond the readback's rounding, a state switched."""
    what = PROTECTION_ITEMS[key][0]
    if key.endswith("_on"):
        return None if bool(read) == bool(programmed) else f"{what} is {'on' if read else 'off'}, was switched on"
    rel, absolute = READBACK_TOL
    if programmed is None or abs(read - programmed) <= rel * abs(programmed) + absolute:
        return None
    return f"{what} reads {read:g}, programmed {programmed:g}"


class ProtectionError(RigError):
    """The supply's protection does not read back as programmed: the rig refuses to run."""


def protection_levels(V_max: float, current_limit_A: float) -> tuple[float, float]:
    """The over-voltage and over-current levels the supply is given for a rig file's limits."""
    return round(V_max * (1 + OVP_REL) + OVP_ABS_V, 3), round(current_limit_A * (1 + OCP_REL) + OCP_ABS_A, 3)
ON_OFF = {"generic": ("1", "0"), "rigol_dp800": ("ON", "OFF"), "keysight_e36xx": ("1", "0")}


class Measurement:
    """A read-only quantity: ``psu.<name>`` queries the profile's text and parses the reply."""

    def __init__(self, doc: str, parse: Callable[[str], Any] = float) -> None:
        self.__doc__, self.parse = doc, parse

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, psu: "ScpiPowerSupply | None", owner=None):
        if psu is None:
            return self
        return self.parse(psu.transport.query(psu.command(self.name, 0)))

    def __set__(self, psu: "ScpiPowerSupply", value) -> None:
        raise AttributeError(f"{self.name} is a measurement: it cannot be set")


class Control(Measurement):
    """A quantity that is also set: the value is checked by ``validator`` before anything is sent."""

    def __init__(self, doc: str, parse: Callable[[str], Any] = float,
                 validator: Callable[["ScpiPowerSupply", str, Any], Any] | None = None) -> None:
        super().__init__(doc, parse)
        self.validator = validator

    def __set__(self, psu: "ScpiPowerSupply", value) -> None:
        if self.validator is not None:
            value = self.validator(psu, self.name, value)
        psu.transport.write(psu.command(self.name, 1, value=value))


def _in(range_attr: str):
    def check(psu: "ScpiPowerSupply", name: str, value) -> float:
        lo, hi = getattr(psu, range_attr)
        return strict_range(float(value), lo, hi, name)
    return check


def _switch(psu: "ScpiPowerSupply", name: str, on) -> str:
    return psu.on_off[0] if on else psu.on_off[1]


class ScpiPowerSupply:
    """One output channel. ``V_range`` and ``I_range`` are the strict limits the rig allows."""

    voltage_setpoint = Control("Programmed output voltage, V.", validator=_in("V_range"))
    current_limit = Control("Programmed current limit, A.", validator=_in("I_range"))
    output_enabled = Control("Output on or off.", parse=_on, validator=_switch)
    voltage = Measurement("Measured output voltage, V.")
    current = Measurement("Measured output current, A.")
    ovp_level = Control("Over-voltage protection level, V: above it the supply turns its output off.")
    ovp_enabled = Control("Over-voltage protection on or off.", parse=_on, validator=_switch)
    ovp_tripped = Measurement("The over-voltage protection has tripped and is latched.", parse=_on)
    ocp_level = Control("Over-current protection level, A: above it the supply turns its output off.")
    ocp_enabled = Control("Over-current protection on or off.", parse=_on, validator=_switch)
    ocp_tripped = Measurement("The over-current protection has tripped and is latched.", parse=_on)

    def __init__(self, transport: Transport, *, profile: str = "generic", channel: int = 1,
                 V_range: tuple[float, float] = (0.0, 5.0), I_range: tuple[float, float] = (0.0, 3.0)) -> None:
        if profile not in PROFILES:
            raise ValueError(f"unknown SCPI profile {profile!r}; known: {sorted(PROFILES)}")
        self.transport, self.profile_name, self.channel = transport, profile, channel
        self.table, self.on_off = PROFILES[profile], ON_OFF[profile]
        self.V_range, self.I_range = V_range, I_range

    def command(self, quantity: str, which: int, **kw) -> str:
        """The profile's text for ``quantity``: ``which`` 0 the query, 1 the setting."""
        template = self.table[quantity][which]
        if template is None:
            raise AttributeError(f"{quantity} cannot be set")
        return template.format(ch=self.channel, **kw)

    def protect(self, ovp_V: float, ocp_A: float) -> dict:
        """Program the supply's own over-voltage and over-current protection and switch both on, then read
        them back: :class:`ProtectionError` if a level or a state is not what was sent, or one has tripped.
        A server that dies mid-run then leaves a wire the supply itself limits. A dialect with no over-current
        level (Keysight's E36300) trips at its current limit: ``ocp_A`` is not sent, and reads back as None."""
        self.ovp_level = ovp_V
        levels = [("over-voltage level", "ovp_V", ovp_V)]
        if self.has_ocp_level:
            self.ocp_level = ocp_A
            levels.append(("over-current level", "ocp_A", ocp_A))
        self.ovp_enabled = self.ocp_enabled = True
        state = self.protection()
        rel, absolute = READBACK_TOL
        wrong = [f"{name} reads {state[key]} (sent {want})" for name, key, want in levels
                 if not abs(state[key] - want) <= rel * abs(want) + absolute]
        for name, key in (("over-voltage", "ovp"), ("over-current", "ocp")):
            if not state[f"{key}_on"]:
                wrong.append(f"{name} protection is off")
            if state[f"{key}_tripped"]:
                wrong.append(f"{name} protection has tripped")
        if wrong:
            raise ProtectionError(f"channel {self.channel}: " + "; ".join(wrong))
        return state

    def protection(self) -> dict:
        """The protection as the supply reports it: levels, states and whether either has tripped."""
        return {"ovp_V": self.ovp_level, "ovp_on": self.ovp_enabled, "ovp_tripped": self.ovp_tripped,
                "ocp_A": self.ocp_level if self.has_ocp_level else None, "ocp_on": self.ocp_enabled,
                "ocp_tripped": self.ocp_tripped}

    @property
    def has_ocp_level(self) -> bool:
        """Whether the dialect sets an over-current level (else it trips at the current limit)."""
        return "ocp_level" in self.table


# --- the rig file's supplies (rig/hardware/kinds.py): [psu] for one coil, [supplies.<name>] for several ----------
class SupplySpec(Entry):
    """One SCPI instrument that several actuators may share, a channel each; its dialect a row of
    :data:`PROFILES` (adding a dialect is adding a row)."""

    resource: str
    backend: str = "@py"
    profile: str = Field("rigol_dp800", pattern="^(" + "|".join(PROFILES) + ")$")
    V_max: float = Field(..., gt=0, le=60)
    current_limit_A: float = Field(2.0, gt=0, le=20)
    timeout_ms: int = Field(500, ge=10, le=10_000)


class PsuSpec(Entry):
    """The one-coil form's supply: one channel of one SCPI instrument."""

    resource: str
    backend: str = "@py"
    profile: str = Field("generic", pattern="^(" + "|".join(PROFILES) + ")$")
    channel: int = Field(1, ge=1, le=8)
    V_max: float = Field(..., gt=0, le=60)
    current_limit_A: float = Field(2.0, gt=0, le=20)
    timeout_ms: int = Field(500, ge=10, le=10_000)

    def as_supply(self) -> SupplySpec:
        return SupplySpec(resource=self.resource, backend=self.backend, profile=self.profile, V_max=self.V_max,
                          current_limit_A=self.current_limit_A, timeout_ms=self.timeout_ms)


def supplies_of(spec) -> dict[str, tuple[str, SupplySpec | None, int]]:
    """Per actuator its supply's name and entry and its channel: the one coil's on [psu], or each
    ``[[actuators]]`` entry's on its ``[supplies.<name>]``."""
    psu = spec.entry("psu")
    if psu is not None:                   # the one-coil form: its one actuator, the one-coil layout's
        return {ONE_COIL.actuators[0].name: ("psu", psu.as_supply(), psu.channel)}
    supplies = spec.entry("supplies") or {}
    return {a.name: (a.supply, supplies.get(a.supply), a.channel) for a in spec.actuators or []}


def check_supply_form(spec) -> None:
    """[psu] for one coil with its [thermocouple]; [supplies.<name>] with [[actuators]] and [[limbs]], each
    actuator on a channel of a named supply with a thermocouple of its own."""
    if spec.entry("psu") is not None and spec.several:
        raise ValueError("a rig with [[actuators]] names its instruments per actuator and limb, not in [psu]: "
                         "give its supplies as [supplies.<name>]")
    if spec.entry("supplies") is not None and not (spec.actuators and spec.limbs):
        raise ValueError("a rig with several actuators needs [supplies.<name>], [[actuators]] and [[limbs]]")
    parts = spec.parts()
    if spec.entry("psu") is not None and parts.actuators[0].entry("thermocouple") is None:
        raise ValueError("a rig needs [psu] and [thermocouple] (or, with several actuators, [supplies], "
                         "[[actuators]] and [[limbs]])")
    channels = supplies_of(spec)
    for a in parts.actuators:
        name, supply, channel = channels[a.name]
        if supply is None:
            raise ValueError(f"actuator {a.name}: no [supplies.{name}]")
        if a.entry("thermocouple") is None:
            raise ValueError(f"actuator {a.name}: no thermocouple")
        if channel < 1:
            raise ValueError(f"actuator {a.name}: supply channels count from 1")
    used = [(name, channel) for name, _, channel in channels.values()]
    if len(set(used)) != len(used):
        raise ValueError("two actuators on one supply channel")
    shared = {s for s, _ in used if sum(1 for x, _ in used if x == s) > 1}
    if any(supply is not None and supply.profile == "generic" for name, supply, _ in channels.values()
           if name in shared):
        raise ValueError("actuators sharing a supply need a profile whose commands name the channel "
                         "(rigol_dp800, keysight_e36xx); the generic one has none")
    resources = [s.resource for s in (spec.entry("supplies") or {}).values()]
    if len(set(resources)) != len(resources):
        dup = next(r for r in resources if resources.count(r) > 1)
        raise ValueError(f"two [supplies] entries name one instrument {dup!r}: give it one entry and "
                         "its channels to the actuators")


def supply_voltages(spec) -> list[float]:
    return [supply.V_max for _, supply, _ in supplies_of(spec).values() if supply is not None]


def _visa_backend(backend: str, base: Path) -> str:
    if backend.endswith("@sim") and not Path(backend[:-4]).is_absolute():
        return str(base / backend[:-4]) + "@sim"
    return backend


def supply_channels(spec, base: Path) -> dict[str, ScpiPowerSupply]:
    """Per actuator its supply channel; the channels of one supply share its transport."""
    from smasense.rig.hardware.transports import VisaTransport

    transports: dict[str, VisaTransport] = {}
    out = {}
    for actuator, (name, s, channel) in supplies_of(spec).items():
        assert s is not None                      # checked: every actuator names a supply (check_supply_form)
        if name not in transports:
            transports[name] = VisaTransport(s.resource, backend=_visa_backend(s.backend, base),
                                             timeout_ms=s.timeout_ms)
        out[actuator] = ScpiPowerSupply(transports[name], profile=s.profile, channel=channel, V_range=(0.0, s.V_max),
                                        I_range=(0.0, s.current_limit_A))
    return out


def _supply_kind(key: str, spec: type[Entry], summary: str, many: bool = False) -> Kind:
    return register(Kind(key, "driver", spec, "smasense.rig.hardware.rig:build_supply_rig",
                         "smasense.emulate.scpi:ScpiServer", summary, many=many,
                         check="smasense.rig.hardware.psu:check_supply_form",
                         voltages="smasense.rig.hardware.psu:supply_voltages"))


_supply_kind("psu", PsuSpec, "one coil on one channel of an SCPI supply (PyVISA)")
_supply_kind("supplies", SupplySpec, "SCPI supplies by name, a channel per actuator", many=True)
