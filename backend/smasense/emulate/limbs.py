"""The emulator for a rig with several coils (``smasense emulate --rig sim:pair|sim:two-limbs``): the
multi-coil simulator behind one SCPI supply with a channel per coil, a serial thermocouple per coil, and
per limb a serial force plate and an MJPEG camera of that limb's tag chain.

The supply answers the Rigol DP800 and Keysight E36xx channel syntaxes (``:SOUR2:VOLT``, ``(@2)``) with
as many channels as coils; a DP832 has three, so a real four-coil bench would use two supplies or a
four-channel one (the rig file names a supply per actuator, either way). Each limb's camera renders that
limb's own chain (its angle relative to its base); the group's rig has one chain over both limbs, which
the hardware driver reads as one camera per limb here.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from pathlib import Path
from typing import Mapping

from smasense.emulate import Faultable
from smasense.emulate.camera import MjpegCamera
from smasense.emulate.control import ControlServer
from smasense.emulate.limb import ScaledWallClock
from smasense.emulate.scpi import ScpiInstrument, ScpiServer
from smasense.emulate.serial_dev import PtyDevice, StreamingPtyDevice
from smasense.rig.sim import SimParams
from smasense.rig.sim.multi_rig import built_in

log = logging.getLogger(__name__)

PAIR_S = 0.5           # as EmulatedLimb: a current query this soon after a voltage query answers from it
MIDDLE = (70.0, 200.0)  # a chain that bends both ways starts at mid-height


class EmulatedLimbs:
    """The multi-coil simulator on a scaled wall clock; every instrument reads the same advance."""

    def __init__(
        self, rig: str, *, seed: int | None = None, speed: float = 1.0, params: SimParams | None = None
    ) -> None:
        self.clock = ScaledWallClock(speed)
        self.rig = built_in(rig, params, seed=seed, clock=self.clock)
        self.name = rig
        self._lock = threading.RLock()
        self._cols: dict | None = None
        self._cols_t = -1.0
        self.channels = {k + 1: EmulatedChannel(self, name) for k, name in enumerate(self.rig.names)}

    @property
    def V_max_V(self) -> float:
        return self.rig.p.V_max_V

    def columns(self) -> dict:
        """Every instrument's latest value (one physics advance serves every query in the same ms)."""
        with self._lock:
            now = time.monotonic()
            if self._cols is None or now - self._cols_t > 0.001:
                self._cols, self._cols_t = self.rig.read_columns(), now
            return self._cols

    def invalidate(self) -> None:
        with self._lock:
            self._cols = None


class EmulatedChannel:
    """One supply output driving one coil (what :class:`ScpiInstrument` needs of a channel)."""

    def __init__(self, limbs: EmulatedLimbs, actuator: str) -> None:
        self.limbs, self.actuator = limbs, actuator
        self.output_on, self.voltage_set_V, self.current_limit_A = False, 0.0, 2.0
        col = limbs.rig.layout.column
        self._V, self._i = col("V", actuator), col("i", actuator)
        self._pair: tuple[float, float] | None = None
        self._pair_t = -1.0

    @property
    def V_max_V(self) -> float:
        return self.limbs.V_max_V

    def set_output(self, *, voltage_V: float | None = None, on: bool | None = None) -> None:
        with self.limbs._lock:
            if voltage_V is not None:
                self.voltage_set_V = voltage_V
            if on is not None:
                self.output_on = on
            self.limbs.rig.apply({self.actuator: min(self.voltage_set_V, self.V_max_V) if self.output_on else 0.0})
            self.limbs.invalidate()
            self._pair = None

    def measured(self, fresh: bool = True) -> tuple[float, float]:
        with self.limbs._lock:
            now = time.monotonic()
            if fresh or self._pair is None or now - self._pair_t > PAIR_S:
                c = self.limbs.columns()
                self._pair = (0.0, 0.0) if not self.output_on else (c[self._V] or 0.0, c[self._i] or 0.0)
                self._pair_t = now
            return self._pair


def chain_tags(limb_index: int) -> list[int]:
    """The tag ids of a limb's chain: 101-105 for the first, 105-109 for the second (the group's chain)."""
    return [101 + 4 * limb_index + k for k in range(5)]


class MultiEmulator:
    def __init__(self, rig: str = "sim:two-limbs", *, seed: int | None = None, speed: float = 1.0,
                 params: SimParams | None = None, profile: str = "rigol_dp800", camera_fps: float = 15.0) -> None:
        if profile == "generic":
            raise ValueError(
                "a supply with several channels speaks a dialect that names them: rigol_dp800 or keysight_e36xx"
            )
        self.limbs = EmulatedLimbs(rig, seed=seed, speed=speed, params=params)
        self.profile = profile
        layout = self.limbs.rig.layout
        self.psu = ScpiServer(ScpiInstrument(self.limbs.channels))
        col = layout.column
        base = 0 if seed is None else seed
        self.thermocouples = {a.name: PtyDevice(f"thermocouple {a.name}", b"T?", self._value(col("T", a.name)),
                                                "{:.2f}", "OPEN", base + k) for k, a in enumerate(layout.actuators)}
        self.plates = {limb.name: PtyDevice(f"force plate {limb.name}", b"F?", self._value(col("F_ext", limb.name)),
                                            "{:.4f}", "ERR", base + 50 + j) for j, limb in enumerate(layout.limbs)}
        self.bends = {
            limb.name: StreamingPtyDevice(
                f"bend sensor {limb.name}", self._value(col("bend", limb.name)), "{:.3f}", 100.0, base + 70 + j
            )
            for j, limb in enumerate(layout.limbs)
        }
        self.cameras = {
            limb.name: MjpegCamera(
                self._theta(limb.name), chain_tags(j), fps=camera_fps, seed=base + 90 + j, origin=MIDDLE
            )
            for j, limb in enumerate(layout.limbs)
        }
        self.control = ControlServer(self)

    def _value(self, column: str):
        return lambda: self.limbs.columns()[column]

    def _theta(self, limb: str):
        def theta() -> float:
            self.limbs.columns()                         # advance the physics to now
            return math.degrees(self.limbs.rig.limb(limb).theta)
        return theta

    def _parts(self):
        return [self.psu, *self.thermocouples.values(), *self.plates.values(), *self.bends.values(),
                *self.cameras.values(), self.control]

    def start(self) -> "MultiEmulator":
        for part in self._parts():
            part.start()
        log.info("emulator %s: psu %s (%d channels), control %s", self.limbs.name, self.psu.resource,
                 len(self.limbs.channels), self.control.url)
        return self

    def close(self) -> None:
        for part in reversed(self._parts()):
            try:
                part.close()
            except Exception:
                log.exception("closing %s", type(part).__name__)

    # --- the rig description -------------------------------------------------------------------
    def rig_toml(self) -> str:
        rig, layout = self.limbs.rig, self.limbs.rig.layout
        lines = [
            f"# written by `smasense emulate --rig {self.limbs.name}`: the hardware drivers against physics-backed "
            "instruments on loopback",
            f'name = "emulated {self.limbs.name} (seed {rig.seed}, speed {self.limbs.clock.speed:g}x)"',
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
        for j, limb in enumerate(layout.limbs):
            lines += [
                "[[limbs]]",
                f'name = "{limb.name}"',
                f'camera = {{ source = "{self.cameras[limb.name].url}", tags = {chain_tags(j)}, max_age_s = 0.4 }}',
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
        return {"scenario": self.limbs.rig.scenario(), "speed": self.limbs.clock.speed,
                "faults": {"psu": {"refuse": self.psu.faults.refuse, "mute": self.psu.faults.mute},
                           "thermocouples": {n: vars(d.faults).copy() for n, d in self.thermocouples.items()},
                           "force_plates": {n: vars(d.faults).copy() for n, d in self.plates.items()},
                           "bend_sensors": {n: vars(d.faults).copy() for n, d in self.bends.items()},
                           "cameras": {n: vars(c.faults).copy() for n, c in self.cameras.items()},
                           "sim": self.limbs.rig.faults()},
                "counters": {"scpi_commands": self.psu.instrument.commands, "scpi_connections": self.psu.connections,
                             "tc_queries": {n: d.queries for n, d in self.thermocouples.items()},
                             "frames_sent": {n: c.frames_sent for n, c in self.cameras.items()}},
                "output": {ch.actuator: {"on": ch.output_on, "voltage_set_V": ch.voltage_set_V}
                           for ch in self.limbs.channels.values()}}

    def set_scenario(self, **changes) -> dict:
        allowed = {"plate_mm", "T_amb_C", "noise", "limb", "side", "plate_at_mm"}
        if set(changes) - allowed:
            raise ValueError(f"unknown scenario fields {sorted(set(changes) - allowed)}")
        kw = {k: changes[k] for k in ("plate_mm", "limb", "side", "plate_at_mm") if k in changes}
        out = self.limbs.rig.set_scenario(**kw, T_amb_C=changes.get("T_amb_C"), noise=changes.get("noise"))
        self.limbs.invalidate()
        return out

    def push(self, **kw) -> dict:
        limb = kw.get("limb")
        at = None if kw.get("at_mm") is None else float(kw["at_mm"])
        if "force_N" in kw:
            self.limbs.rig.push(float(kw["force_N"]), float(kw["duration_s"]), limb, at)
        else:
            self.limbs.rig.press(
                float(kw["depth_mm"]),
                float(kw["duration_s"]),
                float(kw.get("stiffness_N_per_mm", 0.8)),
                limb,
                int(kw.get("side", 1)),
                at,
            )
        return kw

    def set_faults(self, body: dict) -> dict:
        """``{"psu": {...}, "thermocouples": {name: {...}}, "force_plates": {limb: {...}}, "cameras": {limb: {...}},
        "sim": {"actuator"?, "limb"?, ...}}``: each instrument's own transport faults, or the simulator's."""
        groups: dict[str, Mapping[str, Faultable]] = {"thermocouples": self.thermocouples, "force_plates": self.plates,
                                                   "bend_sensors": self.bends, "cameras": self.cameras}
        unknown = set(body) - set(groups) - {"psu", "sim"}
        if unknown:
            raise ValueError(f"unknown fault groups {sorted(unknown)}; known: psu, sim, {', '.join(sorted(groups))}")
        for group, changes in body.items():
            if not isinstance(changes, dict):
                raise ValueError(f"faults.{group} must be an object")
            if group == "psu":
                self.psu.set_faults(**changes)
            elif group == "sim":
                self.limbs.rig.set_faults(**changes)
            else:
                for name, per in changes.items():
                    if name not in groups[group] or not isinstance(per, dict):
                        raise ValueError(f"faults.{group}: name one of {sorted(groups[group])}, each with an object")
                    groups[group][name].set_faults(**per)
        return self.state()["faults"]

