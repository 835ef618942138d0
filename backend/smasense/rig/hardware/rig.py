"""The hardware rig: a power supply, a thermocouple, an AprilTag camera and (optionally) a force plate
behind the same Rig protocol as the simulator."""

from __future__ import annotations

import logging
import time

from smasense.rig.base import Reading, RigDescription, SimControls, WallClock, one_voltage
from smasense.rig.hardware.bend import BendStream
from smasense.rig.hardware.camera import AprilTagCamera
from smasense.rig.hardware.psu import ScpiPowerSupply
from smasense.rig.hardware.sensors import LineSensor

log = logging.getLogger(__name__)


class HardwareRig:
    def __init__(self, psu: ScpiPowerSupply, thermocouple: LineSensor, camera: AprilTagCamera | None = None,
                 force_plate: LineSensor | None = None, *, name: str = "hardware rig",
                 R_nominal_ohm: float = 1.8, current_limit_A: float = 2.0, camera_max_age_s: float = 0.2,
                 bend: BendStream | None = None) -> None:
        self.clock = WallClock()
        self.sim: SimControls | None = None   # a real bench: no simulator controls (the emulator's rig sets them)
        self.psu, self.tc, self.camera, self.plate = psu, thermocouple, camera, force_plate
        self.name, self.R_nominal_ohm, self.camera_max_age_s = name, R_nominal_ohm, camera_max_age_s
        self.current_limit_A = current_limit_A
        self.bend = bend                 # a bend sensor's bridge (optional): the bend column, theta_source "bend"
        self.connected = False
        self._io: dict[str, list] = {}

    def connect(self) -> "HardwareRig":
        """Open every transport and bring the supply to a known state: current limit, minimum voltage, on."""
        for transport in self._transports():
            transport.open()
        if self.camera:
            self.camera.start()
        if self.bend:
            self.bend.start()
        self.psu.current_limit = self.current_limit_A
        self.psu.voltage_setpoint = self.psu.V_range[0]
        self.psu.output_enabled = True
        self.connected = True
        return self

    def _transports(self):
        return [t for t in (self.psu.transport, self.tc.transport, self.plate.transport if self.plate else None) if t]

    def describe(self) -> RigDescription:
        lo, hi = self.psu.V_range
        return RigDescription(
            kind="hardware",
            name=self.name,
            V_min_V=lo,
            V_max_V=hi,
            R_nominal_ohm=self.R_nominal_ohm,
            I_max_A=self.current_limit_A,
            has_force_plate=self.plate is not None,
            has_camera=self.camera is not None,
            has_bend=self.bend is not None,
            details={"psu_channel": self.psu.channel, "camera_tags": self.camera.tags if self.camera else None},
        )

    def apply(self, voltages: dict[str, float] | float) -> None:
        voltage_V = one_voltage(voltages)
        if voltage_V is not None:
            self.psu.voltage_setpoint = voltage_V

    def read(self) -> Reading:
        t = self.clock.now()
        timed = self._timed
        V = timed("psu", lambda: self.psu.voltage)      # DeviceNotConnectedError propagates: the loop faults
        i = timed("psu", lambda: self.psu.current)
        T = timed("thermocouple", self.tc.read)
        theta = timed("camera", lambda: self.camera.read_latest(self.camera_max_age_s)) if self.camera else None
        F = timed("force_plate", self.plate.read) if self.plate else None
        bend = self.bend.read_latest() if self.bend else None
        return Reading(t_s=t, V_V=V, i_A=i, T_C=T, theta_deg=theta, F_ext_N=F, bend_deg=bend)

    def _timed(self, name: str, call):
        t0 = time.perf_counter()
        try:
            return call()
        finally:
            dt = time.perf_counter() - t0
            s = self._io.setdefault(name, [0, 0.0, 0.0])
            s[0] += 1
            s[1] += dt
            s[2] = max(s[2], dt)

    def io_stats(self) -> dict:
        """Per instrument: calls, mean and max time per call (ms) since connect: where a tick's time goes."""
        return {name: {"calls": n, "mean_ms": 1e3 * total / n if n else None, "max_ms": 1e3 * worst}
                for name, (n, total, worst) in self._io.items()}

    def close(self) -> None:
        try:
            self.psu.voltage_setpoint = self.psu.V_range[0]
            self.psu.output_enabled = False
        except Exception:
            log.exception("could not switch the supply off")
        if self.camera:
            self.camera.close()
        if self.bend:
            self.bend.close()
        for dev in self._transports():
            dev.close()
