"""The board's firmware on the host: the very source of ``firmware/smasense_board`` compiled with g++ as a
shared library, its hardware layer (``hal_host.cpp``) driven from here (docs/firmware.md, "Firmware in the
loop").

:func:`build` compiles it (once per source: the library's name carries the sources' hash), :class:`HostBoard`
runs it on a virtual clock: the serial line both ways in the board's framing, the gates' on-time, the
registers of its INA219s, MCP9600s and HX711 set from the simulator's values.
"""

from __future__ import annotations

import ctypes
import hashlib
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

FIRMWARE = Path(__file__).resolve().parents[3] / "firmware" / "smasense_board"
SOURCES = ("board.cpp", "drivers.cpp", "hal_host.cpp")
HEADERS = ("board.h", "config.h", "drivers.h", "hal.h")


class FirmwareError(RuntimeError):
    """The firmware could not be built or loaded for the host."""


def checksum(text: str) -> str:
    """The two hex digits a line carries after ``*``: the XOR of its bytes before the ``*``."""
    x = 0
    for b in text.encode("ascii"):
        x ^= b
    return f"{x:02X}"


def frame(command: str, *args: int | str) -> bytes:
    """A command line as the board takes it: ``<CMD,arg,...>*HH\\n``."""
    body = "<" + ",".join([command, *map(str, args)]) + ">"
    return f"{body}*{checksum(body)}\n".encode("ascii")


@dataclass(frozen=True)
class Line:
    """One line from the board: ``[TAG]: fields*HH``, its checksum checked."""

    tag: str
    fields: tuple[str, ...]

    @classmethod
    def parse(cls, raw: str) -> "Line | None":
        """The line, or None when its frame or checksum is wrong (such a line is counted, never used)."""
        if len(raw) < 6 or raw[0] != "[" or raw[-3] != "*" or "]:" not in raw:
            return None
        body, cs = raw[:-3], raw[-2:]
        if checksum(body) != cs:
            return None
        tag, _, rest = body[1:].partition("]:")
        return cls(tag, tuple(rest.split()))


def build(out_dir: Path | None = None, compiler: str = "g++") -> Path:
    """The host library of the firmware's current source (built if not already)."""
    if shutil.which(compiler) is None:
        raise FirmwareError(f"{compiler} is not installed: the firmware in the loop needs the host's C++ compiler")
    digest = hashlib.sha256()
    for name in SOURCES + HEADERS:
        digest.update(name.encode() + b"\0" + (FIRMWARE / name).read_bytes())
    out_dir = out_dir or Path(tempfile.gettempdir()) / "smasense-firmware"
    out_dir.mkdir(parents=True, exist_ok=True)
    lib = out_dir / f"libsmasense_board-{digest.hexdigest()[:16]}.so"
    if not lib.exists():
        tmp = lib.with_suffix(f".{id(lib)}.tmp")
        cmd = [compiler, "-std=gnu++11", "-O2", "-Wall", "-Wextra", "-Werror", "-DSMASENSE_HOST", "-shared", "-fPIC",
               "-o", str(tmp), *(str(FIRMWARE / s) for s in SOURCES)]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        if done.returncode != 0:
            raise FirmwareError(f"the firmware did not build for the host:\n{done.stderr[-3000:]}")
        tmp.replace(lib)
    return lib


class HostBoard:
    """One board running the firmware on the host; its clock moves only in :meth:`run`. Each instance loads
    its own copy of the library (a board's state is the library's static state)."""

    def __init__(self, lib: Path) -> None:
        copy = Path(tempfile.mkdtemp(prefix="smasense-board-")) / lib.name
        shutil.copyfile(lib, copy)                 # a second load of one path would share the first's state
        self._lib = L = ctypes.CDLL(str(copy))
        L.sb_run.argtypes = [ctypes.c_uint32, ctypes.c_uint32, ctypes.c_int]
        L.sb_now_us.restype = ctypes.c_uint64
        L.sb_on_time_us.restype = ctypes.c_uint64
        L.sb_on_time_us.argtypes = [ctypes.c_int]
        L.sb_feed.argtypes = [ctypes.c_char_p, ctypes.c_uint32]
        L.sb_take.argtypes = [ctypes.c_char_p, ctypes.c_uint32]
        L.sb_take.restype = ctypes.c_uint32
        L.sb_set_current_sensor.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_uint32, ctypes.c_int32]
        L.sb_set_thermocouple.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int32, ctypes.c_int]
        L.sb_set_load_cell.argtypes = [ctypes.c_int, ctypes.c_int32]
        self.channels = int(L.sb_channels())
        self._partial = ""
        self.garbled_out = 0                       # lines from the board that failed their checksum

    # the simulator's side: what each chip reads
    def current_sensor(self, channel: int, bus_V: float, current_A: float, present: bool = True) -> None:
        self._lib.sb_set_current_sensor(channel, int(present), int(round(bus_V * 1000)), int(round(current_A * 1000)))

    def thermocouple(self, k: int, T_C: float | None, *, status: int = 0, present: bool = True) -> None:
        """``status``: the MCP9600's STATUS register (0x10 an open junction, 0x20 a short)."""
        self._lib.sb_set_thermocouple(k, int(present), int(round((T_C or 0.0) * 100)), status)

    def load_cell(self, raw: int | None) -> None:
        self._lib.sb_set_load_cell(int(raw is not None), int(raw or 0))

    def reset(self) -> None:
        self._lib.sb_reset()

    def run(self, seconds: float, step_us: int = 50, hung: bool = False) -> None:
        self._lib.sb_run(int(round(seconds * 1e6)), step_us, int(hung))

    @property
    def now_s(self) -> float:
        return self._lib.sb_now_us() / 1e6

    @property
    def resets(self) -> int:
        return int(self._lib.sb_resets())

    def gate(self, channel: int) -> bool:
        return bool(self._lib.sb_gate(channel))

    def on_time_s(self, channel: int) -> float:
        return self._lib.sb_on_time_us(channel) / 1e6

    def write(self, data: bytes) -> None:
        self._lib.sb_feed(data, len(data))

    def send(self, command: str, *args: int | str) -> None:
        self.write(frame(command, *args))

    def read_bytes(self) -> bytes:
        buf = ctypes.create_string_buffer(65536)
        n = self._lib.sb_take(buf, len(buf))
        return buf.raw[:n]

    def lines(self) -> list[Line]:
        """The whole lines the board has written since the last call, each checked."""
        text = self._partial + self.read_bytes().decode("ascii", errors="replace")
        *whole, self._partial = text.split("\n")
        out = []
        for raw in whole:
            line = Line.parse(raw)
            if line is None:
                self.garbled_out += 1
            else:
                out.append(line)
        return out
