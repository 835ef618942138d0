"""A board running smasense's firmware (docs/firmware.md), driven over its line protocol: the handshake,
arming with a duty cap, each channel's duty, and the board-timed stream (its latest sample, the lines it
lost, the garbled ones, its trips and its resets).

The link is anything that moves bytes (:class:`ByteLink`): a serial port on a bench, the firmware's host
build in the loop (``smasense.emulate.board``). Nothing here blocks on the link except :meth:`Board.command`,
which waits for the board's answer within a bound.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Protocol

from smasense.rig.base import RigError

PROTOCOL = 1


class BoardError(RigError):
    """The board is not the one the rig file names, did not answer, or refused a command."""


class ByteLink(Protocol):
    def write(self, data: bytes) -> None: ...
    def read(self) -> bytes: ...          # whatever has arrived; b"" when nothing has


def checksum(text: str) -> str:
    """The two hex digits a line carries after ``*``: the XOR of its bytes before the ``*``."""
    x = 0
    for b in text.encode("ascii", errors="replace"):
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


@dataclass(frozen=True)
class Identity:
    """The board's answer to ``ID``."""

    version: str
    protocol: int
    board: str
    role: str
    channels: int
    thermocouples: int            # bit k: thermocouple k found at start
    current_sensors: int          # bit c: channel c's current sensor found
    load_cell: bool
    pwm_hz: int
    sense_pulse_us: int

    @classmethod
    def parse(cls, line: Line) -> "Identity":
        if line.tag != "ID" or len(line.fields) < 3 or line.fields[0] != "smasense-board":
            raise BoardError(f"not a smasense board's identification: {line}")
        kv = dict(f.split("=", 1) for f in line.fields[2:] if "=" in f)
        try:
            return cls(line.fields[1], int(kv["protocol"]), kv["board"], kv["role"], int(kv["channels"]),
                       int(kv["thermocouples"]), int(kv["current_sensors"]), kv["load_cell"] == "1",
                       int(kv["pwm_hz"]), int(kv["sense_pulse_us"]))
        except (KeyError, ValueError) as exc:
            raise BoardError(f"the board's identification lacks {exc}: {line}") from None

    def public(self) -> dict:
        return dict(self.__dict__)


def _number(text: str) -> int | None:
    """A field's integer, None for ``-`` (no value) or anything that is not one: never a guess."""
    if text == "-":
        return None
    try:
        return int(text)
    except ValueError:
        return None


@dataclass
class Sample:
    """The latest fast line: the board's time (us), its flags and per channel the applied duty (0..1),
    the bus voltage (V) and the on-phase current (A)."""

    seq: int
    t_us: int
    armed: bool
    silent: bool
    tripped: int                  # bit c: channel c tripped
    duty: list[float | None]
    bus_V: list[float | None]
    current_A: list[float | None]


@dataclass
class Board:
    """The driver: feed it the link's bytes (:meth:`poll`), read its latest state."""

    link: ByteLink
    identity: Identity | None = None
    sample: Sample | None = None
    T_C: list[float | None] = field(default_factory=list)
    force_N: float | None = None
    bend_counts: int | None = None
    board_garbled: int = 0              # lines the board rejected (its count)
    garbled: int = 0                    # lines from the board that failed their frame or checksum here
    lost: int = 0                       # sample lines missing from the sequence
    resets: int = 0                     # identifications seen after the first: the board restarted
    trips: dict[int, str] = field(default_factory=dict)
    errors: deque = field(default_factory=lambda: deque(maxlen=50))    # [ERR] lines not yet taken
    answers: deque = field(default_factory=lambda: deque(maxlen=50))
    _partial: str = ""
    _asked_id: bool = False
    _id_seen: bool = False

    def poll(self) -> None:
        text = self._partial + self.link.read().decode("ascii", errors="replace")
        *whole, self._partial = text.split("\n")
        if len(self._partial) > 256:              # no newline for too long: garbage
            self._partial = ""
            self.garbled += 1
        for raw in whole:
            line = Line.parse(raw.rstrip("\r"))
            if line is None:
                self.garbled += 1
                continue
            self._take(line)

    def _take(self, line: Line) -> None:
        tag, f = line.tag, line.fields
        if tag == "S":
            self._sample(f)
        elif tag == "T":
            n = len(f) - 4                          # t_us, a thermocouple each, force, bend, garbled
            values = [_number(x) for x in f]
            if n < 0 or values[0] is None:
                self.garbled += 1
                return
            self.T_C = [None if v is None else v / 100.0 for v in values[1:1 + n]]
            mN = values[1 + n]
            self.force_N = None if mN is None else mN / 1000.0
            self.bend_counts = values[2 + n]
            self.board_garbled = values[3 + n] or 0
        elif tag == "TRIP" and len(f) >= 2 and (c := _number(f[0])) is not None:
            self.trips[c] = f[1]
        elif tag == "ID":
            if self.identity is not None and not self._asked_id:
                self.resets += 1                    # unasked: the board has restarted, disarmed
                self.trips.clear()
            self._asked_id = False
            self.identity = Identity.parse(line)
            self._id_seen = True
        elif tag in ("OK", "ERR"):
            self.answers.append(line)
            if tag == "ERR":
                self.errors.append(line)

    def _sample(self, f: tuple[str, ...]) -> None:
        n = (len(f) - 3) // 3
        values = [_number(x) for x in f]
        if len(f) < 3 or len(f) != 3 + 3 * n or values[0] is None or values[1] is None or values[2] is None:
            self.garbled += 1
            return
        seq, t_us, flags = values[0], values[1], values[2]
        if self.sample is not None and seq > self.sample.seq + 1:
            self.lost += seq - self.sample.seq - 1
        ch = [values[3 + 3 * c: 6 + 3 * c] for c in range(n)]
        self.sample = Sample(seq, t_us, bool(flags & 0x80), bool(flags & 0x40), flags & 0x3F,
                             [None if d is None else d / 1000.0 for d, _, _ in ch],
                             [None if v is None else v / 1000.0 for _, v, _ in ch],
                             [None if i is None else i / 1000.0 for _, _, i in ch])

    def send(self, command: str, *args: int) -> None:
        self.link.write(frame(command, *args))

    def command(self, command: str, *args: int, timeout_s: float = 2.0,
                pump: Callable[[], None] | None = None) -> Line:
        """Send a command and wait for its answer (``pump`` moves the link between polls: the host build's
        clock; a serial port needs none). An ``[ERR]`` answer is a :class:`BoardError`."""
        self.answers.clear()
        if command == "ID":
            self._asked_id, self._id_seen = True, False
        self.send(command, *args)
        deadline = time.monotonic() + timeout_s
        while True:
            if pump is not None:
                pump()
            else:
                time.sleep(0.005)
            self.poll()
            if command == "ID" and self._id_seen:
                return Line("ID", ())
            for line in list(self.answers):
                if line.fields[:1] == (command,):
                    self.answers.remove(line)
                    if line.tag == "ERR":
                        raise BoardError(f"the board refused {command} {list(args)}: {' '.join(line.fields[1:])}")
                    return line
            if time.monotonic() > deadline:
                raise BoardError(f"the board did not answer {command} within {timeout_s} s")
