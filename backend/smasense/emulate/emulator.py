"""The emulator: one limb, its instruments, the control API, and the rig description that points at them."""

from __future__ import annotations

import logging
import math
from pathlib import Path

from smasense.emulate import Faultable
from smasense.emulate.camera import MjpegCamera
from smasense.emulate.control import ControlServer
from smasense.emulate.limb import EmulatedLimb
from smasense.emulate.scpi import ScpiInstrument, ScpiServer
from smasense.emulate.serial_dev import bend_sensor_device, force_plate_device, thermocouple_device
from smasense.rig.sim import SimParams

log = logging.getLogger(__name__)

TAGS = [101, 102, 103, 104, 105]


class Emulator:
    def __init__(self, *, seed: int | None = None, speed: float = 1.0, params: SimParams | None = None,
                 profile: str = "generic", camera_fps: float = 30.0) -> None:
        self.limb = EmulatedLimb(seed=seed, speed=speed, params=params)
        self.profile = profile
        self.psu = ScpiServer(ScpiInstrument(self.limb))
        self.thermocouple = thermocouple_device(self.limb, seed)
        self.force_plate = force_plate_device(self.limb, None if seed is None else seed + 1)
        self.bend_sensor = bend_sensor_device(self.limb, None if seed is None else seed + 2)
        self.camera = MjpegCamera(self._theta_deg, TAGS, fps=camera_fps, seed=seed)
        self.control = ControlServer(self)

    def _theta_deg(self) -> float:
        self.limb.reading()                          # advance the physics to now
        return math.degrees(self.limb.rig.truth.theta)

    def start(self) -> "Emulator":
        for part in (self.psu, self.thermocouple, self.force_plate, self.bend_sensor, self.camera, self.control):
            part.start()
        log.info("emulator: psu %s, thermocouple %s, force plate %s, camera %s, control %s", self.psu.resource,
                 self.thermocouple.path, self.force_plate.path, self.camera.url, self.control.url)
        return self

    def close(self) -> None:
        for part in (self.control, self.camera, self.bend_sensor, self.force_plate, self.thermocouple, self.psu):
            try:
                part.close()
            except Exception:
                log.exception("closing %s", type(part).__name__)

    # --- the rig description -------------------------------------------------------------------
    def rig_toml(self) -> str:
        p = self.limb.rig.p
        R0 = self.limb.rig.describe().R_nominal_ohm
        return f'''# written by `smasense emulate`: the hardware drivers against physics-backed instruments on loopback
name = "emulated SMA limb (seed {self.limb.rig.seed}, speed {self.limb.clock.speed:g}x)"
R_nominal_ohm = {R0:.4f}

[psu]
resource = "{self.psu.resource}"
backend = "@py"
profile = "{self.profile}"
channel = 1
V_max = {p.V_max_V}
current_limit_A = 2.0
timeout_ms = 500

[thermocouple]
port = "{self.thermocouple.path}"
timeout_s = 0.2

[force_plate]
port = "{self.force_plate.path}"
timeout_s = 0.2

[bend_sensor]
port = "{self.bend_sensor.path}"

[camera]
source = "{self.camera.url}"
tags = {TAGS}
max_age_s = 0.3

[emulator]
url = "{self.control.url}"
'''

    def write_rig_file(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(self.rig_toml())
        return path

    # --- the control API -----------------------------------------------------------------------
    def state(self) -> dict:
        return {"scenario": self.limb.rig.scenario(), "speed": self.limb.clock.speed,
                "faults": {"psu": {"refuse": self.psu.faults.refuse, "mute": self.psu.faults.mute},
                           "thermocouple": vars(self.thermocouple.faults).copy(),
                           "force_plate": vars(self.force_plate.faults).copy(),
                           "bend_sensor": vars(self.bend_sensor.faults).copy(),
                           "camera": vars(self.camera.faults).copy(),
                           "sim": self.limb.rig.scenario()["faults"]},
                "counters": {"scpi_commands": self.psu.instrument.commands, "scpi_connections": self.psu.connections,
                             "tc_queries": self.thermocouple.queries, "plate_queries": self.force_plate.queries,
                             "bend_lines": self.bend_sensor.lines_sent,
                             "frames_sent": self.camera.frames_sent},
                "output": {"on": self.limb.output_on, "voltage_set_V": self.limb.voltage_set_V}}

    def set_scenario(self, **changes) -> dict:
        allowed = {"plate_mm", "T_amb_C", "noise", "plate_at_mm"}
        if set(changes) - allowed:
            raise ValueError(f"unknown scenario fields {sorted(set(changes) - allowed)}")
        kw = {k: changes[k] for k in ("plate_mm", "plate_at_mm") if k in changes}
        return self.limb.rig.set_scenario(**kw, T_amb_C=changes.get("T_amb_C"), noise=changes.get("noise"))

    def push(self, **kw) -> dict:
        at = None if kw.get("at_mm") is None else float(kw["at_mm"])
        if "force_N" in kw:
            self.limb.rig.push(float(kw["force_N"]), float(kw["duration_s"]), at_mm=at)
        else:
            self.limb.rig.press(
                float(kw["depth_mm"]), float(kw["duration_s"]), float(kw.get("stiffness_N_per_mm", 0.8)), at_mm=at
            )
        return kw

    def set_faults(self, body: dict) -> dict:
        parts: dict[str, Faultable] = {
            "psu": self.psu,
            "thermocouple": self.thermocouple,
            "force_plate": self.force_plate,
            "bend_sensor": self.bend_sensor,
            "camera": self.camera,
            "sim": self.limb.rig,
        }
        unknown = set(body) - set(parts)
        if unknown:
            raise ValueError(f"unknown fault groups {sorted(unknown)}; known: {sorted(parts)}")
        for group, changes in body.items():
            if not isinstance(changes, dict):
                raise ValueError(f"faults.{group} must be an object")
            parts[group].set_faults(**changes)
        return self.state()["faults"]
