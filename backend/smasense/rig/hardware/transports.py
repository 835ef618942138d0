"""Transports: how bytes reach an instrument. Drivers receive one and never open ports themselves.

A transport is made without touching anything; :meth:`open` connects (the rig's ``connect()`` step).
After a failure it closes itself and reopens on the next use, at most once every ``retry_s``: a
dropped connection comes back by itself when the instrument does, and fails fast while it does not.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from typing import Protocol

from smasense.rig.base import DeviceNotConnectedError

log = logging.getLogger(__name__)


class Transport(Protocol):
    def open(self) -> None: ...
    def write(self, command: str) -> None: ...
    def query(self, command: str) -> str: ...
    def close(self) -> None: ...


class _Reconnecting:
    """Open on demand, close on failure, reopen at most once every ``retry_s``."""

    retry_s = 1.0
    what = "device"

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._handle = None
        self._opened_once = False
        self._next_try = 0.0
        self.reconnects = 0

    def _connect(self):                       # -> the open handle; raises on failure
        raise NotImplementedError

    def _disconnect(self, handle) -> None:
        raise NotImplementedError

    def open(self) -> None:
        with self._lock:
            self._ensure(force=True)

    def _ensure(self, force: bool = False):
        if self._handle is not None:
            return self._handle
        if not self._opened_once and not force:
            raise DeviceNotConnectedError(f"{self.what} is not connected. Try calling connect() first")
        now = time.monotonic()
        if not force and now < self._next_try:
            raise DeviceNotConnectedError(
                f"{self.what} lost; next reconnection attempt in {self._next_try - now:.1f} s"
            )
        self._next_try = now + self.retry_s
        self._handle = self._connect()
        if self._opened_once:
            self.reconnects += 1
        self._opened_once = True
        return self._handle

    def _fail(self, message: str, exc: Exception):
        handle, self._handle = self._handle, None
        if handle is not None:
            try:
                self._disconnect(handle)
            except Exception as close_exc:    # the link is already broken: say so, keep the first error
                log.warning("%s: closing the broken link failed too: %s", self, close_exc)
        return DeviceNotConnectedError(f"{message}: {exc}")

    def close(self) -> None:
        with self._lock:
            handle, self._handle = self._handle, None
            self._opened_once = False
            if handle is not None:
                try:
                    self._disconnect(handle)
                except Exception as exc:          # closing at shutdown: nothing more to do than say so
                    log.warning("%s: closing failed: %s", self, exc)


class VisaTransport(_Reconnecting):
    """A PyVISA resource: hardware (``@py``, NI-VISA, ``TCPIP::host::port::SOCKET``) or pyvisa-sim (``file.yaml@sim``)."""  # noqa: E501

    def __init__(self, resource: str, *, backend: str = "@py", timeout_ms: int = 500,
                 read_termination: str = "\n", write_termination: str = "\n") -> None:
        super().__init__()
        self.resource, self.backend, self.timeout_ms = resource, backend, timeout_ms
        self.terminations = (read_termination, write_termination)
        self.what = f"VISA resource {resource!r}"

    def _connect(self):
        import pyvisa

        try:
            rm = pyvisa.ResourceManager(self.backend)
            res = rm.open_resource(self.resource, timeout=self.timeout_ms, read_termination=self.terminations[0],
                                   write_termination=self.terminations[1])
        except Exception as exc:  # pyvisa raises many kinds; the operator needs one clear message
            raise DeviceNotConnectedError(
                f"cannot open VISA resource {self.resource!r} ({self.backend}): {exc}"
            ) from exc
        if self.resource.upper().endswith("::SOCKET"):
            # a raw socket: no Nagle delay on our short commands (NI-VISA's default; pyvisa-py leaves it off,
            # and a query then waits on the instrument's delayed ACK: ~20 ms a query at 100 Hz, see bench/)
            _no_nagle(res)
        return rm, res

    def _disconnect(self, handle) -> None:
        rm, res = handle
        res.close()
        rm.close()

    def write(self, command: str) -> None:
        with self._lock:
            _, res = self._ensure()
            try:
                res.write(command)
            except Exception as exc:
                raise self._fail(f"VISA write {command!r} failed", exc) from exc

    def query(self, command: str) -> str:
        with self._lock:
            _, res = self._ensure()
            try:
                return res.query(command).strip()
            except Exception as exc:
                raise self._fail(f"VISA query {command!r} failed", exc) from exc


def _no_nagle(res) -> None:
    """TCP_NODELAY on a pyvisa-py socket session (its attribute API refuses VI_ATTR_TCPIP_NODELAY)."""
    import socket

    try:
        sock = res.visalib.sessions[res.session].interface
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    except (AttributeError, KeyError, OSError) as exc:     # another VISA library: it sets its own default
        log.info("could not set TCP_NODELAY on %s: %s", res.resource_name, exc)


class SerialTransport(_Reconnecting):
    """A line-based serial device (pyserial): one command line out, one reply line back."""

    def __init__(self, port: str, *, baudrate: int = 115200, timeout_s: float = 0.5) -> None:
        super().__init__()
        self.port, self.baudrate, self.timeout_s = port, baudrate, timeout_s
        self.what = f"serial port {port!r}"

    def _connect(self):
        import serial

        try:
            return serial.serial_for_url(self.port, baudrate=self.baudrate, timeout=self.timeout_s)
        except Exception as exc:
            raise DeviceNotConnectedError(f"cannot open serial port {self.port!r}: {exc}") from exc

    def _disconnect(self, handle) -> None:
        handle.close()

    def write(self, command: str) -> None:
        with self._lock:
            ser = self._ensure()
            try:
                ser.write((command + "\n").encode())
            except Exception as exc:
                raise self._fail(f"serial write to {self.port} failed", exc) from exc

    def query(self, command: str) -> str:
        with self._lock:
            ser = self._ensure()
            try:
                ser.reset_input_buffer()
                ser.write((command + "\n").encode())
                line = ser.readline()
            except Exception as exc:
                raise self._fail(f"serial query to {self.port} failed", exc) from exc
        if not line.endswith(b"\n"):       # a silent or half-finished device: the port itself is fine
            raise DeviceNotConnectedError(f"no reply to {command!r} from {self.port} within the timeout")
        return line.decode(errors="replace").strip()


class ScriptedTransport:
    """A fake transport playing a script of exchanges; ``verify()`` fails if any pair went unused.

    ``exchanges``: ``(command, reply)`` pairs; a reply of ``None`` marks a write.
    """

    def __init__(self, exchanges: list[tuple[str, str | None]]) -> None:
        self._script = deque(exchanges)

    def _next(self, command: str, kind: str) -> str | None:
        if not self._script:
            raise AssertionError(f"unexpected {kind} {command!r}: the script is finished")
        expected, reply = self._script.popleft()
        if expected != command:
            raise AssertionError(f"expected {expected!r}, got {kind} {command!r}")
        return reply

    def write(self, command: str) -> None:
        if self._next(command, "write") is not None:
            raise AssertionError(f"{command!r} is a query in the script, not a write")

    def query(self, command: str) -> str:
        reply = self._next(command, "query")
        if reply is None:
            raise AssertionError(f"{command!r} is a write in the script, not a query")
        return reply

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def verify(self) -> None:
        if self._script:
            raise AssertionError(f"{len(self._script)} scripted exchanges unused, next {self._script[0]!r}")
