"""The simulated rig: limb physics stepped in time behind the same Rig protocol as hardware."""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass

from ..base import Clock, DeviceNotConnectedError, Reading, RigDescription, SimClock
from . import physics
from .params import SimParams
from .sensors import Noise, SampledSensor, quantise

log = logging.getLogger(__name__)


@dataclass
class Push:
    """A finger push on the tip: raised-cosine force pulse of peak ``force_N`` over ``duration_s``."""

    start_s: float
    force_N: float
    duration_s: float

    def force_at(self, t: float) -> float:
        x = (t - self.start_s) / self.duration_s
        return 0.5 * self.force_N * (1.0 - math.cos(2.0 * math.pi * x)) if 0.0 <= x <= 1.0 else 0.0


@dataclass
class Pad:
    """A compliant pad (a fingertip) pressed against the tip: it starts touching the tip where the
    tip is, moves in by ``depth_mm`` on a raised-cosine path over ``duration_s``, and pushes with
    ``stiffness_N_per_mm`` times its overlap with the tip."""

    start_s: float
    y0_mm: float
    depth_mm: float
    duration_s: float
    stiffness_N_per_mm: float

    def active(self, t: float) -> bool:
        return t <= self.start_s + self.duration_s

    def load(self, t: float, L_mm: float):
        x = (t - self.start_s) / self.duration_s
        depth = 0.5 * self.depth_mm * (1.0 - math.cos(2.0 * math.pi * x)) if 0.0 <= x <= 1.0 else 0.0
        y_pad = self.y0_mm - depth
        k = self.stiffness_N_per_mm
        return lambda theta: max(0.0, k * (physics.tip_offset_mm(theta, L_mm) - y_pad))


@dataclass
class Faults:
    """Injected faults (for reliability work and the safety tests)."""

    tc_open: bool = False              # thermocouple open circuit: no reading
    tc_dropout_prob: float = 0.0       # chance a thermocouple conversion is lost
    camera_lost: bool = False          # no frames at all
    psu_disconnected: bool = False     # reads and writes raise
    current_stuck_A: float | None = None  # current readback frozen at this value


class SimulatedRig:
    """A physics-based stand-in for the limb, supply, thermocouple, camera and force plate.

    Physics advances in ``physics_dt_s`` steps up to ``clock.now()`` whenever the rig is read,
    so the same seed and the same commands at the same ticks give identical samples.
    """

    def __init__(self, params: SimParams | None = None, *, seed: int | None = None,
                 clock: Clock | None = None, plate_mm: float | None = None) -> None:
        self.p = params or SimParams()
        self.clock = clock or SimClock(1.0)
        self.seed = seed
        self.noise = Noise(seed)
        self.T_amb_C = self.p.T_amb_C
        self.plate_mm = plate_mm
        self.faults = Faults()
        self._lock = threading.Lock()
        self._pushes: list[Push] = []
        self._pads: list[Pad] = []
        self._state = physics.initial_state(self.T_amb_C, self.p)
        self._t = self.clock.now()
        self._voltage = 0.0
        self._psu = SampledSensor(self.p.psu_rate_hz)
        self._tc = SampledSensor(self.p.tc_rate_hz)
        self._cam = SampledSensor(self.p.cam_rate_hz, self.p.cam_latency_s)
        self._plate = SampledSensor(self.p.plate_rate_hz)
        # per-session calibration errors, drawn once like a real instrument's
        self._tc_bias = self.noise.uniform(-self.p.tc_bias_C, self.p.tc_bias_C)
        self._i_gain = 1.0 + self.noise.uniform(-self.p.i_gain_err, self.p.i_gain_err)
        self._i_offset = self.noise.uniform(-self.p.i_offset_err_A, self.p.i_offset_err_A)
        self._V_gain = 1.0 + self.noise.uniform(-self.p.V_gain_err, self.p.V_gain_err)
        self._V_offset = self.noise.uniform(-self.p.V_offset_err_V, self.p.V_offset_err_V)
        self._V_read: float | None = None
        self._i_read: float | None = None
        self._closed = False
        self._theta_c_for: float | None = None
        self._next_sensor_t = 0.0
        self._theta_c_val = physics.THETA_MAX_RAD

    # --- Rig protocol -------------------------------------------------------------------------
    def describe(self) -> RigDescription:
        return RigDescription(
            kind="sim", name="simulated SMA limb (SIMULATOR.md)", V_min_V=0.0, V_max_V=self.p.V_max_V,
            R_nominal_ohm=physics.wire_resistance_ohm(self.p.T_amb_C, 1.0, 0.0, self.p),
            has_force_plate=True,
            details={"seed": self.seed, "plate_mm": self.plate_mm, "T_amb_C": self.T_amb_C,
                     "zeta_N": self.p.zeta_N, "physics_dt_s": self.p.physics_dt_s},
        )

    def apply(self, voltage_V: float) -> None:
        if not (0.0 <= voltage_V <= self.p.V_max_V):
            raise ValueError(f"voltage {voltage_V} V outside the supply's 0..{self.p.V_max_V} V")
        with self._lock:
            self._check_connected()
            self._advance(self.clock.now())
            self._voltage = float(voltage_V)

    def read(self) -> Reading:
        with self._lock:
            self._check_connected()
            t = self.clock.now()
            self._advance(t)
            return Reading(t_s=t, V_V=self._V_read, i_A=self._i_read, T_C=self._tc.value,
                           theta_deg=self._cam.visible(t), F_ext_N=self._plate.value)

    def close(self) -> None:
        with self._lock:
            self._voltage = 0.0
            self._closed = True

    # --- scenario (PUT /api/rig/sim, POST /api/rig/sim/push) ----------------------------------
    def set_scenario(self, *, plate_mm: float | None = ..., T_amb_C: float | None = None,
                     noise: bool | None = None) -> None:
        with self._lock:
            if plate_mm is not ...:
                self.plate_mm = plate_mm
            if T_amb_C is not None:
                self.T_amb_C = T_amb_C
            if noise is not None:
                self.noise.enabled = noise

    def push(self, force_N: float, duration_s: float) -> None:
        """A raised-cosine force pulse of peak ``force_N`` on the tip, starting now."""
        with self._lock:
            self._pushes.append(Push(self.clock.now(), force_N, duration_s))

    def press(self, depth_mm: float, duration_s: float, stiffness_N_per_mm: float = 0.8) -> None:
        """A compliant pad pressed ``depth_mm`` into the tip, starting now."""
        with self._lock:
            y0 = physics.tip_offset_mm(self._state.theta, self.p.L_mm)
            self._pads.append(Pad(self.clock.now(), y0, depth_mm, duration_s, stiffness_N_per_mm))

    def set_faults(self, **changes) -> Faults:
        with self._lock:
            for key, value in changes.items():
                if not hasattr(self.faults, key):
                    raise ValueError(f"unknown fault {key!r}")
                setattr(self.faults, key, value)
            return self.faults

    @property
    def truth(self) -> physics.LimbState:
        """The hidden physical state (for tests and docs; the controller never sees it)."""
        return self._state

    # --- internals ----------------------------------------------------------------------------
    def _check_connected(self) -> None:
        if self._closed:
            raise DeviceNotConnectedError("simulated rig is closed")
        if self.faults.psu_disconnected:
            raise DeviceNotConnectedError("power supply not responding (injected fault)")

    def _theta_c(self) -> float:
        if self.plate_mm is None:
            return physics.THETA_MAX_RAD
        if self._theta_c_for != self.plate_mm:
            self._theta_c_val = physics.contact_angle_rad(self.plate_mm, self.p)
            self._theta_c_for = self.plate_mm
        return self._theta_c_val

    def _tip_load(self, t: float) -> physics.TipLoad:
        if not self._pushes and not self._pads:
            return physics.no_load
        self._pushes = [p for p in self._pushes if t <= p.start_s + p.duration_s]
        self._pads = [p for p in self._pads if p.active(t)]
        if not self._pushes and not self._pads:
            return physics.no_load
        pulse = sum(p.force_at(t) for p in self._pushes)
        pads = [p.load(t, self.p.L_mm) for p in self._pads]
        return lambda theta: pulse + sum(pad(theta) for pad in pads)

    def _advance(self, t_end: float) -> None:
        dt_max = self.p.physics_dt_s
        while self._t < t_end - 1e-12:
            dt = min(dt_max, t_end - self._t)
            load = self._tip_load(self._t + dt)
            self._state = physics.limb_step(self._state, self._voltage, dt, self.p, T_amb_C=self.T_amb_C,
                                            plate_mm=self.plate_mm, load=load, theta_c=self._theta_c())
            self._t += dt
            if self._t + 1e-12 < self._next_sensor_t:
                continue                      # no sensor is due at this step
            # the finger's force at the loaded equilibrium: the limb's settling lag (theta_tau_s) is
            # kinematic smoothing, and a force taken at the lagging angle would be an artefact
            self._sample_sensors(self._t, load(self._state.theta_eq))
            self._next_sensor_t = min(self._psu.next_t, self._tc.next_t, self._cam.next_t, self._plate.next_t)

    def _sample_sensors(self, t: float, tip_N: float) -> None:
        """Sensors due at ``t`` take a value; ``tip_N`` is the finger's force on the tip."""
        p, s, n = self.p, self._state, self.noise
        if self._psu.due(t):
            R_total = s.R_wire + p.R_lead_ohm
            i_true = self._voltage / R_total
            V = self._voltage * self._V_gain + self._V_offset + n.normal(p.V_noise_V)
            i = i_true * self._i_gain + self._i_offset + n.normal(p.i_noise_A)
            if self.faults.current_stuck_A is not None:
                i = self.faults.current_stuck_A
            self._V_read = quantise(max(V, 0.0), p.V_resolution_V)
            self._i_read = quantise(max(i, 0.0), p.i_resolution_A)
            self._psu.take(t, None)
        if self._tc.due(t):
            lost = self.faults.tc_open or n.chance(self.faults.tc_dropout_prob)
            value = None if lost else quantise(s.T_tc + self._tc_bias + n.normal(p.tc_noise_C), p.tc_resolution_C)
            self._tc.take(t, value)
        if self._cam.due(t):
            if self.faults.camera_lost:
                self._cam.take(t, None)
            elif not n.chance(p.cam_drop_prob):
                theta = math.degrees(s.theta) + n.normal(p.cam_noise_deg)
                if n.chance(p.cam_outlier_prob):
                    theta += p.cam_outlier_deg * (1 if n.chance(0.5) else -1)
                self._cam.take(t, theta)
            else:
                self._cam.next_t += self._cam.period  # frame lost: value held
        if self._plate.due(t):
            self._plate.take(t, s.F_plate + tip_N + n.normal(p.plate_noise_N))
