"""The hardware rig of any layout behind the Rig protocol (``rig/base.py``): a supply channel and a
thermocouple per actuator, and per limb a camera, a force plate and a bend sensor, each when it has one.
A one-coil rig is the layout of one actuator on one limb (its columns bare: ``V``, ``T``, ``theta``).

Several actuators may share one supply (one instrument, one transport, a channel each: the DP800's
and E36xx's commands name the channel, so the drivers never switch a selected channel behind each
other's back) or have a supply each. Every exchange holds its transport's lock.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Callable, TypeVar

from smasense.layout import Layout
from smasense.rig.base import Reading, RigDescription, SimControls, WallClock
from smasense.rig.hardware.bend import BendStream
from smasense.rig.hardware.camera import AprilTagCamera, CameraView, devices
from smasense.rig.hardware.psu import (
    PROTECTION_ITEMS,
    ProtectionError,
    ScpiPowerSupply,
    protection_differs,
    protection_levels,
)
from smasense.rig.hardware.sensors import LineSensor

log = logging.getLogger(__name__)

# an output reading below this while at least this much was commanded is asked whether its protection tripped
TRIP_READ_V = 0.05
# every channel's protection levels and states are read back within this (rig s): one quantity a read, spread
# over the reads so the loop keeps its rate; a level or state unlike the one programmed at connect is a fault
PROTECTION_AUDIT_S = 2.0

T = TypeVar("T")


class HardwareRig:
    """``supplies`` and ``thermocouples`` name an instrument per actuator of ``layout``; ``cameras``,
    ``plates`` and ``bends`` one per limb that has it (a limb left out has none); one
    camera over two limbs is each limb's :class:`CameraView` of it."""

    def __init__(self, layout: Layout, supplies: dict[str, ScpiPowerSupply], thermocouples: dict[str, LineSensor],
                 cameras: dict[str, AprilTagCamera | CameraView] | None = None,
                 plates: dict[str, LineSensor] | None = None, *,
                 name: str = "hardware rig", R_nominal_ohm: float = 1.8, current_limit_A: float = 2.0,
                 A_s_C: float = 88.0, thermocouple_lag_s: float = 0.0,
                 bends: dict[str, BendStream] | None = None) -> None:
        missing = [a.name for a in layout.actuators if a.name not in supplies or a.name not in thermocouples]
        if missing:
            raise ValueError(f"actuators {missing} need a supply channel and a thermocouple")
        limbs = {limb.name for limb in layout.limbs}
        for what, given in (("camera", cameras), ("force plate", plates), ("bend sensor", bends)):
            other = set(given or {}) - limbs
            if other:
                raise ValueError(f"a {what} for {sorted(other)}, which the layout's limbs {sorted(limbs)} do not name")
        self.clock = WallClock()
        self.sim: SimControls | None = None   # a real bench; the emulator's rig sets its controls
        self.layout, self.supplies, self.thermocouples = layout, supplies, thermocouples
        self.cameras, self.plates, self.bends = cameras or {}, plates or {}, bends or {}
        self.name, self.R_nominal_ohm, self.current_limit_A = name, R_nominal_ohm, current_limit_A
        self.A_s_C, self.thermocouple_lag_s = A_s_C, thermocouple_lag_s
        self.connected = False
        self.protection: dict[str, dict] = {}     # per actuator: its channel's protection as read back at connect
        self._audit_items: list[tuple[str, str]] = []   # (actuator, quantity) in the order they are read back
        self._audit_k, self._audit_next_t = 0, 0.0
        self._protection_wrong: dict[tuple[str, str], str] = {}   # what reads back unlike connect, until it does
        self._commanded: dict[str, float] = {}    # per actuator: the last voltage sent
        self._io: dict[str, list] = {}
        col = layout.column
        several_a, several_l = len(layout.actuators) > 1, len(layout.limbs) > 1
        # per actuator: its V, i, T columns and the names its instruments' times are kept under
        self._cols = {a.name: (col("V", a.name), col("i", a.name), col("T", a.name),
                               f"psu {a.name}" if several_a else "psu",
                               f"thermocouple {a.name}" if several_a else "thermocouple") for a in layout.actuators}
        self._limb_cols = {limb.name: (col("theta", limb.name), col("F_ext", limb.name), col("bend", limb.name),
                                       f"camera {limb.name}" if several_l else "camera",
                                       f"force_plate {limb.name}" if several_l else "force_plate")
                           for limb in layout.limbs}

    def _transports(self):
        seen, out = set(), []
        for dev in [*(p.transport for p in self.supplies.values()), *(t.transport for t in self.thermocouples.values()),
                    *(p.transport for p in self.plates.values())]:
            if dev is not None and id(dev) not in seen:
                seen.add(id(dev))
                out.append(dev)
        return out

    def connect(self) -> "HardwareRig":
        """Open every transport, then each channel: its own over-voltage and over-current protection from the
        rig file's limits (:func:`~smasense.rig.hardware.psu.protection_levels`), read back before anything
        is switched on (a mismatch raises :class:`~smasense.rig.hardware.psu.ProtectionError`: the rig refuses
        to run), then its current limit, its minimum voltage, on."""
        for transport in self._transports():
            transport.open()
        for camera in devices(self.cameras.values()):
            camera.start()
        for bend in self.bends.values():
            bend.start()
        for name, psu in self.supplies.items():
            psu.output_enabled = False
            self.protection[name] = psu.protect(*protection_levels(psu.V_range[1], psu.I_range[1]))
        self._audit_items = [(name, key) for name, psu in self.supplies.items() for key in PROTECTION_ITEMS
                             if key != "ocp_A" or psu.has_ocp_level]
        self._protection_wrong.clear()
        for psu in self.supplies.values():
            psu.current_limit = self.current_limit_A
            psu.voltage_setpoint = psu.V_range[0]
            psu.output_enabled = True
        self.connected = True
        return self

    def describe(self) -> RigDescription:
        lo = max(p.V_range[0] for p in self.supplies.values())
        hi = min(p.V_range[1] for p in self.supplies.values())
        limbs = [limb.name for limb in self.layout.limbs]
        return RigDescription(kind="hardware", name=self.name, V_min_V=lo, V_max_V=hi, R_nominal_ohm=self.R_nominal_ohm,
                              I_max_A=self.current_limit_A, has_force_plate=bool(self.plates),
                              has_camera=all(limb in self.cameras for limb in limbs), layout=self.layout,
                              has_bend=all(limb in self.bends for limb in limbs), A_s_C=self.A_s_C,
                              thermocouple_lag_s=self.thermocouple_lag_s,
                              details={"channels": {n: p.channel for n, p in self.supplies.items()},
                                       "protection": self.protection,
                                       "camera_tags": {n: c.tags for n, c in self.cameras.items()}})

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
            self._commanded[name] = v

    def read(self) -> Reading:
        t = self.clock.now()
        timed, out = self._timed, {}
        for name, psu in self.supplies.items():
            cV, ci, cT, io_psu, io_tc = self._cols[name]
            out[cV] = timed(io_psu, lambda: psu.voltage)        # DeviceNotConnectedError propagates: the loop faults
            out[ci] = timed(io_psu, lambda: psu.current)
            if out[cV] is not None and out[cV] < TRIP_READ_V <= self._commanded.get(name, 0.0):
                self._check_trip(name, psu)                     # no output where one was commanded: a trip?
            out[cT] = timed(io_tc, self.thermocouples[name].read)
        for limb, (c_theta, c_F, c_bend, io_cam, io_plate) in self._limb_cols.items():
            cam, plate, bend = self.cameras.get(limb), self.plates.get(limb), self.bends.get(limb)
            out[c_theta] = timed(io_cam, cam.read_latest) if cam else None
            out[c_F] = timed(io_plate, plate.read) if plate else None
            out[c_bend] = bend.read_latest() if bend else None
        return Reading(t, out, self._audit_protection(t) if self._audit_items else None)

    def _audit_protection(self, t: float) -> str | None:
        """Read back the next protection quantity when its turn has come (the whole round within
        ``PROTECTION_AUDIT_S``); the fault while any reads back unlike what connect programmed. Another
        program on the same instrument can raise a level or switch the protection off, as on a real supply."""
        items = self._audit_items
        if t >= self._audit_next_t:
            self._audit_next_t = t + PROTECTION_AUDIT_S / len(items)
            name, key = items[self._audit_k]
            self._audit_k = (self._audit_k + 1) % len(items)
            psu = self.supplies[name]
            read = self._timed(self._cols[name][3], lambda: getattr(psu, PROTECTION_ITEMS[key][1]))
            wrong = protection_differs(key, read, self.protection[name][key])
            if wrong is None:
                self._protection_wrong.pop((name, key), None)
            else:
                self._protection_wrong[(name, key)] = (
                    f"{name}: the supply's {wrong} on channel {psu.channel} (changed under the server: another "
                    "program or the front panel)")
        return next(iter(self._protection_wrong.values()), None)

    def _check_trip(self, name: str, psu: ScpiPowerSupply) -> None:
        """ProtectionError when the channel's own protection has tripped: the supply turned the output off and
        keeps it off (the loop faults the run with the reason). Asked only when an output reads none."""
        state = self._timed(self._cols[name][3], psu.protection)
        tripped = [what for what, key in (("over-voltage", "ovp_tripped"), ("over-current", "ocp_tripped"))
                   if state[key]]
        if tripped:
            self.protection[name] = state
            raise ProtectionError(f"{name}: the supply's {' and '.join(tripped)} protection has tripped on channel "
                                  f"{psu.channel}; its output is off until the trip is cleared at the supply")

    def _timed(self, name: str, call: Callable[[], T]) -> T:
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
        for name, psu in self.supplies.items():
            try:
                psu.voltage_setpoint = psu.V_range[0]
                psu.output_enabled = False
            except Exception:
                log.exception("could not switch %s's channel off", name)
        for camera in devices(self.cameras.values()):
            camera.close()
        for bend in self.bends.values():
            bend.close()
        for dev in self._transports():
            dev.close()


def build_supply_rig(spec, *, base_dir: Path) -> HardwareRig:
    """The rig of a [psu] or [supplies.<name>] file (the registry's constructor for both, rig/hardware/kinds.py):
    per actuator a supply channel and its thermocouple, per limb its camera, force plate and bend sensor, each
    when given."""
    from smasense.rig.hardware.description import build_sensors, emulator_controls
    from smasense.rig.hardware.psu import supplies_of, supply_channels

    parts = spec.parts()
    sensors = build_sensors(parts, base_dir)
    rig = HardwareRig(spec.layout(), supply_channels(spec, base_dir), sensors.of("thermocouples"),
                      sensors.of("cameras"), sensors.of("plates"), name=spec.name, R_nominal_ohm=spec.R_nominal_ohm,
                      A_s_C=spec.A_s_C, thermocouple_lag_s=spec.thermocouple_lag_s,
                      current_limit_A=min(s.current_limit_A for _, s, _ in supplies_of(spec).values() if s),
                      bends=sensors.of("bends"))
    controls = emulator_controls(spec)
    if controls is not None:             # instruments that are smasense emulate's: it offers SimControls
        rig.sim = controls
    return rig
