"""Line-protocol sensors on pseudo-terminals: a thermocouple amplifier (``T?`` -> degC or ``OPEN``)
and a force plate (``F?`` -> N), answering from the emulated limb's sensor models; and a bend sensor's
bridge, which streams one line per reading unasked (:class:`StreamingPtyDevice`).

The reply is the sensor's latest conversion (the thermocouple converts at 10 Hz, the plate at
50 Hz, simulated time), with the simulator's noise, lag and quantisation. Faults: ``garbled``
(bytes flipped), ``partial`` (the line cut, no newline), ``silent`` (no reply), ``open`` (the
thermocouple reports an open junction).
"""

from __future__ import annotations

import logging
import os
import random
import threading
import time
import tty
from dataclasses import asdict, dataclass
from typing import Callable

log = logging.getLogger(__name__)


@dataclass
class LineFaults:
    garbled: bool = False
    partial: bool = False
    silent: bool = False
    open: bool = False           # thermocouple only: an open junction


class PtyDevice:
    """A device on a pseudo-terminal: ``path`` is what pyserial opens."""

    def __init__(self, name: str, query: bytes, value: Callable[[], float | None], fmt: str,
                 none_reply: str, seed: int | None = None) -> None:
        self.name, self.query, self.value, self.fmt, self.none_reply = name, query, value, fmt, none_reply
        self.faults = LineFaults()
        self.queries = 0
        self._rng = random.Random(seed)
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"emulate-{name}", daemon=True)

    def start(self) -> "PtyDevice":
        self._thread.start()
        return self

    def entry(self) -> dict:
        """The rig file's entry the host reads this device by."""
        return {"port": self.path, "timeout_s": 0.2}

    def served(self) -> int:
        return self.queries

    def where(self) -> str:
        return self.path

    def set_faults(self, **changes) -> dict:
        for key, value in changes.items():
            if not hasattr(self.faults, key):
                raise ValueError(f"unknown fault {key!r} for the {self.name}")
            setattr(self.faults, key, bool(value))
        return asdict(self.faults)

    def reply(self) -> bytes | None:
        f = self.faults
        if f.silent:
            return None
        v = None if f.open else self.value()
        text = (self.fmt.format(v) if v is not None else self.none_reply).encode()
        if f.garbled:
            b = bytearray(text)
            for k in range(len(b)):
                if self._rng.random() < 0.5:
                    b[k] = self._rng.choice(b"#$%&*?@!~^")
            return bytes(b) + b"\n"
        if f.partial:
            return text[: max(1, len(text) // 2)]           # no newline: the reader times out
        return text + b"\n"

    def _run(self) -> None:
        buf = b""
        while not self._stop.is_set():
            try:
                chunk = os.read(self.master, 256)
            except OSError:                  # the pty was closed (close()): this device's thread ends
                return
            if not chunk:
                return
            buf += chunk
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                if line.strip() != self.query:
                    continue
                self.queries += 1
                out = self.reply()
                if out is not None:
                    try:
                        os.write(self.master, out)
                    except OSError:          # the pty was closed: the thread ends
                        return

    def close(self) -> None:
        self._stop.set()
        _close_end(self._slave)
        self._thread.join(timeout=2)
        _close_end(self.master)


def _close_end(fd: int) -> None:
    """Close one end of the pty; one closed already (a second ``close``) has nothing left to release."""
    try:
        os.close(fd)
    except OSError as exc:
        log.debug("pty end %d already closed: %s", fd, exc)


class StreamingPtyDevice(PtyDevice):
    """A device that sends a line per reading at ``rate_hz`` (wall time) without being asked, as a
    microcontroller bridging a Bend Labs sensor does. The faults are a query device's: garbled bytes,
    a line cut short, silence."""

    def __init__(self, name: str, value: Callable[[], float | None], fmt: str, rate_hz: float = 100.0,
                 seed: int | None = None) -> None:
        super().__init__(name, b"", value, fmt, "ERR", seed)
        self.period_s = 1.0 / rate_hz
        self.lines_sent = 0

    def entry(self) -> dict:
        return {"port": self.path}

    def served(self) -> int:
        return self.lines_sent

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            out = self.reply()
            if out is not None:
                try:
                    os.write(self.master, out)
                    self.lines_sent += 1
                except OSError:              # the pty was closed: the thread ends
                    return
            next_t += self.period_s
            self._stop.wait(max(0.0, next_t - time.monotonic()))

