"""A bend sensor streamed over a serial line: a microcontroller bridging a Bend Labs sensor sends one
line per reading, unasked (``12.345`` in degrees; a label before the number is allowed: ``angle: 12.345``).

:class:`BendStream` reads the lines on its own thread and keeps the newest good one; the loop asks for
the latest reading no older than ``max_age_s`` (as with the camera), so a slow or silent bridge gives
None, never a stale angle. Lines that do not end in a number, or give an angle outside +-180 deg, are
counted and dropped. The port is reopened after an error, with a back-off.
"""

from __future__ import annotations

import logging
import math
import re
import threading
import time
from pathlib import Path
from typing import Protocol

from pydantic import Field

from smasense.rig.hardware.kinds import Entry, Kind, register

log = logging.getLogger(__name__)

NUMBER = re.compile(rb"(-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)\s*$")


class LineSource(Protocol):
    """Where the lines come from: a serial port (pyserial), or a test's script."""

    def readline(self) -> bytes: ...
    def close(self) -> None: ...


def parse_line(line: bytes) -> float | None:
    """The angle a bridge's line carries (deg), or None for a line that is not one."""
    if not line.endswith(b"\n"):
        return None                          # cut short: half a number is a wrong number
    m = NUMBER.search(line.strip())
    if m is None:
        return None
    value = float(m.group(1))
    return value if math.isfinite(value) and abs(value) <= 180.0 else None


def serial_source(port: str, baudrate: int = 115200, timeout_s: float = 0.2) -> LineSource:
    import serial

    return serial.serial_for_url(port, baudrate=baudrate, timeout=timeout_s)


class BendStream:
    def __init__(self, open_source, *, name: str = "bend sensor", max_age_s: float = 0.1) -> None:
        """``open_source``: a callable that opens the line source (called again to reconnect)."""
        self.open_source, self.name, self.max_age_s = open_source, name, max_age_s
        self.lines = 0
        self.errors = 0
        self._latest: tuple[float, float] | None = None      # (angle, monotonic time received)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._source: LineSource | None = None

    def start(self) -> "BendStream":
        self._thread = threading.Thread(target=self._run, name=f"smasense-{self.name}", daemon=True)
        self._thread.start()
        return self

    def read_latest(self, max_age_s: float | None = None) -> float | None:
        latest = self._latest
        if latest is None or time.monotonic() - latest[1] > (self.max_age_s if max_age_s is None else max_age_s):
            return None
        return latest[0]

    def _run(self) -> None:
        backoff = 0.1
        while not self._stop.is_set():
            try:
                self._source = self.open_source()
                backoff = 0.1
                while not self._stop.is_set():
                    line = self._source.readline()
                    if not line:
                        continue                     # the port's read timeout: nothing sent
                    self.lines += 1
                    value = parse_line(line)
                    if value is None:
                        self.errors += 1
                        if self.errors == 1 or self.errors % 500 == 0:
                            log.warning("%s: unreadable line %r (%d so far)", self.name, line[:40], self.errors)
                        continue
                    self._latest = (value, time.monotonic())
            except Exception as exc:                 # the port failed: reopen it, unless closing
                if self._stop.is_set():
                    break
                self.errors += 1
                log.warning("%s: %s; reopening in %.1f s", self.name, exc, backoff)
                self._close_source()
                self._stop.wait(backoff)
                backoff = min(2 * backoff, 2.0)
        self._close_source()

    def _close_source(self) -> None:
        src, self._source = self._source, None
        if src is not None:
            try:
                src.close()
            except Exception:
                log.debug("closing %s", self.name, exc_info=True)

    def close(self) -> None:
        self._stop.set()
        self._close_source()
        if self._thread is not None:
            self._thread.join(timeout=2)


# --- the rig file's bend sensor (rig/hardware/kinds.py) ----------------------------------------------------------
class BendSpec(Entry):
    """A bend sensor's bridge streaming one line per reading (rig/hardware/bend.py)."""

    port: str
    baudrate: int = 115200
    max_age_s: float = Field(0.1, gt=0, le=5, description="a reading older than this is no reading")


def build_bend(entry: BendSpec, base_dir: Path, label: str = "") -> BendStream:
    return BendStream(lambda: serial_source(entry.port, entry.baudrate), name=f"bend sensor {label}".strip(),
                      max_age_s=entry.max_age_s)


register(Kind("bend_sensor", "limb", BendSpec, "smasense.rig.hardware.bend:build_bend",
              "smasense.emulate.stand_ins:bend_sensors",
              "a limb's bend sensor: a bridge streaming one angle line per reading", slot="bends"))
