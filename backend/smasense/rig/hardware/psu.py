"""SCPI programmable power supply: one output channel, the command set a declared profile.

Strict validators: a value outside the range raises; nothing clips silently. Profiles let one
driver serve a generic single-channel SCPI supply and a Rigol DP800 channel.
"""

from __future__ import annotations

from dataclasses import dataclass

from .transports import Transport


class ValidationError(ValueError):
    pass


def strict_range(value: float, lo: float, hi: float, name: str) -> float:
    if not lo <= value <= hi:
        raise ValidationError(f"{name} = {value} outside [{lo}, {hi}]")
    return value


@dataclass(frozen=True)
class ScpiProfile:
    voltage_get: str
    voltage_set: str
    current_get: str
    current_set: str
    output_get: str
    output_set: str
    meas_voltage: str
    meas_current: str
    on: str = "1"
    off: str = "0"


PROFILES = {
    "generic": ScpiProfile("VOLT?", "VOLT {value:.4f}", "CURR?", "CURR {value:.4f}", "OUTP?", "OUTP {value}",
                           "MEAS:VOLT?", "MEAS:CURR?"),
    "rigol_dp800": ScpiProfile(":SOUR{ch}:VOLT?", ":SOUR{ch}:VOLT {value:.3f}", ":SOUR{ch}:CURR?",
                               ":SOUR{ch}:CURR {value:.3f}", ":OUTP? CH{ch}", ":OUTP CH{ch},{value}",
                               ":MEAS:VOLT? CH{ch}", ":MEAS:CURR? CH{ch}", on="ON", off="OFF"),
}


def _on(reply: str) -> bool:
    return reply.strip().upper() in ("1", "ON")


class ScpiPowerSupply:
    """One output channel. ``V_range`` and ``I_range`` are the strict limits the rig allows."""

    def __init__(self, transport: Transport, *, profile: str = "generic", channel: int = 1,
                 V_range: tuple[float, float] = (0.0, 5.0), I_range: tuple[float, float] = (0.0, 3.0)) -> None:
        if profile not in PROFILES:
            raise ValueError(f"unknown SCPI profile {profile!r}; known: {sorted(PROFILES)}")
        self.transport, self.profile, self.channel = transport, PROFILES[profile], channel
        self.V_range, self.I_range = V_range, I_range

    def fmt(self, template: str, **kw) -> str:
        return template.format(ch=self.channel, **kw)

    @property
    def p(self) -> ScpiProfile:
        return self.profile

    @property
    def voltage_setpoint(self) -> float:
        """Programmed output voltage, V."""
        return float(self.transport.query(self.fmt(self.p.voltage_get)))

    @voltage_setpoint.setter
    def voltage_setpoint(self, value: float) -> None:
        strict_range(float(value), *self.V_range, "voltage_setpoint")
        self.transport.write(self.fmt(self.p.voltage_set, value=float(value)))

    @property
    def current_limit(self) -> float:
        """Programmed current limit, A."""
        return float(self.transport.query(self.fmt(self.p.current_get)))

    @current_limit.setter
    def current_limit(self, value: float) -> None:
        strict_range(float(value), *self.I_range, "current_limit")
        self.transport.write(self.fmt(self.p.current_set, value=float(value)))

    @property
    def output_enabled(self) -> bool:
        return _on(self.transport.query(self.fmt(self.p.output_get)))

    @output_enabled.setter
    def output_enabled(self, on: bool) -> None:
        self.transport.write(self.fmt(self.p.output_set, value=self.p.on if on else self.p.off))

    @property
    def voltage(self) -> float:
        """Measured output voltage, V."""
        return float(self.transport.query(self.fmt(self.p.meas_voltage)))

    @property
    def current(self) -> float:
        """Measured output current, A."""
        return float(self.transport.query(self.fmt(self.p.meas_current)))
