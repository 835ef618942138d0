"""Transports: how bytes reach an instrument. Drivers receive one and never open ports themselves."""

from __future__ import annotations

import threading
from collections import deque
from typing import Protocol

from ..base import DeviceNotConnectedError


class Transport(Protocol):
    def write(self, command: str) -> None: ...
    def query(self, command: str) -> str: ...
    def close(self) -> None: ...


class VisaTransport:
    """A PyVISA resource: hardware (``@py``, NI-VISA) or pyvisa-sim (``file.yaml@sim``)."""

    def __init__(self, resource: str, *, backend: str = "@py", timeout_ms: int = 500,
                 read_termination: str = "\n", write_termination: str = "\n") -> None:
        import pyvisa

        try:
            self._rm = pyvisa.ResourceManager(backend)
            self._res = self._rm.open_resource(resource, timeout=timeout_ms, read_termination=read_termination,
                                               write_termination=write_termination)
        except Exception as exc:  # pyvisa raises many kinds; the operator needs one clear message
            raise DeviceNotConnectedError(f"cannot open VISA resource {resource!r} ({backend}): {exc}") from exc
        self._lock = threading.Lock()

    def write(self, command: str) -> None:
        with self._lock:
            try:
                self._res.write(command)
            except Exception as exc:
                raise DeviceNotConnectedError(f"VISA write {command!r} failed: {exc}") from exc

    def query(self, command: str) -> str:
        with self._lock:
            try:
                return self._res.query(command).strip()
            except Exception as exc:
                raise DeviceNotConnectedError(f"VISA query {command!r} failed: {exc}") from exc

    def close(self) -> None:
        try:
            self._res.close()
            self._rm.close()
        except Exception:
            pass


class SerialTransport:
    """A line-based serial device (pyserial): one command line out, one reply line back."""

    def __init__(self, port: str, *, baudrate: int = 115200, timeout_s: float = 0.5) -> None:
        import serial

        try:
            self._ser = serial.serial_for_url(port, baudrate=baudrate, timeout=timeout_s)
        except Exception as exc:
            raise DeviceNotConnectedError(f"cannot open serial port {port!r}: {exc}") from exc
        self.port = port
        self._lock = threading.Lock()

    def write(self, command: str) -> None:
        with self._lock:
            self._ser.write((command + "\n").encode())

    def query(self, command: str) -> str:
        with self._lock:
            self._ser.reset_input_buffer()
            self._ser.write((command + "\n").encode())
            line = self._ser.readline()
        if not line.endswith(b"\n"):
            raise DeviceNotConnectedError(f"no reply to {command!r} from {self.port} within the timeout")
        return line.decode(errors="replace").strip()

    def close(self) -> None:
        self._ser.close()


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

    def close(self) -> None:
        pass

    def verify(self) -> None:
        if self._script:
            raise AssertionError(f"{len(self._script)} scripted exchanges unused, next {self._script[0]!r}")
