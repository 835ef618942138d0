"""A hardware rig with several actuators: a supply channel and a thermocouple per actuator, a camera
and (optionally) a force plate per limb, behind the Rig protocol (``rig/base.py``).

Several actuators may share one supply (one instrument, one transport, a channel each: the DP800's
and E36xx's commands name the channel, so the drivers never switch a selected channel behind each
other's back) or have a supply each. Every exchange holds its transport's lock, as on the one-coil rig.
"""

from __future__ import annotations

import logging
import time

from smasense.layout import Layout
from smasense.rig.base import MultiReading, RigDescription, SimControls, WallClock
from smasense.rig.hardware.bend import BendStream
from smasense.rig.hardware.camera import AprilTagCamera
from smasense.rig.hardware.psu import ScpiPowerSupply
from smasense.rig.hardware.sensors import LineSensor

log = logging.getLogger(__name__)


class MultiHardwareRig:
    def __init__(self, layout: Layout, supplies: dict[str, ScpiPowerSupply], thermocouples: dict[str, LineSensor],
                 cameras: dict[str, AprilTagCamera | None], plates: dict[str, LineSensor | None], *,
                 name: str = "hardware rig", R_nominal_ohm: float = 1.8, current_limit_A: float = 2.0,
                 camera_max_age_s: dict[str, float] | None = None, bends: dict[str, BendStream] | None = None) -> None:
        missing = [a.name for a in layout.actuators if a.name not in supplies or a.name not in thermocouples]
        if missing:
            raise ValueError(f"actuators {missing} need a supply channel and a thermocouple")
        self.clock = WallClock()
        self.sim: SimControls | None = None   # a real bench; the emulator's rig sets its controls
        self.layout, self.supplies, self.thermocouples = layout, supplies, thermocouples
        self.cameras, self.plates = cameras, plates
        self.name, self.R_nominal_ohm, self.current_limit_A = name, R_nominal_ohm, current_limit_A
        self.camera_max_age_s = camera_max_age_s or {}
        self.bends = bends or {}            # a bend sensor per limb that has one
        self.connected = False
        self._io: dict[str, list] = {}
        col = layout.column
        self._cols = {a.name: (col("V", a.name), col("i", a.name), col("T", a.name)) for a in layout.actuators}
        self._limb_cols = {limb.name: (col("theta", limb.name), col("F_ext", limb.name)) for limb in layout.limbs}
        self._bend_cols = {limb.name: col("bend", limb.name) for limb in layout.limbs}

    def _transports(self):
        seen, out = set(), []
        for dev in [*(p.transport for p in self.supplies.values()), *(t.transport for t in self.thermocouples.values()),
                    *(p.transport for p in self.plates.values() if p is not None)]:
            if id(dev) not in seen:
                seen.add(id(dev))
                out.append(dev)
        return out

    def connect(self) -> "MultiHardwareRig":
        """Open every transport, then each channel: its current limit, its minimum voltage, on."""
        for transport in self._transports():
            transport.open()
        for camera in self.cameras.values():
            if camera is not None:
                camera.start()
        for bend in self.bends.values():
            bend.start()
        for psu in self.supplies.values():
            psu.current_limit = self.current_limit_A
            psu.voltage_setpoint = psu.V_range[0]
            psu.output_enabled = True
        self.connected = True
        return self

    def describe(self) -> RigDescription:
        lo = max(p.V_range[0] for p in self.supplies.values())
        hi = min(p.V_range[1] for p in self.supplies.values())
        return RigDescription(kind="hardware", name=self.name, V_min_V=lo, V_max_V=hi, R_nominal_ohm=self.R_nominal_ohm,
                              I_max_A=self.current_limit_A,
                              has_force_plate=any(p is not None for p in self.plates.values()),
                              has_camera=all(c is not None for c in self.cameras.values()), layout=self.layout,
                              has_bend=bool(self.bends) and all(limb.name in self.bends for limb in self.layout.limbs),
                              details={"channels": {n: p.channel for n, p in self.supplies.items()},
                                       "camera_tags": {n: c.tags if c else None for n, c in self.cameras.items()}})

    def apply(self, voltages: dict[str, float] | float) -> None:
        """Set the named actuators' channels (one number: every channel). Each value is checked by the
        channel's strict range before it is sent."""
        if not isinstance(voltages, dict):
            voltages = dict.fromkeys(self.supplies, float(voltages))
        unknown = set(voltages) - set(self.supplies)
        if unknown:
            raise ValueError(f"no actuator {sorted(unknown)[0]!r}; this rig has {sorted(self.supplies)}")
        for name, v in voltages.items():
            self.supplies[name].voltage_setpoint = v

    def read(self) -> MultiReading:
        t = self.clock.now()
        timed, out = self._timed, {}
        for name, psu in self.supplies.items():
            cV, ci, cT = self._cols[name]
            out[cV] = timed(f"psu {name}", lambda: psu.voltage)        # DeviceNotConnectedError: the loop faults
            out[ci] = timed(f"psu {name}", lambda: psu.current)
            out[cT] = timed(f"thermocouple {name}", self.thermocouples[name].read)
        for limb, (c_theta, c_F) in self._limb_cols.items():
            cam, plate = self.cameras.get(limb), self.plates.get(limb)
            age = self.camera_max_age_s.get(limb, 0.2)
            out[c_theta] = timed(f"camera {limb}", lambda: cam.read_latest(age)) if cam else None
            out[c_F] = timed(f"force plate {limb}", plate.read) if plate else None
            bend = self.bends.get(limb)
            out[self._bend_cols[limb]] = bend.read_latest() if bend else None
        return MultiReading(t, out)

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
        return {name: {"calls": n, "mean_ms": 1e3 * total / n if n else None, "max_ms": 1e3 * worst}
                for name, (n, total, worst) in self._io.items()}

    def close(self) -> None:
        for name, psu in self.supplies.items():
            try:
                psu.voltage_setpoint = psu.V_range[0]
                psu.output_enabled = False
            except Exception:
                log.exception("could not switch %s's channel off", name)
        for camera in self.cameras.values():
            if camera is not None:
                camera.close()
        for bend in self.bends.values():
            bend.close()
        for dev in self._transports():
            dev.close()
