"""The emulator of a rig of any layout (``smasense emulate --rig sim|sim:pair|sim:two-limbs``): the
simulator behind one SCPI supply with a channel per coil, a serial thermocouple per coil, and per limb a
serial force plate and a bend sensor's bridge, an MJPEG camera of the tag chain; the control API; and the
rig description that points at them. One coil is the layout of one actuator on one limb.

The supply answers the generic SCPI set and the Rigol DP800 and Keysight E36xx channel syntaxes
(``:SOUR2:VOLT``, ``(@2)``) with as many channels as coils; a DP832 has three, so a real four-coil bench
would use two supplies or a four-channel one (the rig file names a supply per actuator, either way). The
camera renders one limb's chain (tags 101-105), or on two limbs the group's one chain over both
(:data:`smasense.geometry.GROUP_CHAIN`: 101-109, the base 105 shared), which the rig file gives as one
``[camera]`` and the driver reads as two angles from each frame.

Faults, one map for every layout (``PUT /faults``): ``psu`` and ``sim`` (the simulator's sensor faults, as
``PUT /api/rig/sim/faults``) take their fields; ``thermocouple``, ``force_plate``, ``bend_sensor`` and
``camera`` take ``{name: {fault: bool}}`` by actuator or limb name (the camera over two limbs is ``chain``),
or the fields themselves where the rig has one of that instrument.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Mapping, Protocol

from smasense.emulate import Faultable
from smasense.emulate.board import LOAD_CELL_COUNTS_PER_N
from smasense.emulate.camera import MjpegCamera
from smasense.emulate.control import ControlServer
from smasense.emulate.limb import EmulatedBench
from smasense.emulate.scpi import ScpiInstrument, ScpiServer
from smasense.emulate.serial_dev import PtyDevice, StreamingPtyDevice
from smasense.geometry import GROUP_CHAIN, TagChain
from smasense.layout import Layout
from smasense.rig.sim import SimParams
from smasense.rig.sim.kernel import CouplingParams

log = logging.getLogger(__name__)

MIDDLE = (70.0, 200.0)  # a chain that bends both ways starts at mid-height
INSTRUMENTS = ("thermocouple", "force_plate", "bend_sensor", "camera")   # the fault groups named per instrument


class Instrument(Faultable, Protocol):
    """An instrument the fault map reaches (the supply, a serial device, a camera): its faults (a dataclass
    of flags) beside how to set them."""

    faults: Any


def emulated_chain(layout: Layout) -> TagChain:
    """The chain the emulator's camera renders: the group's (101-109, the base 105) over a layout's two limbs,
    its first limb's half (101-105) on a layout of one."""
    names = tuple(limb.name for limb in layout.limbs)
    if len(names) == 2:
        return TagChain(GROUP_CHAIN.tags, names, base=GROUP_CHAIN.base)
    if len(names) == 1:
        return TagChain(GROUP_CHAIN.segments()[GROUP_CHAIN.limbs[0]], names)
    raise ValueError(f"the emulator's camera spans one limb or two, not {len(names)}")


class Emulator:
    def __init__(self, rig: str = "sim", *, seed: int | None = None, speed: float = 1.0,
                 params: SimParams | None = None, profile: str | None = None, camera_fps: float | None = None,
                 coupling: CouplingParams | None = None, bench_seed: int | None = 0, board: bool = False) -> None:
        """``profile``: the SCPI dialect the rig file asks the driver to speak (the supply answers all);
        None: generic for one channel, the Rigol DP800's (whose commands name the channel) for several.
        ``bench_seed``: the bench's instrument calibration errors (docs/simulator.md, "One bench").
        ``board``: the coils on the board's firmware (its host build on a pseudo-terminal, docs/firmware.md)
        instead of a supply and thermocouples; its load cell is the first limb's plate."""
        self.bench = EmulatedBench(rig, seed=seed, speed=speed, params=params, coupling=coupling,
                                   bench_seed=bench_seed)
        layout = self.layout = self.bench.layout
        if profile is None:
            profile = "generic" if len(layout.actuators) == 1 else "rigol_dp800"
        if profile == "generic" and len(layout.actuators) > 1:
            raise ValueError(
                "a supply with several channels speaks a dialect that names them: rigol_dp800 or keysight_e36xx"
            )
        self.profile = profile
        self.board = None
        if board:
            from smasense.emulate.board import BoardDevice, build

            self.board = BoardDevice(self.bench, build())
        self.psu = None if board else ScpiServer(ScpiInstrument(self.bench.channels))
        col, value = layout.column, self.bench.value

        def seeded(offset: int) -> int | None:
            return None if seed is None else seed + offset

        both_ways = any(a.side < 0 for a in layout.actuators)      # a limb that bends to either side
        fps = camera_fps if camera_fps is not None else 30.0 if len(layout.limbs) == 1 else 15.0
        self.thermocouples = {} if board else {
            a.name: PtyDevice(f"thermocouple {a.name}", b"T?", value(col("T", a.name)), "{:.2f}", "OPEN", seeded(k))
            for k, a in enumerate(layout.actuators)}
        self.plates = {limb.name: PtyDevice(f"force plate {limb.name}", b"F?", value(col("F_ext", limb.name)),
                                            "{:.4f}", "ERR", seeded(50 + j)) for j, limb in enumerate(layout.limbs)
                       if not (board and j == 0)}
        self.bends = {limb.name: StreamingPtyDevice(f"bend sensor {limb.name}", value(col("bend", limb.name)),
                                                    "{:.3f}", 100.0, seeded(70 + j))
                      for j, limb in enumerate(layout.limbs)}
        chain = self.chain = emulated_chain(layout)
        camera = MjpegCamera({limb: self.bench.theta_deg(limb) for limb in chain.limbs}, chain, fps=fps,
                             seed=seeded(90), origin=MIDDLE if both_ways and len(chain.limbs) == 1 else None)
        self.cameras = {"chain" if len(chain.limbs) > 1 else chain.limbs[0]: camera}
        self.control = ControlServer(self)

    def _instruments(self) -> dict[str, Mapping[str, Instrument]]:
        return {"thermocouple": self.thermocouples, "force_plate": self.plates, "bend_sensor": self.bends,
                "camera": self.cameras}

    def _parts(self):
        return [p for p in (self.psu, self.board) if p is not None] + [
            *self.thermocouples.values(), *self.plates.values(), *self.bends.values(), *self.cameras.values(),
            self.control]

    def start(self) -> "Emulator":
        for part in self._parts():
            part.start()
        where = f"board {self.board.path}" if self.board else f"psu {self.psu.resource}" if self.psu else ""
        log.info("emulator %s: %s (%d channels), control %s", self.bench.name, where, len(self.bench.channels),
                 self.control.url)
        return self

    def close(self) -> None:
        for part in reversed(self._parts()):
            try:
                part.close()
            except Exception:
                log.exception("closing %s", type(part).__name__)

    # --- the rig description -------------------------------------------------------------------
    def _camera_toml(self, limb: str | None = None) -> list[str]:
        """The camera's lines: on one limb its entry's ``camera = {...}`` (``limb`` given), on two the file's
        one ``[camera]`` over both (``limb`` None)."""
        chain, (camera,) = self.chain, self.cameras.values()
        if len(chain.limbs) == 1:
            line = f'camera = {{ source = "{camera.url}", tags = {list(chain.tags)}, max_age_s = 0.4 }}'
            return [line] if limb else []
        if limb is not None:
            return []
        return ["[camera]                    # one camera over both limbs: the group's chain, the base tag shared",
                f'source = "{camera.url}"', f"tags = {list(chain.tags)}", f"base = {chain.base}",
                f"limbs = {list(chain.limbs)}".replace("'", '"'), "max_age_s = 0.4", ""]

    def _board_toml(self) -> str:
        rig, layout, board = self.bench.rig, self.layout, self.board
        assert board is not None
        lines = [
            f"# written by `smasense emulate --board --rig {self.bench.name}`: the board's firmware (its host build) "
            "on a pseudo-terminal, driving physics",
            f'name = "{rig.describe().name.replace("simulated", "emulated", 1)} on the board ({self.bench.name}, '
            f'seed {rig.seed}, speed {self.bench.clock.speed:g}x)"',
            f"R_nominal_ohm = {rig.describe().R_nominal_ohm:.4f}",
            f"A_s_C = {rig.p.A_s_C}",
            "",
            "[board]",
            f'port = "{board.path}"',
            f"supply_V = {rig.p.V_max_V}",
            f'plate_limb = "{layout.limbs[0].name}"',
            f"counts_per_N = {LOAD_CELL_COUNTS_PER_N}",
            "channels = 4",
            "",
            *self._camera_toml(),
        ]
        for k, a in enumerate(layout.actuators):
            lines += ["[[actuators]]", f'name = "{a.name}"', f'limb = "{a.limb}"', f"side = {a.side}",
                      f"channel = {k}", ""]
        for limb in layout.limbs:
            lines += [
                "[[limbs]]",
                f'name = "{limb.name}"',
                *self._camera_toml(limb.name),
                *([f'force_plate = {{ port = "{self.plates[limb.name].path}", timeout_s = 0.2 }}']
                  if limb.name in self.plates else []),
                f'bend_sensor = {{ port = "{self.bends[limb.name].path}" }}',
                "",
            ]
        lines += ["[emulator]", f'url = "{self.control.url}"', ""]
        return "\n".join(lines)

    def rig_toml(self) -> str:
        if self.board is not None:
            return self._board_toml()
        rig, layout = self.bench.rig, self.layout
        assert self.psu is not None
        lines = [
            f"# written by `smasense emulate --rig {self.bench.name}`: the hardware drivers against physics-backed "
            "instruments on loopback",
            f'name = "{rig.describe().name.replace("simulated", "emulated", 1)} ({self.bench.name}, seed {rig.seed}, '
            f'speed {self.bench.clock.speed:g}x)"',
            f"R_nominal_ohm = {rig.describe().R_nominal_ohm:.4f}",
            "",
            "[supplies.main]",
            f'resource = "{self.psu.resource}"',
            'backend = "@py"',
            f'profile = "{self.profile}"',
            f"V_max = {rig.p.V_max_V}",
            "current_limit_A = 2.0",
            "timeout_ms = 500",
            "",
            *self._camera_toml(),
        ]
        for k, a in enumerate(layout.actuators):
            lines += [
                "[[actuators]]",
                f'name = "{a.name}"',
                f'limb = "{a.limb}"',
                f"side = {a.side}",
                'supply = "main"',
                f"channel = {k + 1}",
                f'thermocouple = {{ port = "{self.thermocouples[a.name].path}", timeout_s = 0.2 }}',
                "",
            ]
        for limb in layout.limbs:
            lines += [
                "[[limbs]]",
                f'name = "{limb.name}"',
                *self._camera_toml(limb.name),
                f'force_plate = {{ port = "{self.plates[limb.name].path}", timeout_s = 0.2 }}',
                f'bend_sensor = {{ port = "{self.bends[limb.name].path}" }}',
                "",
            ]
        lines += ["[emulator]", f'url = "{self.control.url}"', ""]
        return "\n".join(lines)

    def write_rig_file(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(self.rig_toml())
        return path

    # --- the control API -----------------------------------------------------------------------
    def state(self) -> dict:
        rig = self.bench.rig
        if self.board is not None:
            return {"scenario": rig.scenario(), "speed": self.bench.clock.speed, "board": self.board.state(),
                    "faults": {"board": dict(self.board.faults), "sim": rig.scenario()["faults"]},
                    "output": {n: {"duty": d} for n, d in self.board.state()["duty"].items()}}
        assert self.psu is not None
        return {"scenario": rig.scenario(), "speed": self.bench.clock.speed,
                "faults": {"psu": {"refuse": self.psu.faults.refuse, "mute": self.psu.faults.mute},
                           **{group: {n: vars(d.faults).copy() for n, d in devices.items()}
                              for group, devices in self._instruments().items()},
                           "sim": rig.scenario()["faults"]},
                "counters": {"scpi_commands": self.psu.instrument.commands, "scpi_connections": self.psu.connections,
                             "tc_queries": {n: d.queries for n, d in self.thermocouples.items()},
                             "plate_queries": {n: d.queries for n, d in self.plates.items()},
                             "bend_lines": {n: d.lines_sent for n, d in self.bends.items()},
                             "frames_sent": {n: c.frames_sent for n, c in self.cameras.items()}},
                "output": {ch.actuator: {"on": ch.output_on, "voltage_set_V": ch.voltage_set_V}
                           for ch in self.bench.channels.values()}}

    def set_scenario(self, **changes) -> dict:
        allowed = {"plate_mm", "T_amb_C", "noise", "limb", "side", "plate_at_mm"}
        if set(changes) - allowed:
            raise ValueError(f"unknown scenario fields {sorted(set(changes) - allowed)}")
        kw = {k: changes[k] for k in ("plate_mm", "limb", "side", "plate_at_mm") if k in changes}
        out = self.bench.rig.set_scenario(**kw, T_amb_C=changes.get("T_amb_C"), noise=changes.get("noise"))
        self.bench.invalidate()
        return out

    def push(self, **kw) -> dict:
        limb = kw.get("limb")
        at = None if kw.get("at_mm") is None else float(kw["at_mm"])
        if "force_N" in kw:
            self.bench.rig.push(float(kw["force_N"]), float(kw["duration_s"]), limb, at)
        else:
            self.bench.rig.press(float(kw["depth_mm"]), float(kw["duration_s"]),
                                 float(kw.get("stiffness_N_per_mm", 0.8)), limb, int(kw.get("side", 1)), at)
        return kw

    def set_faults(self, body: dict) -> dict:
        """Set the faults ``body`` names (see the module's doc). Checked whole first: a bad group, name or
        body changes nothing (ValueError)."""
        groups = self._instruments()
        board_faults = None
        if self.board is not None and "board" in body:
            board_faults = body["board"]
            if not isinstance(board_faults, dict):
                raise ValueError("faults.board must be an object")
            self.board.check_faults(**board_faults)
            body = {k: v for k, v in body.items() if k != "board"}
        unknown = set(body) - set(groups) - {"psu", "sim"}
        if unknown:
            raise ValueError(f"unknown fault groups {sorted(unknown)}; known: psu, sim, {', '.join(INSTRUMENTS)}")
        plan: list[tuple[str, Instrument, dict]] = []
        for group, changes in body.items():
            if not isinstance(changes, dict):
                raise ValueError(f"faults.{group} must be an object")
            if group in ("psu", "sim"):
                continue
            devices = groups[group]
            if changes and all(isinstance(v, dict) for v in changes.values()):
                for name, per in changes.items():
                    if name not in devices:
                        raise ValueError(f"faults.{group}: no {group} {name!r}; this rig's are {sorted(devices)}")
                    plan.append((f"{group} {name}", devices[name], per))
            elif len(devices) == 1:              # the fields themselves: the one instrument of its kind
                (name, device), = devices.items()
                plan.append((f"{group} {name}", device, changes))
            else:
                raise ValueError(f"faults.{group}: name one of {sorted(devices)}, each with an object")
        if "psu" in body:
            if self.psu is None:
                raise ValueError("faults.psu: this bench's coils are on the board, not a supply")
            plan.insert(0, ("psu", self.psu, body["psu"]))
        for who, device, per in plan:
            unknown_fault = sorted(set(per) - set(vars(device.faults)))
            if unknown_fault:
                raise ValueError(f"unknown fault {unknown_fault[0]!r} for the {who}")
        if "sim" in body:                        # the simulator checks its own whole before it changes any
            self.bench.rig.set_faults(**body["sim"])
        for _, device, per in plan:
            device.set_faults(**per)
        if board_faults is not None and self.board is not None:
            self.board.set_faults(**board_faults)
        return self.state()["faults"]
