"""Sensor models of the simulated rig (docs/physics.md section 6): each samples at its own rate, adds
noise and quantisation, and holds its value; the camera's frames reach the reader after a latency.

Each coil has a supply channel and a thermocouple, each limb a camera angle and a force plate. Sampling
happens inside the rig's compiled advance (:func:`sample_due` after every physics step): each instrument
that is due takes its value from the state at that step end. The instruments' schedules, calibration
errors, faults and last values live in small arrays the rig owns; noise comes from seeded blocks drawn
ahead by :class:`Noise`, so a run is a pure function of the seed.
"""

from __future__ import annotations

import math

import numpy as np

from smasense.jit import njit
from smasense.rig.sim import kernel
from smasense.rig.sim import physics as ph
from smasense.rig.sim.params import SimParams

# constants C[...] (from SimParams)
(C_V_NOISE, C_V_RES, C_I_NOISE, C_I_RES, C_TC_NOISE, C_TC_RES, C_CAM_NOISE, C_CAM_LATENCY, C_CAM_DROP,
 C_CAM_OUTLIER_P, C_CAM_OUTLIER_DEG, C_PLATE_NOISE, N_C) = range(13)
# session calibration and faults F[...] (mutable; NaN current_stuck = not stuck)
(F_V_GAIN, F_V_OFFSET, F_I_GAIN, F_I_OFFSET, F_TC_BIAS, F_TC_OPEN, F_TC_DROPOUT, F_I_STUCK, N_F) = range(9)
# the noise source's state (Noise.state[...]): next normal, next uniform, noise on (1) or off (0)
N_NEXT_NORMAL, N_NEXT_UNIFORM, N_ON = range(3)
# what a read sees, NaN for nothing usable: a coil's Oc[k, ...] and a limb's Ol[l, ...]; a coil's O_TW is
# no instrument's but the wire's true temperature at the read (the truth column T_wire, as F_ext is the plate's)
O_V, O_I, O_T, O_TW = range(4)
O_THETA, O_F, O_BEND = range(3)
# a limb's camera: lost (1) or not, and its zero's calibration error Fl[l, ...]
FL_CAM_LOST, FL_CAM_BIAS, N_FL = range(3)
PIPE = 32          # camera frames in flight (latency / frame period, with room to spare)
BLOCK = 8192       # draws generated ahead per block
RESERVE = 1024     # draws left before a compiled advance (the rig bounds its steps per call by it)
LOW = BLOCK - RESERVE


@njit
def _quantise(x: float, step: float) -> float:
    return np.round(np.round(x / step) * step, 9)


class Noise:
    """Seeded noise source; ``enabled=False`` makes every sensor ideal (still quantised).

    Draws come from blocks generated ahead (one numpy call per 8192 draws); the compiled sensors
    and the Python side share the blocks through ``state`` (cursors and the on/off switch), so the
    sequence is a function of the seed.
    """

    BLOCK = BLOCK
    RESERVE = RESERVE
    LOW = LOW

    def __init__(self, seed: int | list[int] | None) -> None:
        self.rng = np.random.default_rng(seed)
        self.normals = self.rng.standard_normal(self.BLOCK)
        self.uniforms = self.rng.random(self.BLOCK)
        self.state = np.array([0, 0, 1], dtype=np.int64)

    @property
    def enabled(self) -> bool:
        return bool(self.state[N_ON])

    @enabled.setter
    def enabled(self, on: bool) -> None:
        self.state[N_ON] = 1 if on else 0

    def ensure(self) -> None:
        """Fresh blocks when fewer than ``RESERVE`` draws are left (the rig calls it when its compiled advance
        reports a block low, so the next advance finds ``RESERVE`` draws)."""
        if self.state[N_NEXT_NORMAL] > self.LOW:
            self.normals = self.rng.standard_normal(self.BLOCK)
            self.state[N_NEXT_NORMAL] = 0
        if self.state[N_NEXT_UNIFORM] > self.LOW:
            self.uniforms = self.rng.random(self.BLOCK)
            self.state[N_NEXT_UNIFORM] = 0

    def uniform(self, lo: float, hi: float) -> float:
        """A draw for a per-session calibration error: drawn whether or not noise is on."""
        self.ensure()
        u = float(self.uniforms[self.state[N_NEXT_UNIFORM]])
        self.state[N_NEXT_UNIFORM] += 1
        return lo + (hi - lo) * u


@njit
def _normal(sigma, normals, noise) -> float:
    if noise[N_ON] == 0 or sigma <= 0.0:
        return 0.0
    x = normals[noise[N_NEXT_NORMAL]]
    noise[N_NEXT_NORMAL] += 1
    return sigma * x


@njit
def _chance(p, uniforms, noise) -> bool:
    if noise[N_ON] == 0 or p <= 0.0:
        return False
    u = uniforms[noise[N_NEXT_UNIFORM]]
    noise[N_NEXT_UNIFORM] += 1
    return u < p


@njit
def _take(next_t, period, k, t) -> None:
    """Schedule sensor ``k``'s next sample after one taken at ``t`` (skipping missed periods)."""
    next_t[k] += period[k] * max(1.0, math.floor((t - next_t[k]) / period[k]) + 1.0)


@njit
def sample_due(t, V, CS, K, LS, next_t, period, C, Fc, Fl, Oc, Ol, pipe, meta, normals, uniforms, noise) -> None:
    """Every instrument due at ``t`` takes its value: coil k's supply (slot 2k) and thermocouple (2k+1),
    limb l's camera (2n+2l) and plate (2n+2l+1). A dropped frame pushes nothing: the last value holds."""
    n_c = CS.shape[0]
    for k in range(n_c):
        a = 2 * k
        if t + 1e-12 >= next_t[a]:
            Vr = V[k] * Fc[k, F_V_GAIN] + Fc[k, F_V_OFFSET] + _normal(C[C_V_NOISE], normals, noise)
            i = V[k] / (CS[k, ph.S_RWIRE] + K[k, ph.K_RLEAD]) * Fc[k, F_I_GAIN] + Fc[k, F_I_OFFSET] \
                + _normal(C[C_I_NOISE], normals, noise)
            if not math.isnan(Fc[k, F_I_STUCK]):
                i = Fc[k, F_I_STUCK]
            Oc[k, O_V] = _quantise(max(Vr, 0.0), C[C_V_RES])
            Oc[k, O_I] = _quantise(max(i, 0.0), C[C_I_RES])
            _take(next_t, period, a, t)
        if t + 1e-12 >= next_t[a + 1]:
            lost = Fc[k, F_TC_OPEN] != 0.0 or _chance(Fc[k, F_TC_DROPOUT], uniforms, noise)
            Oc[k, O_T] = np.nan if lost else _quantise(
                CS[k, ph.S_TTC] + Fc[k, F_TC_BIAS] + _normal(C[C_TC_NOISE], normals, noise), C[C_TC_RES])
            _take(next_t, period, a + 1, t)
    for l in range(LS.shape[0]):
        a = 2 * n_c + 2 * l
        if t + 1e-12 >= next_t[a]:
            if Fl[l, FL_CAM_LOST] != 0.0:
                _push_frame(pipe[l], meta[l], t + C[C_CAM_LATENCY], np.nan)
            elif not _chance(C[C_CAM_DROP], uniforms, noise):
                theta = math.degrees(LS[l, kernel.L_THETA]) + Fl[l, FL_CAM_BIAS] + _normal(C[C_CAM_NOISE], normals,
                                                                                          noise)
                if _chance(C[C_CAM_OUTLIER_P], uniforms, noise):
                    theta += C[C_CAM_OUTLIER_DEG] * (1.0 if _chance(0.5, uniforms, noise) else -1.0)
                _push_frame(pipe[l], meta[l], t + C[C_CAM_LATENCY], theta)
            _take(next_t, period, a, t)
        if t + 1e-12 >= next_t[a + 1]:
            Ol[l, O_F] = LS[l, kernel.L_FPLATE] + LS[l, kernel.L_TIP] + _normal(C[C_PLATE_NOISE], normals, noise)
            _take(next_t, period, a + 1, t)


@njit
def _push_frame(pipe, meta, visible_t, value) -> None:
    j = (meta[0] + meta[1]) % PIPE
    pipe[j, 0], pipe[j, 1] = visible_t, value
    if meta[1] < PIPE:
        meta[1] += 1
    else:
        meta[0] = (meta[0] + 1) % PIPE          # full: the oldest frame is overwritten


def sensor_constants(p: SimParams) -> np.ndarray:
    """The sensors' noise, resolution, latency and frame-loss constants ``C[...]``."""
    C = np.zeros(N_C)
    C[[C_V_NOISE, C_V_RES, C_I_NOISE, C_I_RES, C_TC_NOISE, C_TC_RES, C_CAM_NOISE, C_CAM_LATENCY, C_CAM_DROP,
       C_CAM_OUTLIER_P, C_CAM_OUTLIER_DEG, C_PLATE_NOISE]] = (
        p.V_noise_V, p.V_resolution_V, p.i_noise_A, p.i_resolution_A, p.tc_noise_C, p.tc_resolution_C,
        p.cam_noise_deg, p.cam_latency_s, p.cam_drop_prob, p.cam_outlier_prob, p.cam_outlier_deg, p.plate_noise_N)
    return C


# the calibration errors of F[...] and their values on a perfect instrument
CALIBRATED = ((F_TC_BIAS, 0.0), (F_I_GAIN, 1.0), (F_I_OFFSET, 0.0), (F_V_GAIN, 1.0), (F_V_OFFSET, 0.0))


def camera_calibration(p: SimParams, cal: Noise, n_limbs: int) -> np.ndarray:
    """Each of ``n_limbs`` cameras: not lost, and its zero's error drawn once from ``cal`` (``Fl[l, ...]``)."""
    F = np.zeros((n_limbs, N_FL))
    for l in range(n_limbs):
        F[l, FL_CAM_BIAS] = cal.uniform(-p.cam_bias_deg, p.cam_bias_deg)
    return F


def calibration(p: SimParams, cal: Noise) -> np.ndarray:
    """One supply channel's and thermocouple's per-session calibration errors and faults ``F[...]``, drawn
    once from ``cal`` like a real instrument's (no fault on)."""
    F = np.zeros(N_F)
    F[F_TC_BIAS] = cal.uniform(-p.tc_bias_C, p.tc_bias_C)
    F[F_I_GAIN] = 1.0 + cal.uniform(-p.i_gain_err, p.i_gain_err)
    F[F_I_OFFSET] = cal.uniform(-p.i_offset_err_A, p.i_offset_err_A)
    F[F_V_GAIN] = 1.0 + cal.uniform(-p.V_gain_err, p.V_gain_err)
    F[F_V_OFFSET] = cal.uniform(-p.V_offset_err_V, p.V_offset_err_V)
    F[F_I_STUCK] = np.nan
    return F
