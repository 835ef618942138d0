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


class FirmwareInLoopRig:
    """The simulated limb with the board's firmware between it and the loop: the loop's voltage per actuator
    becomes a duty on the board (``d = (V / V_s)^2``: the same mean power), the board's gates drive the
    simulated coils with the power their on-time gives (``V_eff = V_s sqrt(d)``), and what the loop reads
    is what the board measures and streams: each channel's bus voltage and on-phase current (reported as
    their effective values, ``V_s sqrt(d)`` and ``i_on sqrt(d)``, so ``R = V / i`` is the on-phase ratio),
    its thermocouples and its load cell. The camera's angle and the bend sensor come from the simulator, as
    the emulator's camera serves them. The board runs in lockstep with the simulator, one PWM period at a
    time, on the rig's virtual clock.

    A board trip or a board reset is the reading's fault: the run aborts with its cause."""

    PERIOD_S = 0.04                     # the firmware's PWM period (config.h)

    def __init__(self, sim, board: HostBoard, *, clock, supply_V: float | None = None, cap: float = 1.0,
                 T_trip_C: float = 150.0) -> None:
        from smasense.rig.base import SimClock
        from smasense.rig.hardware.board import Board

        if not isinstance(sim.clock, SimClock) or sim.clock.speed is not None:
            raise ValueError("the simulated rig runs on its own unpaced clock (SimClock(None)): this rig moves it")
        if len(sim.layout.actuators) > board.channels:
            raise ValueError(f"{len(sim.layout.actuators)} actuators for a board of {board.channels} channels")
        self.physics, self.host, self.clock = sim, board, clock
        self.sim = None                          # the plate and pushes act on the physics (self.physics)
        self.layout = sim.layout
        self.names = [a.name for a in self.layout.actuators]
        self.V_s = float(supply_V or sim.describe().V_max_V)
        self.cap = cap
        self.driver = Board(HostLink(board))
        self.junction_status: dict[int, int] = {}    # a fault to inject: channel -> MCP9600 STATUS (0x10 open)
        self._t = 0.0
        self._col = {base: {n: self.layout.column(base, n) for n in self.names} for base in ("V", "i", "T")}
        self._limb_cols = [(limb.name, self.layout.column("theta", limb.name), self.layout.column("F_ext", limb.name),
                            self.layout.column("bend", limb.name)) for limb in self.layout.limbs]
        self._last = sim.read().values
        self._T = [float(sim.describe().details.get("T_amb_C") or 25.0)] * len(self.names)
        self._R = [float(sim.describe().R_nominal_ohm)] * len(self.names)
        self._applied = [0.0] * len(self.names)
        self._applied_before = [0.0] * len(self.names)
        self._feed(self._last)
        self.host.load_cell(LOAD_CELL_ZERO)
        board.reset()
        pump = self._pump
        self.driver.command("ID", pump=pump)
        ident = self.driver.identity
        assert ident is not None
        if ident.protocol != 1 or ident.role != "driver":
            raise ValueError(f"the board answers protocol {ident.protocol}, role {ident.role}: not a driver board")
        self.driver.command("TARE", pump=pump)
        self.driver.command("SCALE", LOAD_CELL_COUNTS_PER_N, pump=pump)
        for k in range(len(self.names)):
            self.driver.command("LIMIT", k, int(round(T_trip_C * 100)), pump=pump)
        self.driver.command("SILENCE", 250, pump=pump)
        self.driver.command("ARM", int(round(cap * 1000)), pump=pump)
        self.driver.command("STREAM", 100, pump=pump)
        self._resets = self.driver.resets
        self._t0 = self.clock.now()

    def _pump(self) -> None:
        """Connect-time: the board runs while it answers (the physics waits; nothing is driven yet)."""
        self.host.run(0.005)

    def _feed(self, values: dict) -> None:
        """The simulator's truth into the board's chips: each coil's on-phase current at the supply voltage,
        its thermocouple, the plate's force on the load cell."""
        for k, name in enumerate(self.names):
            col = self._col
            V, i, T = values.get(col["V"][name]), values.get(col["i"][name]), values.get(col["T"][name])
            steady = abs(self._applied[k] - self._applied_before[k]) < 0.02
            if V is not None and i is not None and V > 0.05 and i > 0.01 and steady \
                    and abs(V - self._applied[k]) < 0.02:
                # the coil's resistance as the simulated supply measured it, once its readback (10 a second,
                # held between) shows the voltage of the last two periods: never a new V over an old i
                self._R[k] = V / i
            self.host.current_sensor(k, self.V_s, self.V_s / self._R[k])   # what flows while the gate is on
            if T is not None:
                self._T[k] = T
            self.host.thermocouple(k, self._T[k], status=self.junction_status.get(k, 0))
        F = values.get(self._limb_cols[0][2]) if self._limb_cols else None
        self.host.load_cell(LOAD_CELL_ZERO + int(round((F or 0.0) * LOAD_CELL_COUNTS_PER_N)))

    def _advance(self, t_end: float) -> None:
        while self._t < t_end - 1e-9:
            dt = min(self.PERIOD_S, t_end - self._t)
            self.physics.clock.sleep_until(self._t)
            self._last = self.physics.read().values
            self._feed(self._last)
            on0 = [self.host.on_time_s(k) for k in range(len(self.names))]
            self.host.run(dt)
            share = [(self.host.on_time_s(k) - on0[k]) / dt for k in range(len(self.names))]
            V_eff = [min(self.V_s * math.sqrt(max(s, 0.0)), self.physics.p.V_max_V) for s in share]
            self.physics.apply(dict(zip(self.names, V_eff)))
            self._applied_before, self._applied = self._applied, V_eff
            self._t += dt

    # --- the Rig protocol ---------------------------------------------------------------------------
    def describe(self):
        from smasense.rig.base import RigDescription

        d = self.physics.describe()
        ident = self.driver.identity
        return RigDescription(
            kind="hardware", name=f"{d.name}, through the board's firmware (in the loop)", V_min_V=0.0,
            V_max_V=self.V_s * math.sqrt(self.cap), R_nominal_ohm=d.R_nominal_ohm, has_force_plate=True,
            layout=self.layout, has_bend=d.has_bend, A_s_C=d.A_s_C, thermocouple_lag_s=d.thermocouple_lag_s,
            details={"board": ident.public() if ident else None, "supply_V": self.V_s,
                     "firmware_in_the_loop": True, "zeta_N": d.details.get("zeta_N")})

    def apply(self, voltages) -> None:
        if not isinstance(voltages, dict):
            voltages = dict.fromkeys(self.names, float(voltages))
        for name, V in voltages.items():
            k = self.names.index(name)
            d = min(max(float(V), 0.0) / self.V_s, 1.0) ** 2
            self.driver.send("DUTY", k, min(int(round(d * 1000)), int(round(self.cap * 1000))))

    def read(self):
        from smasense.rig.base import Reading

        self._advance(self.clock.now() - self._t0)
        self.driver.poll()
        drv, values = self.driver, {}
        sample = drv.sample
        for k, name in enumerate(self.names):
            d = sample.duty[k] if sample else None
            bus = sample.bus_V[k] if sample else None
            i_on = sample.current_A[k] if sample else None
            V = i = None
            if d == 0:                                # off: nothing flows, as a supply at 0 V
                V = i = 0.0
            elif d is not None and bus is not None and i_on is not None:
                V, i = bus * math.sqrt(d), i_on * math.sqrt(d)
            values[self._col["V"][name]], values[self._col["i"][name]] = V, i
            values[self._col["T"][name]] = drv.T_C[k] if k < len(drv.T_C) else None
        for name in self.names:                       # the simulator's truth, as the simulated rig gives it
            c = self.layout.column("T_wire", name)
            values[c] = self._last.get(c)
        for j, (limb, c_theta, c_F, c_bend) in enumerate(self._limb_cols):
            values[c_theta] = self._last.get(c_theta)
            values[c_bend] = self._last.get(c_bend)
            values[c_F] = drv.force_N if j == 0 else self._last.get(c_F)
        fault = None
        if drv.trips:
            c, cause = next(iter(sorted(drv.trips.items())))
            fault = f"board: channel {c} ({self.names[c]}) tripped: {cause.replace('_', ' ')}"
        elif drv.resets > self._resets:
            fault = "board: it restarted (watchdog or power): every output off, disarmed"
        elif drv.errors:
            fault = f"board: refused {' '.join(drv.errors.popleft().fields)}"
        return Reading(self.clock.now(), values, fault)

    def close(self) -> None:
        self.driver.send("DISARM")
        self.host.run(0.01)
