"""The simulated rig: limb physics stepped in time behind the same Rig protocol as hardware."""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import asdict, dataclass
from types import EllipsisType

import numpy as np

from smasense import limits
from smasense.errors import ParamError
from smasense.layout import ONE_COIL
from smasense.rig.base import (
    Clock,
    DeviceNotConnectedError,
    Reading,
    RigDescription,
    SimClock,
    one_voltage,
)
from smasense.rig.sim import physics, sensors
from smasense.rig.sim.bend import BendSensor
from smasense.rig.sim.params import SimParams
from smasense.rig.sim.sensors import Noise, SensorBank

COIL, LIMB = ONE_COIL.actuators[0].name, ONE_COIL.limbs[0].name

log = logging.getLogger(__name__)


@dataclass
class Faults:
    """Injected faults (for reliability work and the safety tests)."""

    tc_open: bool = False              # thermocouple open circuit: no reading
    tc_dropout_prob: float = 0.0       # chance a thermocouple conversion is lost
    camera_lost: bool = False          # no frames at all
    psu_disconnected: bool = False     # reads and writes raise
    current_stuck_A: float | None = None  # current readback frozen at this value
    tc_nan: bool = False               # the thermocouple reports NaN (a driver that parsed garbage)
    read_delay_s: float = 0.0          # each read takes this long in rig time (an overrunning tick)
    read_hang_s: float = 0.0           # each read blocks this long in wall time (a hung driver)


class TooManyLoads(ValueError):
    """A push or pad beyond ``limits.MAX_ACTIVE_LOADS`` in progress (HTTP 422 at the API)."""


class SimulatedRig:
    """A physics-based stand-in for the limb, supply, thermocouple, camera and force plate.

    Physics advances in ``physics_dt_s`` steps up to ``clock.now()`` whenever the rig is read,
    so the same seed and the same commands at the same ticks give identical samples.
    """

    def __init__(self, params: SimParams | None = None, *, seed: int | None = None,
                 clock: Clock | None = None, plate_mm: float | None = None, instrument_seed: int | None = None) -> None:
        self.p = params or SimParams()
        self.clock = clock or SimClock(1.0)
        self.seed = seed
        self.noise = Noise(seed)
        self.T_amb_C = self.p.T_amb_C
        self.plate_mm = plate_mm
        self.faults = Faults()
        self._lock = threading.Lock()
        self._pulses = physics.NO_LOADS[0]     # rows (start_s, peak_N, duration_s, s_mm)
        self._pads = physics.NO_LOADS[1]       # rows (start_s, y0_mm, depth_mm, duration_s, k_N_per_mm, s_mm)
        self.plate_at_mm: float | None = None  # where the plate touches, arc length from the base (None: the tip)
        self._state = physics.initial_state(self.T_amb_C, self.p)
        self._K = physics.kernel_of(self.p)
        self._t = self.clock.now()
        self._voltage = 0.0
        # instrument_seed: the supply's and thermocouple's calibration errors, shared by the rigs given
        # the same one (one bench's runs); None: drawn from the run's own noise
        self._sensors = SensorBank(self.p, self.noise, None if instrument_seed is None else Noise(instrument_seed))
        self._X = np.zeros(8)                  # the compiled advance's scalars (see sensors.advance_sampled)
        self.bend = BendSensor(seed=seed)      # docs/physics.md 11: its own noise, so no other sensor's changed
        self._closed = False
        self._theta_c_for: float | None = None
        self._theta_c_val = physics.THETA_MAX_RAD
        _compile_kernels(self.p)

    # --- Rig protocol -------------------------------------------------------------------------
    def describe(self) -> RigDescription:
        return RigDescription(
            kind="sim", name="simulated SMA limb, one coil", V_min_V=0.0, V_max_V=self.p.V_max_V,
            R_nominal_ohm=physics.wire_resistance_ohm(self.p.T_amb_C, 1.0, 0.0, self.p) + self.p.R_lead_ohm,
            has_force_plate=True, has_bend=True,
            details={"seed": self.seed, "plate_mm": self.plate_mm, "T_amb_C": self.T_amb_C,
                     "zeta_N": self.p.zeta_N, "physics_dt_s": self.p.physics_dt_s},
        )

    def apply(self, voltages: dict[str, float] | float) -> None:
        voltage_V = one_voltage(voltages)
        if voltage_V is None:
            return
        if not (0.0 <= voltage_V <= self.p.V_max_V):
            raise ValueError(f"voltage {voltage_V} V outside the supply's 0..{self.p.V_max_V} V")
        with self._lock:
            self._check_connected()
            self._advance(self.clock.now())
            self._voltage = float(voltage_V)

    def read(self) -> Reading:
        f = self.faults
        if f.read_hang_s > 0:                      # outside the lock: a hung transport, not a locked rig
            time.sleep(f.read_hang_s)
        if f.read_delay_s > 0:
            self.clock.sleep_until(self.clock.now() + f.read_delay_s)
        with self._lock:
            self._check_connected()
            t = self.clock.now()
            self._advance(t)
            V, i, T, theta, F = self._sensors.reading_values()
            return Reading(t, {"V": V, "i": i, "T": math.nan if f.tc_nan else T, "theta": theta, "F_ext": F,
                               "bend": self._bend_reading(t)})

    def close(self) -> None:
        with self._lock:
            self._voltage = 0.0
            self._closed = True

    def _bend_reading(self, t: float) -> float:
        S = self._state.S
        self.bend.noise = self.noise.enabled
        return self.bend.read(t, math.degrees(float(S[physics.S_THETA])), float(S[physics.S_TW]) - self.T_amb_C)

    # --- SimControls (PUT /api/rig/sim, POST /api/rig/sim/push, PUT /api/rig/sim/faults) -------
    @property
    def sim(self) -> "SimulatedRig":
        return self

    def scenario(self) -> dict:
        return {"plate_mm": self.plate_mm, "plate_at_mm": self.plate_at_mm, "T_amb_C": self.T_amb_C,
                "noise": self.noise.enabled, "speed": getattr(self.clock, "speed", None), "faults": asdict(self.faults)}

    def set_scenario(self, *, plate_mm: float | None | EllipsisType = ..., T_amb_C: float | None = None,
                     noise: bool | None = None, limb: str | None = None, side: int = 1,
                     plate_at_mm: float | None | EllipsisType = ...) -> dict:
        self._check_where(limb, side)
        if plate_at_mm is not ... and plate_at_mm is not None:
            self._check_at(plate_at_mm, "plate_at_mm")
        with self._lock:
            if plate_mm is not ...:
                self.plate_mm = plate_mm
            if plate_at_mm is not ...:
                self.plate_at_mm = plate_at_mm
                self._theta_c_for = None
            if T_amb_C is not None:
                self.T_amb_C = T_amb_C
            if noise is not None:
                self.noise.enabled = noise
        return {"plate_mm": self.plate_mm, "plate_at_mm": self.plate_at_mm, "T_amb_C": self.T_amb_C,
                "noise": self.noise.enabled}

    def _check_where(self, limb: str | None, side: int = 1) -> None:
        """The one limb, by its name or none; its plate on the side it bends toward (ParamError otherwise)."""
        if limb not in (None, LIMB):
            raise ParamError("limb", f"this rig has one limb ({LIMB}), not {limb!r}")
        if side != 1:
            raise ParamError("side", "the one-coil limb bends toward +1 only: its plate is on side +1")

    def _check_at(self, at_mm: float | None, field: str = "at_mm") -> float:
        """Arc length from the base of a load or plate (None: the tip); ParamError on ``field`` beyond the limb."""
        if at_mm is None:
            return self.p.L_mm
        if not 0.1 * self.p.L_mm <= at_mm <= self.p.L_mm:
            raise ParamError(field, f"a contact acts {0.1 * self.p.L_mm:g}..{self.p.L_mm:g} mm from the base "
                                    f"(the limb's length), not at {at_mm:g} mm")
        return float(at_mm)

    def push(self, force_N: float, duration_s: float, limb: str | None = None, at_mm: float | None = None) -> None:
        """A raised-cosine force pulse of peak ``force_N`` at ``at_mm`` from the base (the tip), starting now."""
        self._check_where(limb)
        s = self._check_at(at_mm)
        with self._lock:
            self._check_loads()
            self._pulses = np.vstack([self._pulses, [self.clock.now(), force_N, duration_s, s]])

    def press(self, depth_mm: float, duration_s: float, stiffness_N_per_mm: float = 0.8, limb: str | None = None,
              side: int = 1, at_mm: float | None = None) -> None:
        """A compliant pad pressed ``depth_mm`` into the limb at ``at_mm`` from the base (the tip), starting now."""
        self._check_where(limb, side)
        s = self._check_at(at_mm)
        with self._lock:
            self._check_loads()
            y0 = physics.point_displacement_scalar(self._state.theta, s, self.p.L_mm)
            self._pads = np.vstack([self._pads, [self.clock.now(), y0, depth_mm, duration_s, stiffness_N_per_mm, s]])

    def _check_loads(self) -> None:
        """Pushes and pads cost every physics step: at most ``limits.MAX_ACTIVE_LOADS`` at once."""
        self._drop_finished_loads(self.clock.now())
        if len(self._pulses) + len(self._pads) >= limits.MAX_ACTIVE_LOADS:
            raise TooManyLoads(f"{limits.MAX_ACTIVE_LOADS} pushes and pads are in progress: wait for one to end")

    def set_faults(self, actuator: str | None = None, limb: str | None = None, **changes) -> dict:
        """Inject or clear faults; checked whole before anything changes (ValueError: nothing changed).
        ``actuator`` and ``limb`` may name the one coil and limb."""
        if actuator not in (None, COIL) or limb not in (None, LIMB):
            raise ValueError(f"this rig has one actuator ({COIL}) on one limb ({LIMB})")
        unknown = sorted(k for k in changes if not hasattr(self.faults, k))
        if unknown:
            raise ValueError(f"unknown fault {unknown[0]!r}")
        with self._lock:
            for key, value in changes.items():
                if value is None and key != "current_stuck_A":     # null switches a fault off
                    value = type(getattr(Faults(), key))()
                setattr(self.faults, key, value)
            f, F = self.faults, self._sensors.F
            F[sensors.F_TC_OPEN], F[sensors.F_TC_DROPOUT] = float(f.tc_open), f.tc_dropout_prob
            F[sensors.F_CAM_LOST] = float(f.camera_lost)
            F[sensors.F_I_STUCK] = math.nan if f.current_stuck_A is None else f.current_stuck_A
            return asdict(self.faults)

    @property
    def applied_V(self) -> float:
        """The voltage the supply is set to now (what the last successful apply commanded)."""
        return self._voltage

    @property
    def truth(self) -> physics.LimbState:
        """The hidden physical state (for tests and docs; the controller never sees it)."""
        return self._state

    def limb(self, name: str | None = None) -> physics.LimbState:
        """The hidden state of limb ``name``, the rig's one limb (as a rig of several limbs names them)."""
        self._check_where(name)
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
            self._theta_c_val = physics.contact_angle_rad(self.plate_mm, self.p, self.plate_at_mm)
            self._theta_c_for = self.plate_mm
        return self._theta_c_val

    def _drop_finished_loads(self, t: float) -> None:
        if len(self._pulses) and np.any(self._pulses[:, 0] + self._pulses[:, 2] < t):
            self._pulses = self._pulses[self._pulses[:, 0] + self._pulses[:, 2] >= t]
        if len(self._pads) and np.any(self._pads[:, 0] + self._pads[:, 3] < t):
            self._pads = self._pads[self._pads[:, 0] + self._pads[:, 3] >= t]

    def _advance(self, t_end: float) -> None:
        """Step the physics up to ``t_end`` in ``physics_dt_s`` steps (the last one shorter if need be);
        each sensor samples at the first step end at or after each of its due times.

        A long span goes in chunks of at most ``sensors.MAX_STEPS_PER_CALL`` steps, so that one
        compiled call never draws more noise than the block has left.
        """
        dt = self.p.physics_dt_s
        b, noise, X = self._sensors, self.noise, self._X
        while t_end - self._t > 1e-12:
            span = t_end - self._t
            n_full = int(span / dt + 1e-9)
            if n_full > sensors.MAX_STEPS_PER_CALL:
                n_full, dt_last, chunk_end = sensors.MAX_STEPS_PER_CALL, 0.0, self._t + sensors.MAX_STEPS_PER_CALL * dt
            else:
                dt_last, chunk_end = span - n_full * dt, t_end
            if len(self._pulses) or len(self._pads):
                self._drop_finished_loads(self._t)
            X[0], X[1], X[2], X[3] = self._voltage, dt, dt_last if dt_last > 1e-12 else 0.0, self.T_amb_C
            X[4], X[5], X[6] = self._theta_c(), self.plate_mm is not None, self._t
            X[7] = 1e9 if self.plate_at_mm is None else self.plate_at_mm
            noise.ensure()
            sensors.advance_sampled(self._state.S, self._K, X, n_full, self._pulses, self._pads, b.next_t, b.period,
                                    b.C, b.F, b.O, b.pipe, b.meta, noise.normals, noise.uniforms, noise.state)
            self._t = chunk_end


_kernels_ready = False
_kernels_lock = threading.RLock()         # the scratch rig re-enters


def _compile_kernels(p: SimParams) -> None:
    """Compile every kernel a read calls, once per process, before any loop runs.

    Numba compiles on the first call; without its on-disk cache (a fresh clone, a new Python) that
    took 1.4 s at construction and 2.9 s in the first read on this machine, and the first read is
    the control loop's first tick: the watchdog fired at start-up. A scratch rig (its own noise,
    never the caller's) reads once with the output on, a plate, a push and a pad, so the types the
    loop will meet are all compiled here, on the thread that builds the rig.
    """
    global _kernels_ready
    with _kernels_lock:
        if _kernels_ready:
            return
        _kernels_ready = True              # before the scratch rig, which must not warm itself
        scratch = SimulatedRig(p, seed=0, clock=SimClock(None), plate_mm=30.0)
        scratch.apply(min(1.0, p.V_max_V))
        scratch.push(0.1, 0.05)
        scratch.press(1.0, 0.05)
        scratch.clock.sleep_until(0.1)
        scratch.read()
        scratch.close()

