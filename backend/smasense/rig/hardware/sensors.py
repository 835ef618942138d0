"""Line-protocol sensors on a transport: a thermocouple amplifier and a force plate.

A microcontroller answers one query line with one value line: ``T?`` -> ``23.25`` (degC; ``OPEN``
when the junction is open), ``F?`` -> ``0.0123`` (N). Anything else is an error for that reading.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

from pydantic import Field

from smasense.rig.base import DeviceNotConnectedError
from smasense.rig.hardware.kinds import Entry, Kind, register
from smasense.rig.hardware.transports import SerialTransport, Transport

log = logging.getLogger(__name__)


class LineSensor:
    def __init__(self, transport: Transport, query: str, *, name: str, unit: str,
                 plausible: tuple[float, float]) -> None:
        self.transport, self.query_cmd, self.name, self.unit, self.plausible = transport, query, name, unit, plausible
        self.errors = 0

    def start(self) -> "LineSensor":
        """Open its transport (a sensor beside a board, which has no transports of its own to open)."""
        self.transport.open()
        return self

    def close(self) -> None:
        self.transport.close()

    def read(self) -> float | None:
        """The value, or None when the device reports a fault or says something unreadable."""
        try:
            reply = self.transport.query(self.query_cmd)
        except DeviceNotConnectedError as exc:
            self.errors += 1
            log.warning("%s: %s", self.name, exc)
            return None
        try:
            value = float(reply)
        except ValueError:
            self.errors += 1
            if self.errors == 1 or self.errors % 100 == 0:
                log.warning("%s replied %r to %r", self.name, reply[:40], self.query_cmd)
            return None
        lo, hi = self.plausible
        if not (math.isfinite(value) and lo <= value <= hi):
            self.errors += 1
            return None
        return value


def thermocouple(transport: Transport, query: str = "T?") -> LineSensor:
    return LineSensor(transport, query, name="thermocouple", unit="degC", plausible=(-50.0, 500.0))


def force_plate(transport: Transport, query: str = "F?") -> LineSensor:
    return LineSensor(transport, query, name="force plate", unit="N", plausible=(-50.0, 50.0))


# --- the rig file's line sensors (rig/hardware/kinds.py) ---------------------------------------------------------
class SerialSpec(Entry):
    """A line sensor on a serial port: one query line, one value line."""

    port: str
    baudrate: int = 115200
    query: str | None = None
    timeout_s: float = Field(0.5, gt=0, le=10)


def build_thermocouple(entry: SerialSpec, base_dir: Path, label: str = "") -> LineSensor:
    return thermocouple(SerialTransport(entry.port, baudrate=entry.baudrate, timeout_s=entry.timeout_s),
                        entry.query or "T?")


def build_force_plate(entry: SerialSpec, base_dir: Path, label: str = "") -> LineSensor:
    return force_plate(SerialTransport(entry.port, baudrate=entry.baudrate, timeout_s=entry.timeout_s),
                       entry.query or "F?")


register(Kind("thermocouple", "actuator", SerialSpec, "smasense.rig.hardware.sensors:build_thermocouple",
              "smasense.emulate.stand_ins:thermocouples", "a coil's thermocouple: T? -> degC (OPEN)",
              slot="thermocouples"))
register(Kind("force_plate", "limb", SerialSpec, "smasense.rig.hardware.sensors:build_force_plate",
              "smasense.emulate.stand_ins:force_plates", "a limb's force plate: F? -> N", slot="plates"))
