"""A board running smasense's firmware (docs/firmware.md), driven over its line protocol: the handshake,
arming with a duty cap, each channel's duty, and the board-timed stream (its latest sample, the lines it
lost, the garbled ones, its trips and its resets).

The link is anything that moves bytes (:class:`ByteLink`): a serial port on a bench, the firmware's host
build in the loop (``smasense.emulate.board``). Nothing here blocks on the link except :meth:`Board.command`,
which waits for the board's answer within a bound.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Protocol

from pydantic import Field

from smasense.layout import Layout
from smasense.rig.base import Reading, RigDescription, RigError, SimControls
from smasense.rig.hardware.kinds import Entry, Kind, register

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


# what each field of the board's lines can be, in its own units: a value outside is no value (and counted)
RANGES = {"duty": (0, 1000), "bus_mV": (0, 32_000), "current_mA": (-3_300, 3_300), "T_centi": (-5_000, 40_000),
          "force_mN": (-50_000, 50_000), "bend": (0, 1023)}


def _within(value: int | None, what: str) -> tuple[int | None, bool]:
    """``value`` if it is in its field's range, else None; and whether it was refused."""
    if value is None:
        return None, False
    lo, hi = RANGES[what]
    return (value, False) if lo <= value <= hi else (None, True)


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
    out_of_range: int = 0               # values outside what their field can be: taken as no value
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
            T = [self._checked(v, "T_centi") for v in values[1:1 + n]]
            self.T_C = [None if v is None else v / 100.0 for v in T]
            mN = self._checked(values[1 + n], "force_mN")
            self.force_N = None if mN is None else mN / 1000.0
            self.bend_counts = self._checked(values[2 + n], "bend")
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
        ch = [(self._checked(values[3 + 3 * c], "duty"), self._checked(values[4 + 3 * c], "bus_mV"),
               self._checked(values[5 + 3 * c], "current_mA")) for c in range(n)]
        self.sample = Sample(seq, t_us, bool(flags & 0x80), bool(flags & 0x40), flags & 0x3F,
                             [None if d is None else d / 1000.0 for d, _, _ in ch],
                             [None if v is None else v / 1000.0 for _, v, _ in ch],
                             [None if i is None else i / 1000.0 for _, _, i in ch])

    def _checked(self, value: int | None, what: str) -> int | None:
        kept, refused = _within(value, what)
        self.out_of_range += refused
        return kept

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


def duty_permille(V: float, supply_V: float, cap: float) -> int:
    """The duty that gives a coil the mean power ``V`` would from a supply: ``d = (V / V_s)^2``, at most the
    cap, in the board's permille."""
    d = min(max(float(V), 0.0) / supply_V, 1.0) ** 2
    return min(int(round(d * 1000)), int(round(cap * 1000)))


def effective(duty: float | None, bus_V: float | None, current_A: float | None) -> tuple[float | None, float | None]:
    """A channel's voltage and current as a supply's readback would give them: their effective values over the
    period, ``V_s sqrt(d)`` and ``i_on sqrt(d)`` (so ``R = V / i`` is the on-phase ratio); 0 when off."""
    if duty == 0:
        return 0.0, 0.0
    if duty is None or bus_V is None or current_A is None:
        return None, None
    root = math.sqrt(duty)
    return bus_V * root, current_A * root


class BoardRig:
    """A rig whose coils a smasense board drives (docs/firmware.md), behind the Rig protocol: each actuator
    on a board channel, the loop's volts as duty (:func:`duty_permille`), the board's measurements as a
    supply's would read (:func:`effective`), its thermocouples and its load cell (the force plate of
    ``plate_limb``). The angle, the bend and any other limb's force come from ``limb_values()`` (the rig's
    cameras and bend sensors, or a simulator). A board trip, a board reset or a refused command is the
    reading's fault, with its cause.

    ``before_read`` runs first in every read (the firmware in the loop advances the board and the simulated
    limb there); ``pump`` moves the link while a connect-time command waits for its answer."""

    def __init__(self, layout: Layout, link: ByteLink, *, channels: dict[str, int], supply_V: float, clock,
                 cap: float = 1.0, T_trip_C: float = 150.0, silence_ms: int = 250, stream_hz: int = 100,
                 R_nominal_ohm: float = 1.8, A_s_C: float = 88.0, thermocouple_lag_s: float = 0.0,
                 name: str = "board rig", plate_limb: str | None = None,
                 limb_values: Callable[[], dict] | None = None, before_read: Callable[[], None] | None = None,
                 pump: Callable[[], None] | None = None, has_bend: bool = False,
                 load_cell_counts_per_N: int | None = None, expect: dict | None = None,
                 details: dict | None = None, instruments: tuple = ()) -> None:
        missing = [a.name for a in layout.actuators if a.name not in channels]
        if missing:
            raise ValueError(f"actuators {missing} need a board channel")
        self.layout, self.driver, self.clock = layout, Board(link), clock
        self.sim: SimControls | None = None       # a bench of smasense emulate's: its controls
        self.channels, self.V_s, self.cap = dict(channels), float(supply_V), float(cap)
        self.name, self.R_nominal_ohm, self.A_s_C, self.lag_s = name, R_nominal_ohm, A_s_C, thermocouple_lag_s
        self.plate_limb = plate_limb
        self._limb_values = limb_values or dict
        self._before_read = before_read
        self._has_bend = has_bend
        self._details = details or {}
        col = layout.column
        self._act = [(a.name, self.channels[a.name], col("V", a.name), col("i", a.name), col("T", a.name))
                     for a in layout.actuators]
        self._limbs = [(limb.name, col("theta", limb.name), col("F_ext", limb.name), col("bend", limb.name))
                       for limb in layout.limbs]
        self._pump, self._expect, self._counts = pump, expect or {}, load_cell_counts_per_N
        self._T_trip_C, self._silence_ms, self._stream_hz = T_trip_C, silence_ms, stream_hz
        self._instruments = instruments          # the cameras and bend sensors beside the board (start, close)
        self._resets = 0

    TARE_WAIT_S = 1.0     # an HX711's first conversion: 400 ms of settling after power-up at 10 SPS (its datasheet)

    def _tare(self, pump) -> None:
        """TARE once the load cell has a first reading: the board refuses it (``no_load_cell``) until then, and
        a host that connects at once after the board's reset asks before the HX711 has settled. A board with no
        load cell refuses it still after ``TARE_WAIT_S``: that refusal stands."""
        deadline = time.monotonic() + self.TARE_WAIT_S
        while True:
            try:
                self.driver.command("TARE", pump=pump)
                return
            except BoardError as exc:
                if "no_load_cell" not in str(exc) or time.monotonic() > deadline:
                    raise
            if pump is None:
                time.sleep(0.02)

    def connect(self) -> "BoardRig":
        """The handshake (a board that is not the one named refuses to start, nothing armed), the load cell's
        tare and scale where the rig file gives one, each channel's trip, the silence timeout, the cap, the
        stream; then the instruments beside it."""
        d, pump = self.driver, self._pump
        d.command("ID", pump=pump)
        ident = d.identity
        if ident is None:
            raise BoardError("the board did not identify itself")
        self._check(ident, self._expect)
        if self._counts is not None:
            self._tare(pump)
            d.command("SCALE", self._counts, pump=pump)
        for _, ch, *_ in self._act:
            d.command("LIMIT", ch, int(round(self._T_trip_C * 100)), pump=pump)
        d.command("SILENCE", self._silence_ms, pump=pump)
        d.command("ARM", int(round(self.cap * 1000)), pump=pump)
        d.command("STREAM", self._stream_hz, pump=pump)
        self._resets = d.resets
        for instrument in self._instruments:
            instrument.start()
        return self

    def _check(self, ident: Identity, expect: dict) -> None:
        """A board that is not the one the rig file names refuses to start, the field named."""
        if ident.protocol != PROTOCOL:
            raise BoardError(f"board.protocol: the board speaks protocol {ident.protocol}, this host {PROTOCOL}")
        if ident.role != "driver":
            raise BoardError(f"board.role: the board answers role {ident.role!r}: coils need a driver board")
        for key, value in expect.items():
            got = getattr(ident, key)
            if got != value:
                raise BoardError(f"board.{key}: the rig file names {value!r}, the board answers {got!r}")
        over = [ch for _, ch, *_ in self._act if ch >= ident.channels]
        if over:
            raise BoardError(f"board channels {over}: the board has {ident.channels}")

    def describe(self) -> RigDescription:
        ident = self.driver.identity
        limbs = [limb.name for limb in self.layout.limbs]
        return RigDescription(
            kind="hardware", name=self.name, V_min_V=0.0, V_max_V=self.V_s * math.sqrt(self.cap),
            R_nominal_ohm=self.R_nominal_ohm, has_force_plate=self.plate_limb is not None, layout=self.layout,
            has_bend=self._has_bend, A_s_C=self.A_s_C, thermocouple_lag_s=self.lag_s,
            details={"board": ident.public() if ident else None, "supply_V": self.V_s, "duty_cap": self.cap,
                     "channels": dict(self.channels), **self._details, "limbs": limbs})

    def status(self) -> dict:
        d = self.driver
        return {"lost": d.lost, "garbled": d.garbled, "board_garbled": d.board_garbled,
                "out_of_range": d.out_of_range, "resets": d.resets,
                "trips": {str(c): cause for c, cause in d.trips.items()},
                "duty": {name: d.sample.duty[ch] for name, ch in self.channels.items() if ch < len(d.sample.duty)}
                if d.sample else None}

    def apply(self, voltages: dict[str, float] | float) -> None:
        if not isinstance(voltages, dict):
            voltages = dict.fromkeys(self.channels, float(voltages))
        unknown = set(voltages) - set(self.channels)
        if unknown:
            raise RigError(f"no actuator {sorted(unknown)} on this board rig ({sorted(self.channels)})")
        for name, V in voltages.items():
            self.driver.send("DUTY", self.channels[name], duty_permille(V, self.V_s, self.cap))

    def read(self) -> Reading:
        if self._before_read is not None:
            self._before_read()
        d = self.driver
        d.poll()
        values: dict[str, float | None] = dict(self._limb_values())
        s = d.sample
        for _, ch, c_V, c_i, c_T in self._act:
            if s is None or ch >= len(s.duty):
                values[c_V] = values[c_i] = None
            else:
                values[c_V], values[c_i] = effective(s.duty[ch], s.bus_V[ch], s.current_A[ch])
            values[c_T] = d.T_C[ch] if ch < len(d.T_C) else None
        for limb, c_theta, c_F, c_bend in self._limbs:
            if limb == self.plate_limb:
                values[c_F] = d.force_N
        fault = None
        if d.trips:
            ch, cause = min(d.trips.items())
            who = next((n for n, c, *_ in self._act if c == ch), f"channel {ch}")
            fault = f"board: channel {ch} ({who}) tripped: {cause.replace('_', ' ')}"
        elif d.resets > self._resets:
            fault = "board: it restarted (watchdog or power): every output off, disarmed"
        elif d.errors:
            fault = f"board: refused {' '.join(d.errors.popleft().fields)}"
        return Reading(self.clock.now(), values, fault)

    def close(self) -> None:
        try:
            self.driver.send("DISARM")
        finally:
            for instrument in self._instruments:
                instrument.close()
            closing = getattr(self.driver.link, "close", None)
            if closing is not None:
                closing()


class SerialLink:
    """A board on a serial port (pyserial), read without blocking."""

    def __init__(self, port: str, baudrate: int = 115200) -> None:
        import serial

        try:
            self._s = serial.Serial(port, baudrate=baudrate, timeout=0, write_timeout=0.5)
        except (serial.SerialException, OSError) as exc:
            raise BoardError(f"board.port: cannot open {port}: {exc}") from None

    def write(self, data: bytes) -> None:
        self._s.write(data)

    def read(self) -> bytes:
        n = self._s.in_waiting
        return self._s.read(n) if n else b""

    def close(self) -> None:
        self._s.close()


# --- the rig file's board (rig/hardware/kinds.py) ----------------------------------------------------------------
class BoardSpec(Entry):
    """A board running smasense's firmware (docs/firmware.md) that drives the coils: [board] with
    [[actuators]] on its channels and [[limbs]]."""

    port: str
    baudrate: int = 115200
    supply_V: float = Field(..., gt=0, le=60, description="the gates' supply voltage, V")
    cap: float = Field(1.0, gt=0, le=1, description="the duty cap set at ARM (it cannot rise while armed)")
    T_trip_C: float = Field(150.0, ge=40, le=200, description="each channel's on-board temperature trip, degC")
    silence_ms: int = Field(250, ge=10, le=500, description="host silence before every channel is floored, ms")
    stream_hz: int = Field(100, ge=50, le=200, description="the board's sample rate")
    plate_limb: str | None = Field(None, description="the limb whose force plate is the board's load cell")
    counts_per_N: int | None = Field(None, ge=1, description="the load cell's scale; given: tared at connect")
    channels: int | None = Field(None, ge=1, le=8, description="the channel count the handshake must answer")
    version: str | None = Field(None, description="the firmware version the handshake must answer")


def check_board_form(spec) -> None:
    """[board] with [[actuators]] on its channels (0..3, one each) and [[limbs]]; the board reads every coil's
    thermocouple and current itself, and its load cell is ``plate_limb``'s force plate."""
    b = spec.entry("board")
    if not (spec.actuators and spec.limbs):
        raise ValueError("a [board] rig needs [[actuators]] and [[limbs]]")
    for a in spec.actuators:
        if a.supply is not None or a.entry("thermocouple") is not None:
            raise ValueError(f"actuator {a.name}: on a [board] rig its supply and thermocouple are the board's")
        if a.channel > 3:
            raise ValueError(f"actuator {a.name}: board channels are 0..3")
    channels = [a.channel for a in spec.actuators]
    if len(set(channels)) != len(channels):
        raise ValueError("two actuators on one board channel")
    limbs = {limb.name for limb in spec.limbs}
    if b.plate_limb is not None and b.plate_limb not in limbs:
        raise ValueError(f"board.plate_limb {b.plate_limb!r} is not one of the limbs {sorted(limbs)}")
    if any(limb.entry("force_plate") for limb in spec.limbs if limb.name == b.plate_limb):
        raise ValueError(f"limb {b.plate_limb}: its plate is the board's load cell, not a [force_plate]")


def board_voltages(spec) -> list[float]:
    """The most a channel applies, as a supply's voltage would give the same power: V_s sqrt(cap)."""
    b = spec.entry("board")
    return [b.supply_V * b.cap ** 0.5]


def build_board_rig(spec, *, base_dir) -> "BoardRig":
    """A [board] rig: its coils on the board's channels over its serial port, per limb a camera and a bend
    sensor when given (the board's load cell is ``plate_limb``'s force plate)."""
    from smasense.rig.base import WallClock
    from smasense.rig.hardware.description import build_sensors, emulator_controls

    b = spec.entry("board")
    layout = spec.layout()
    sensors = build_sensors(spec.parts(), base_dir, levels=("limb",))
    cameras, bends, plates = sensors.of("cameras"), sensors.of("bends"), sensors.of("plates")
    col = layout.column
    cols = {limb.name: (col("theta", limb.name), col("bend", limb.name), col("F_ext", limb.name))
            for limb in layout.limbs}

    def limb_values() -> dict:
        out: dict[str, float | None] = {}
        for limb, (c_theta, c_bend, c_F) in cols.items():
            cam = cameras.get(limb)
            out[c_theta] = cam.read_latest() if cam else None
            out[c_bend] = bends[limb].read_latest() if limb in bends else None
            if limb in plates:                 # another limb's plate on its own port (the board's is its load cell)
                out[c_F] = plates[limb].read()
        return out

    expect = {k: v for k, v in (("channels", b.channels), ("version", b.version)) if v is not None}
    rig = BoardRig(layout, SerialLink(b.port, b.baudrate), channels={a.name: a.channel for a in spec.actuators},
                   supply_V=b.supply_V, clock=WallClock(), cap=b.cap, T_trip_C=b.T_trip_C, silence_ms=b.silence_ms,
                   stream_hz=b.stream_hz, R_nominal_ohm=spec.R_nominal_ohm, A_s_C=spec.A_s_C,
                   thermocouple_lag_s=spec.thermocouple_lag_s, name=spec.name, plate_limb=b.plate_limb,
                   limb_values=limb_values, has_bend=len(bends) == len(layout.limbs),
                   load_cell_counts_per_N=b.counts_per_N, expect=expect,
                   instruments=tuple(sensors.devices()))
    controls = emulator_controls(spec)
    if controls is not None:
        rig.sim = controls
    return rig


register(Kind("board", "driver", BoardSpec, "smasense.rig.hardware.board:build_board_rig",
              "smasense.emulate.board:BoardDevice",
              "smasense's firmware on a microcontroller: a PWM channel per coil (docs/firmware.md)",
              config_errors="smasense.rig.hardware.board:BoardError",
              check="smasense.rig.hardware.board:check_board_form",
              voltages="smasense.rig.hardware.board:board_voltages"))
