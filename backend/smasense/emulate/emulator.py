"""The emulator of a rig of any layout (``smasense emulate --rig sim|sim:pair|sim:two-limbs``): the
simulator behind what drives its coils (one SCPI supply with a channel per coil, or with ``--board`` the
board's firmware on a pseudo-terminal), a stand-in for each sensor entry of the rig's kinds (per coil a
serial thermocouple; per limb a serial force plate and a bend sensor's bridge; an MJPEG camera of the tag
chain: :mod:`.stand_ins`, each kind's ``emulator`` in :mod:`smasense.rig.hardware.kinds`), the control API,
and the rig description that points at them. One coil is the layout of one actuator on one limb.

The supply answers the generic SCPI set and the Rigol DP800 and Keysight E36xx channel syntaxes
(``:SOUR2:VOLT``, ``(@2)``) with as many channels as coils; a DP832 has three, so a real four-coil bench
would use two supplies or a four-channel one (the rig file names a supply per actuator, either way). The
camera renders one limb's chain (tags 101-105), or on two limbs the group's one chain over both
(:data:`smasense.geometry.GROUP_CHAIN`: 101-109, the base 105 shared), which the rig file gives as one
``[camera]`` and the driver reads as two angles from each frame. The board reads the thermocouples and the
first limb's load cell itself: those entries get no stand-in.

Faults, one map for every layout (``PUT /faults``): ``psu`` and ``sim`` (the simulator's sensor faults, as
``PUT /api/rig/sim/faults``) take their fields, ``board`` its own; each sensor kind (``thermocouple``,
``force_plate``, ``bend_sensor``, ``camera``) takes ``{name: {fault: bool}}`` by actuator or limb name (the
camera over two limbs is ``chain``), or the fields themselves where the rig has one of that instrument.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from smasense.emulate.board import LOAD_CELL_COUNTS_PER_N
from smasense.emulate.control_api import ControlServer
from smasense.emulate.limb import EmulatedBench
from smasense.emulate.scpi import ScpiInstrument, ScpiServer
from smasense.emulate.stand_ins import Bench, StandIn
from smasense.rig.hardware.kinds import Level, kinds
from smasense.rig.sim import SimParams
from smasense.rig.sim.kernel import CouplingParams
from smasense.tomltext import value

log = logging.getLogger(__name__)


def fault_from_spec(spec: str) -> dict:
    """A fault named as ``smasense emulate --fault`` names it, as the body :meth:`Emulator.set_faults` takes:
    ``psu.mute``, ``thermocouple.silent``; with several instruments of a kind, ``thermocouple.fwd.silent``."""
    group, _, rest = spec.partition(".")
    name, _, fault = rest.rpartition(".")
    if not group or not fault:
        raise ValueError(f"{spec!r} is not GROUP.FAULT or GROUP.NAME.FAULT (psu.mute, thermocouple.fwd.silent)")
    return {group: {name: {fault: True}} if name else {fault: True}}


def inline_table(fields: dict[str, Any]) -> str:
    """A rig file's entry as an inline table (its keys bare, as the docs write them)."""
    return "{ " + ", ".join(f"{k} = {value(v)}" for k, v in fields.items()) + " }"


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
        source = Bench(self.bench, lambda offset: None if seed is None else seed + offset, camera_fps)
        covered = self.board.covers() if self.board is not None else {}
        entries: dict[Level, list[str]] = {"actuator": [a.name for a in layout.actuators],
                                           "limb": [limb.name for limb in layout.limbs]}
        # each sensor kind's stand-ins, keyed by the entry they go on (the fault map's groups, in the
        # registry's order)
        self.instruments: dict[str, dict[str, StandIn]] = {
            k.key: k.stand_in()(source, entries[k.level], covered.get(k.key, ()))
            for level in entries for k in kinds(level)}
        self.control = ControlServer(self)

    def _parts(self):
        return [p for p in (self.psu, self.board) if p is not None] + [
            d for devices in self.instruments.values() for d in devices.values()] + [self.control]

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
    def _entry_lines(self, level: Level, name: str) -> list[str]:
        """An ``[[actuators]]`` or ``[[limbs]]`` entry's sensor lines: each kind's stand-in on it."""
        return [f"{k.key} = {inline_table(self.instruments[k.key][name].entry())}"
                for k in kinds(level) if name in self.instruments[k.key]]

    def _spanning_lines(self) -> list[str]:
        """The file's own table of a stand-in that spans entries (the camera over both limbs)."""
        names = {a.name for a in self.layout.actuators} | {limb.name for limb in self.layout.limbs}
        lines = []
        for kind, devices in self.instruments.items():
            for key, device in devices.items():
                if key not in names:
                    lines += [f"[{kind}]                    # one {kind} over the limbs ({key})",
                              *(f"{f} = {value(v)}" for f, v in device.entry().items()), ""]
        return lines

    def _driver_lines(self) -> tuple[str, list[str]]:
        """What drives the coils: the file's header comment and table, and each actuator's fields for it."""
        rig, layout = self.bench.rig, self.layout
        if self.board is not None:
            return (f"# written by `smasense emulate --board --rig {self.bench.name}`: the board's firmware (its "
                    "host build) on a pseudo-terminal, driving physics"), [
                "[board]", f'port = "{self.board.path}"', f"supply_V = {rig.params.V_max_V}",
                f'plate_limb = "{layout.limbs[0].name}"', f"counts_per_N = {LOAD_CELL_COUNTS_PER_N}", "channels = 4",
                ""]
        assert self.psu is not None
        return (f"# written by `smasense emulate --rig {self.bench.name}`: the hardware drivers against "
                "physics-backed instruments on loopback"), [
            "[supplies.main]", f'resource = "{self.psu.resource}"', 'backend = "@py"', f'profile = "{self.profile}"',
            f"V_max = {rig.params.V_max_V}", "current_limit_A = 2.0", "timeout_ms = 500", ""]

    def rig_toml(self) -> str:
        rig, layout = self.bench.rig, self.layout
        comment, driver = self._driver_lines()
        on = f"on the board ({self.bench.name}," if self.board is not None else f"({self.bench.name},"
        lines = [
            comment,
            f'name = "{rig.describe().name.replace("simulated", "emulated", 1)} {on} seed {rig.seed}, '
            f'speed {self.bench.clock.speed:g}x)"',
            f"R_nominal_ohm = {rig.describe().R_nominal_ohm:.4f}",
            *([f"A_s_C = {rig.params.A_s_C}"] if self.board is not None else []),
            "",
            *driver,
            *self._spanning_lines(),
        ]
        for k, a in enumerate(layout.actuators):
            channel = [f"channel = {k}"] if self.board is not None else ['supply = "main"', f"channel = {k + 1}"]
            lines += ["[[actuators]]", f'name = "{a.name}"', f'limb = "{a.limb}"', f"side = {a.side}", *channel,
                      *self._entry_lines("actuator", a.name), ""]
        for limb in layout.limbs:
            lines += ["[[limbs]]", f'name = "{limb.name}"', *self._entry_lines("limb", limb.name), ""]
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
                              for group, devices in self.instruments.items()},
                           "sim": rig.scenario()["faults"]},
                "counters": {"scpi_commands": self.psu.instrument.commands, "scpi_connections": self.psu.connections,
                             "served": {group: {n: d.served() for n, d in devices.items()}
                                        for group, devices in self.instruments.items()}},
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
        groups = self.instruments
        board_faults = None
        if self.board is not None and "board" in body:
            board_faults = body["board"]
            if not isinstance(board_faults, dict):
                raise ValueError("faults.board must be an object")
            self.board.check_faults(**board_faults)
            body = {k: v for k, v in body.items() if k != "board"}
        unknown = set(body) - set(groups) - {"psu", "sim"}
        if unknown:
            raise ValueError(f"unknown fault groups {sorted(unknown)}; known: psu, sim, {', '.join(groups)}")
        plan: list[tuple[str, Any, dict]] = []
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
