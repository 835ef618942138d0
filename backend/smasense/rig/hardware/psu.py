"""SCPI programmable power supply: one output channel, its command set a profile table.

The driver is declarations (docs/style.md, "Layers" 1): each quantity is a :class:`Control` (get and set) or a
:class:`Measurement` (get only) whose SCPI text comes from the supply's row in :data:`PROFILES`,
so adding a supply is adding a row. Strict validators: a value outside the range raises; nothing
clips silently. The transport is handed in; the driver never opens a port itself.
"""

from __future__ import annotations

from typing import Any, Callable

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
    "generic": {
        "voltage_setpoint": ("VOLT?", "VOLT {value:.4f}"),
        "current_limit": ("CURR?", "CURR {value:.4f}"),
        "output_enabled": ("OUTP?", "OUTP {value}"),
        "voltage": ("MEAS:VOLT?", None),
        "current": ("MEAS:CURR?", None),
    },
    "rigol_dp800": {
        "voltage_setpoint": (":SOUR{ch}:VOLT?", ":SOUR{ch}:VOLT {value:.3f}"),
        "current_limit": (":SOUR{ch}:CURR?", ":SOUR{ch}:CURR {value:.3f}"),
        "output_enabled": (":OUTP? CH{ch}", ":OUTP CH{ch},{value}"),
        "voltage": (":MEAS:VOLT? CH{ch}", None),
        "current": (":MEAS:CURR? CH{ch}", None),
    },
    "keysight_e36xx": {                          # E36312A / E36313A channel-list syntax
        "voltage_setpoint": ("VOLT? (@{ch})", "VOLT {value:.4f},(@{ch})"),
        "current_limit": ("CURR? (@{ch})", "CURR {value:.4f},(@{ch})"),
        "output_enabled": ("OUTP? (@{ch})", "OUTP {value},(@{ch})"),
        "voltage": ("MEAS:VOLT? (@{ch})", None),
        "current": ("MEAS:CURR? (@{ch})", None),
    },
}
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
