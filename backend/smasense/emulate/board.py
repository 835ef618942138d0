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
import math
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from smasense.rig.hardware.board import Line, frame

FIRMWARE = Path(__file__).resolve().parents[3] / "firmware" / "smasense_board"
SOURCES = ("board.cpp", "drivers.cpp", "hal_host.cpp")
HEADERS = ("board.h", "config.h", "drivers.h", "hal.h")


class FirmwareError(RuntimeError):
    """The firmware could not be built or loaded for the host."""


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


class HostLink:
    """The board's serial line as a :class:`~smasense.rig.hardware.board.ByteLink`."""

    def __init__(self, board: HostBoard) -> None:
        self.board = board

    def write(self, data: bytes) -> None:
        self.board.write(data)

    def read(self) -> bytes:
        return self.board.read_bytes()


# the load cell on the board's HX711: its zero and its counts per newton (a 1 kg cell at gain 128 gives
# about 2e4 counts per N); the rig tares and scales the board at connect, as a lab does once
LOAD_CELL_ZERO = 84_000
LOAD_CELL_COUNTS_PER_N = 20_000


class Coils:
    """The simulated coils on the board's channels, one PWM period at a time: the simulator's readings into
    the board's chips (each coil's on-phase current at the supply voltage, its thermocouple, the plate's
    force on the load cell), the board run for the period, and its gates' on-time back to the simulated
    supply as the voltage of the same mean power (``V_eff = V_s sqrt(share)``)."""

    PERIOD_S = 0.04                     # the firmware's PWM period (config.h)

    def __init__(self, sim, board: HostBoard, supply_V: float) -> None:
        if len(sim.layout.actuators) > board.channels:
            raise ValueError(f"{len(sim.layout.actuators)} actuators for a board of {board.channels} channels")
        self.sim, self.host, self.V_s = sim, board, float(supply_V)
        layout = sim.layout
        self.names = [a.name for a in layout.actuators]
        d = sim.describe()
        self._col = {base: {n: layout.column(base, n) for n in self.names} for base in ("V", "i", "T")}
        self._plate_col = layout.column("F_ext", layout.limbs[0].name)
        self.junction_status: dict[int, int] = {}    # a fault to inject: channel -> MCP9600 STATUS (0x10 open)
        self._T = [float(d.details.get("T_amb_C") or 25.0)] * len(self.names)
        self._R = [float(d.R_nominal_ohm)] * len(self.names)
        self.applied_V = [0.0] * len(self.names)
        self._before = [0.0] * len(self.names)
        self.last: dict = {}

    def feed(self, values: dict) -> None:
        self.last = values
        col = self._col
        for k, name in enumerate(self.names):
            V, i, T = values.get(col["V"][name]), values.get(col["i"][name]), values.get(col["T"][name])
            steady = abs(self.applied_V[k] - self._before[k]) < 0.02
            if V is not None and i is not None and V > 0.05 and i > 0.01 and steady \
                    and abs(V - self.applied_V[k]) < 0.02:
                # the coil's resistance as the simulated supply measured it, once its readback (10 a second,
                # held between) shows the voltage of the last two periods: never a new V over an old i
                self._R[k] = V / i
            self.host.current_sensor(k, self.V_s, self.V_s / self._R[k])   # what flows while the gate is on
            if T is not None:
                self._T[k] = T
            self.host.thermocouple(k, self._T[k], status=self.junction_status.get(k, 0))
        F = values.get(self._plate_col)
        self.host.load_cell(LOAD_CELL_ZERO + int(round((F or 0.0) * LOAD_CELL_COUNTS_PER_N)))

    def period(self, values: dict, dt: float | None = None) -> list[float]:
        """One period (or ``dt``): the chips fed ``values``, the board run, the supply set; the voltages set."""
        dt = self.PERIOD_S if dt is None else dt
        self.feed(values)
        on0 = [self.host.on_time_s(k) for k in range(len(self.names))]
        self.host.run(dt)
        share = [(self.host.on_time_s(k) - on0[k]) / dt for k in range(len(self.names))]
        V_eff = [min(self.V_s * math.sqrt(max(x, 0.0)), self.sim.params.V_max_V) for x in share]
        self.sim.apply(dict(zip(self.names, V_eff)))
        self._before, self.applied_V = self.applied_V, V_eff
        return V_eff


class FirmwareInLoopRig:
    """The simulated limb with the board's firmware between it and the loop: a
    :class:`~smasense.rig.hardware.board.BoardRig` over the firmware's host build, whose gates drive the
    simulated coils (:class:`Coils`), in lockstep one PWM period at a time up to the rig's clock at each read.
    The camera's angle and the bend sensor come from the simulator, as the emulator's camera serves them."""

    PERIOD_S = Coils.PERIOD_S

    def __init__(self, sim, board: HostBoard, *, clock, supply_V: float | None = None, cap: float = 1.0,
                 T_trip_C: float = 150.0) -> None:
        from smasense.rig.base import SimClock
        from smasense.rig.hardware.board import BoardRig

        if not isinstance(sim.clock, SimClock) or sim.clock.speed is not None:
            raise ValueError("the simulated rig runs on its own unpaced clock (SimClock(None)): this rig moves it")
        self.physics, self.host, self.clock = sim, board, clock
        self.sim = None                          # the plate and pushes act on the physics (self.physics)
        self.layout = sim.layout
        d = sim.describe()
        self.coils = Coils(sim, board, supply_V or d.V_max_V)
        self.junction_status = self.coils.junction_status
        self.names = self.coils.names
        self._t = 0.0
        self.coils.feed(sim.read().values)
        board.reset()
        self.rig = BoardRig(self.layout, HostLink(board), channels={n: k for k, n in enumerate(self.names)},
                            supply_V=self.coils.V_s, clock=clock, cap=cap, T_trip_C=T_trip_C,
                            R_nominal_ohm=d.R_nominal_ohm, A_s_C=d.A_s_C, thermocouple_lag_s=d.thermocouple_lag_s,
                            name=f"{d.name}, through the board's firmware (in the loop)",
                            plate_limb=self.layout.limbs[0].name, limb_values=self._limb_values,
                            before_read=self._to_now, pump=self._pump, has_bend=d.has_bend,
                            load_cell_counts_per_N=LOAD_CELL_COUNTS_PER_N,
                            details={"firmware_in_the_loop": True, "zeta_N": d.details.get("zeta_N")}).connect()
        self.driver = self.rig.driver
        self._t0 = self.clock.now()

    def _pump(self) -> None:
        """Connect-time: the board runs while it answers (the physics waits; nothing is driven yet)."""
        self.host.run(0.005)

    def _to_now(self) -> None:
        t_end = self.clock.now() - self._t0
        while self._t < t_end - 1e-9:
            dt = min(Coils.PERIOD_S, t_end - self._t)
            self.physics.clock.sleep_until(self._t)
            self.coils.period(self.physics.read().values, dt)
            self._t += dt

    def _limb_values(self) -> dict:
        """What the simulator's cameras, bend sensors and plates read (the board's load cell overrides the
        first limb's plate), and the wire's true temperature, as the simulated rig gives it."""
        keep = [self.layout.column(b, limb.name) for limb in self.layout.limbs for b in ("theta", "F_ext", "bend")]
        keep += [self.layout.column("T_wire", n) for n in self.names]
        return {c: self.coils.last.get(c) for c in keep}

    # --- the Rig protocol ---------------------------------------------------------------------------
    def describe(self):
        return self.rig.describe()

    def status(self) -> dict:
        return self.rig.status()

    def apply(self, voltages) -> None:
        self.rig.apply(voltages)

    def read(self):
        return self.rig.read()

    def close(self) -> None:
        self.rig.close()
        self.host.run(0.01)


class _Tee:
    """What the board wrote, kept for a :class:`~smasense.rig.hardware.board.Board` that only listens."""

    def __init__(self) -> None:
        self.buf = b""

    def write(self, data: bytes) -> None:       # the listener never sends
        pass

    def read(self) -> bytes:
        out, self.buf = self.buf, b""
        return out


class BoardDevice:
    """The board's firmware on a pseudo-terminal beside the emulated limb (``smasense emulate --board``): the
    host build in real time (its timeouts are the server's; the physics may run faster, each PWM period then
    spanning that much more of it), its gates on the simulated coils (:class:`Coils`), its
    serial line at ``path`` for ``serve --rig FILE``. ``state()`` gives each channel's applied duty and the
    board's trips, resets and garbled lines; ``set_faults(open={actuator: bool})`` opens a thermocouple."""

    def __init__(self, bench, lib: Path, supply_V: float | None = None) -> None:
        import os
        import threading
        import tty

        from smasense.rig.hardware.board import Board

        self.bench = bench
        self.host = HostBoard(lib)
        self.coils = Coils(bench.rig, self.host, supply_V or bench.V_max_V)
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self._slave)
        self._tee = _Tee()
        self.listener = Board(self._tee)
        self.dropped = 0                          # bytes the board wrote with no reader to take them
        self._hang_s = 0.0                        # a hang to make (its thread's): the watchdog resets the chip
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="emulate-board", daemon=True)

    def start(self) -> "BoardDevice":
        self.coils.feed(self.bench.values())
        self.host.reset()
        self._t = time.monotonic()
        self._thread.start()
        return self

    @property
    def faults(self) -> dict:
        """The faults set, read off the injected junction states: ``{"open": {actuator: bool}}``."""
        return {"open": {n: k in self.coils.junction_status for k, n in enumerate(self.coils.names)}}

    def covers(self) -> dict[str, set[str]]:
        """The sensor kinds' entries the board reads itself, which need no stand-in of their own: every coil's
        thermocouple (an MCP9600 per channel) and the first limb's force plate (its HX711 load cell)."""
        layout = self.bench.layout
        return {"thermocouple": {a.name for a in layout.actuators}, "force_plate": {layout.limbs[0].name}}

    def check_faults(self, **changes) -> None:
        unknown = set(changes) - {"open"}
        if unknown:
            raise ValueError(f"unknown board faults {sorted(unknown)}; known: open")
        opened = changes.get("open") or {}
        if not isinstance(opened, dict):
            raise ValueError("faults.board.open: {actuator: true | false}")
        for name in opened:
            if name not in self.coils.names:
                raise ValueError(f"no actuator {name!r} on the board; its are {self.coils.names}")

    def set_faults(self, **changes) -> dict:
        self.check_faults(**changes)
        for name, on in (changes.get("open") or {}).items():
            k = self.coils.names.index(name)
            if on:
                self.coils.junction_status[k] = 0x10
            else:
                self.coils.junction_status.pop(k, None)
        return self.faults

    def hang(self, seconds: float = 0.3) -> None:
        """Make the board's loop hang for ``seconds`` of its clock (done by its own thread)."""
        self._hang_s = seconds

    def state(self) -> dict:
        V_s = self.coils.V_s
        lst = self.listener
        return {"duty": {n: round((V / V_s) ** 2, 4) for n, V in zip(self.coils.names, self.coils.applied_V)},
                "trips": {self.coils.names[c] if c < len(self.coils.names) else str(c): cause
                          for c, cause in lst.trips.items()},
                "resets": self.host.resets - 1, "board_garbled": lst.board_garbled, "dropped_bytes": self.dropped,
                "armed": bool(lst.sample and lst.sample.armed), "silent": bool(lst.sample and lst.sample.silent)}

    def _run(self) -> None:
        import os
        import select

        P = Coils.PERIOD_S
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.master], [], [], 0.002)
                if ready:
                    self.host.write(os.read(self.master, 4096))
            except (BlockingIOError, InterruptedError):
                pass
            except OSError:                        # the pty was closed: the device's thread ends
                return
            if self._hang_s > 0:                 # the loop stuck: the watchdog resets the chip, all off
                self.host.run(self._hang_s, hung=True)
                self._hang_s = 0.0
            now = time.monotonic()               # the board's clock is the wall's, whatever the physics' speed:
            while self._t + P <= now and not self._stop.is_set():   # its timeouts are the server's real time
                with self.bench._lock:
                    self.coils.period(self.bench.rig.read().values)
                    self.bench.invalidate()
                self._t += P
            out = self.host.read_bytes()
            if out:
                self._tee.buf = out
                self.listener.poll()
                try:
                    os.write(self.master, out)
                except BlockingIOError:             # nobody reads: the line's bytes are lost, as on a wire
                    self.dropped += len(out)
                except OSError:
                    return

    def close(self) -> None:
        import os

        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
