"""The simulated rig: limb physics stepped in time behind the same Rig protocol as hardware."""

from __future__ import annotations

import logging
import math
import threading
from dataclasses import dataclass

import numpy as np

from ..base import Clock, DeviceNotConnectedError, Reading, RigDescription, SimClock
from . import physics
from .params import SimParams
from ...estimation.beam import tip_displacement_mm
from .sensors import Noise, SampledSensor, quantise

log = logging.getLogger(__name__)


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
        self._pulses = physics.NO_LOADS[0]     # rows (start_s, peak_N, duration_s)
        self._pads = physics.NO_LOADS[1]       # rows (start_s, y0_mm, depth_mm, duration_s, k_N_per_mm)
        self._state = physics.initial_state(self.T_amb_C, self.p)
        self._K = self.p.kernel
        self._trace = np.zeros((64, physics.N_TR))
        self._t = self.clock.now()
        self._voltage = 0.0
        self._psu = SampledSensor(self.p.psu_rate_hz)
        self._tc = SampledSensor(self.p.tc_rate_hz)
        self._cam = SampledSensor(self.p.cam_rate_hz, self.p.cam_latency_s)
        self._plate = SampledSensor(self.p.plate_rate_hz)
        self._samplers = ((self._psu, self._sample_psu), (self._tc, self._sample_tc), (self._cam, self._sample_cam),
                          (self._plate, self._sample_plate))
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
        self._theta_c_val = physics.THETA_MAX_RAD

    # --- Rig protocol -------------------------------------------------------------------------
    def describe(self) -> RigDescription:
        return RigDescription(
            kind="sim", name="simulated SMA limb (SIMULATOR.md)", V_min_V=0.0, V_max_V=self.p.V_max_V,
            R_nominal_ohm=physics.wire_resistance_ohm(self.p.T_amb_C, 1.0, 0.0, self.p) + self.p.R_lead_ohm,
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
            self._pulses = np.vstack([self._pulses, [self.clock.now(), force_N, duration_s]])

    def press(self, depth_mm: float, duration_s: float, stiffness_N_per_mm: float = 0.8) -> None:
        """A compliant pad pressed ``depth_mm`` into the tip, starting now."""
        with self._lock:
            y0 = tip_displacement_mm(self._state.theta, self.p.L_mm)
            self._pads = np.vstack([self._pads, [self.clock.now(), y0, depth_mm, duration_s, stiffness_N_per_mm]])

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

    def _drop_finished_loads(self, t: float) -> None:
        if len(self._pulses) and np.any(self._pulses[:, 0] + self._pulses[:, 2] < t):
            self._pulses = self._pulses[self._pulses[:, 0] + self._pulses[:, 2] >= t]
        if len(self._pads) and np.any(self._pads[:, 0] + self._pads[:, 3] < t):
            self._pads = self._pads[self._pads[:, 0] + self._pads[:, 3] >= t]

    def _advance(self, t_end: float) -> None:
        """Step the physics up to ``t_end`` in ``physics_dt_s`` steps; sensors sample at the first
        step end at or after each of their due times."""
        dt = self.p.physics_dt_s
        span = t_end - self._t
        if span <= 1e-12:
            return
        n_full = int(span / dt + 1e-9)
        dt_last = span - n_full * dt
        if dt_last < 1e-12:
            dt_last = 0.0
        n = n_full + (dt_last > 0.0)
        if n > len(self._trace):
            self._trace = np.zeros((2 * n, physics.N_TR))
        self._drop_finished_loads(self._t)
        t0 = self._t
        physics.advance(self._state.S, self._K, self._voltage, dt, n_full, dt_last, self.T_amb_C, self._theta_c(),
                        self.plate_mm is not None, t0, self._pulses, self._pads, self._trace)
        self._t = t_end
        rows = None
        for sensor, sample in self._samplers:
            if sensor.next_t > t_end + 1e-12:
                continue                      # not due in this span
            if rows is None:
                rows = self._trace[:n].tolist()
            # the camera keeps every frame (latency pipeline); the others hold only their last value
            for j in sensor.due_rows(t0, dt, n, t_end) if sensor is self._cam else (sensor.last_due_row(t0, dt, n, t_end),):
                sample(t0 + min((j + 1) * dt, span), rows[j])

    def _sample_psu(self, t: float, row: list[float]) -> None:
        p, n = self.p, self.noise
        V = self._voltage * self._V_gain + self._V_offset + n.normal(p.V_noise_V)
        i = self._voltage / row[physics.TR_R_TOTAL] * self._i_gain + self._i_offset + n.normal(p.i_noise_A)
        if self.faults.current_stuck_A is not None:
            i = self.faults.current_stuck_A
        self._V_read = quantise(V if V > 0.0 else 0.0, p.V_resolution_V)
        self._i_read = quantise(i if i > 0.0 else 0.0, p.i_resolution_A)
        self._psu.take(t, None)

    def _sample_tc(self, t: float, row: list[float]) -> None:
        p, n = self.p, self.noise
        lost = self.faults.tc_open or n.chance(self.faults.tc_dropout_prob)
        self._tc.take(t, None if lost else quantise(row[physics.TR_TTC] + self._tc_bias + n.normal(p.tc_noise_C),
                                                    p.tc_resolution_C))

    def _sample_cam(self, t: float, row: list[float]) -> None:
        p, n = self.p, self.noise
        if self.faults.camera_lost:
            self._cam.take(t, None)
        elif n.chance(p.cam_drop_prob):
            self._cam.skip(t)                 # frame lost: the last value holds
        else:
            theta = math.degrees(row[physics.TR_THETA]) + n.normal(p.cam_noise_deg)
            if n.chance(p.cam_outlier_prob):
                theta += p.cam_outlier_deg * (1 if n.chance(0.5) else -1)
            self._cam.take(t, theta)

    def _sample_plate(self, t: float, row: list[float]) -> None:
        self._plate.take(t, row[physics.TR_FORCE] + self.noise.normal(self.p.plate_noise_N))
