"""The simulated bend sensor (docs/physics.md 11): a soft capacitive strip along the limb, as a Bend
Labs sensor bridged by a microcontroller would report it, in degrees.

The reading is

    y = g (1 + k_g dT_s) h(theta) + b0 + k_b dT_s + drift + noise

* ``h(theta)``: the true angle through a play operator of half-width ``hysteresis_frac / 2`` of the
  span (the strip's hysteresis, about 1 % of span: PMC10456843 measured 1.2 % on soft capacitive
  strain sensors);
* ``g``, ``b0``: the sensor's gain and offset after its factory calibration, drawn once per sensor;
* ``dT_s``: the strip's own temperature rise, a first-order low-pass (``tau_thermal_s``) of
  ``coupling`` times the mean rise of the coils beside it (the strip sits between them on the limb);
* ``drift``: a random walk of ``drift_deg_per_sqrt_min``;
* ``noise``: white, ``noise_deg`` (about 0.1 deg, SparkFun's Bend Labs library);
* a first-order lag ``lag_s`` (10-20 ms: under 22 ms response in PMC10456843), sampled at ``rate_hz``
  (up to 500 Hz).

The temperature coefficients ``k_g`` and ``k_b`` and the drift are **not sourced**: no datasheet we
have gives them. They are order-of-magnitude assumptions, stated here and in docs/simulator.md, so a
run shows what a temperature-sensitive strip would do to control on it; they are not fitted to anything.

The sensor is evaluated at each read of the rig from the physics state at that time (the lag is
integrated over the interval since the previous read, from the angle at the read), inside the rig's
compiled read; it draws from its own seeded generator, so adding it changed no other sensor's noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smasense.jit import njit


@dataclass(frozen=True)
class BendParams:
    span_deg: float = 90.0               # the calibrated range the hysteresis is a fraction of
    hysteresis_frac: float = 0.01        # ~1 % of span (PMC10456843: 1.2 %)
    gain_err: float = 0.02               # |g - 1| at most this, drawn once (factory calibration)
    offset_err_deg: float = 1.0          # |b0| at most this, drawn once
    k_g_per_C: float = 5e-4              # gain change per degC of the strip (assumption, unsourced)
    k_b_deg_per_C: float = 0.02          # offset change per degC of the strip (assumption, unsourced)
    coupling: float = 0.3                # the strip's rise over the coils' mean rise (assumption)
    tau_thermal_s: float = 20.0          # the strip's thermal lag behind the coils (assumption)
    drift_deg_per_sqrt_min: float = 0.05  # random walk (assumption, unsourced)
    noise_deg: float = 0.1               # white noise (SparkFun Bend Labs library)
    lag_s: float = 0.015                 # first-order response, 10-20 ms
    rate_hz: float = 100.0               # the bridge's line rate (the sensor goes to 500 Hz)

    def __post_init__(self) -> None:
        checks = {"span_deg": self.span_deg > 0, "hysteresis_frac": 0 <= self.hysteresis_frac < 0.2,
                  "gain_err": 0 <= self.gain_err < 0.5, "offset_err_deg": self.offset_err_deg >= 0,
                  "tau_thermal_s": self.tau_thermal_s > 0, "drift_deg_per_sqrt_min": self.drift_deg_per_sqrt_min >= 0,
                  "noise_deg": self.noise_deg >= 0, "lag_s": self.lag_s >= 0, "rate_hz": 0 < self.rate_hz <= 500}
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"bend sensor parameters out of range: {bad}")


# a strip's row S[...]: its state between reads, its calibration and its parameters (one row per limb,
# so the rig's compiled advance reads every strip of its limbs in the same call)
(S_T, S_LAG, S_H, S_DT_S, S_DRIFT, S_LAST, S_NEXT, S_STEP, S_F_LAG, S_F_THERMAL, S_F_DRIFT, S_CURSOR,
 S_G, S_B0, S_HALF_WIDTH, S_K_G, S_K_B, S_COUPLING, S_TAU, S_DRIFT_COEF, S_NOISE, S_LAG_S, S_RATE, N_S) = range(24)
BLOCK = 8192        # standard normals drawn ahead per strip (the generator's sequence, a block at a time)
LOW = BLOCK - 8     # a read draws two at most: fresh blocks once fewer than eight are left


@njit
def play(x: float, last: float, half_width: float) -> float:
    """The play (backlash) operator: the output follows ``x`` only once it is more than ``half_width`` away."""
    return min(max(last, x - half_width), x + half_width)


@njit
def bend_reading(h_deg: float, dT_s_C: float, drift_deg: float, g: float, b0_deg: float, k_g_per_C: float,
                 k_b_deg_per_C: float) -> float:
    """The sensor's noiseless reading (deg) for the play output ``h_deg`` and the strip's rise ``dT_s_C``."""
    return g * (1.0 + k_g_per_C * dT_s_C) * h_deg + b0_deg + k_b_deg_per_C * dT_s_C + drift_deg


@njit
def _next_normal(s, normals) -> float:
    x = normals[int(s[S_CURSOR])]
    s[S_CURSOR] += 1.0
    return x


@njit
def strip_read(s, normals, t_s: float, theta_deg: float, coil_rise_C: float, noise: bool) -> float:
    """Strip ``s`` (a row S[...]) read at ``t_s``: the latest line its bridge has sent, given the true angle
    and the coils' mean temperature rise over ambient at that time. Draws from ``normals`` at ``s[S_CURSOR]``."""
    if math.isnan(s[S_T]):
        s[S_T], s[S_LAG], s[S_H] = t_s, theta_deg, theta_deg
    dt = max(0.0, t_s - s[S_T])
    s[S_T] = t_s
    if dt > 0.0:
        if dt != s[S_STEP]:                   # a loop reads at one period: its decay factors once
            s[S_STEP] = dt
            s[S_F_LAG] = 1.0 - math.exp(-dt / s[S_LAG_S]) if s[S_LAG_S] > 0.0 else 1.0
            s[S_F_THERMAL] = 1.0 - math.exp(-dt / s[S_TAU])
            s[S_F_DRIFT] = s[S_DRIFT_COEF] * math.sqrt(dt / 60.0)
        s[S_LAG] += (theta_deg - s[S_LAG]) * s[S_F_LAG]
        s[S_DT_S] += (s[S_COUPLING] * coil_rise_C - s[S_DT_S]) * s[S_F_THERMAL]
        if noise and s[S_DRIFT_COEF] > 0.0:
            s[S_DRIFT] += s[S_F_DRIFT] * _next_normal(s, normals)
    s[S_H] = play(s[S_LAG], s[S_H], s[S_HALF_WIDTH])
    if math.isnan(s[S_LAST]) or t_s + 1e-12 >= s[S_NEXT]:      # a new line at the bridge's rate
        y = bend_reading(s[S_H], s[S_DT_S], s[S_DRIFT], s[S_G], s[S_B0], s[S_K_G], s[S_K_B])
        if noise and s[S_NOISE] > 0.0:
            y += s[S_NOISE] * _next_normal(s, normals)
        s[S_LAST] = round(y, 3)
        s[S_NEXT] = (math.floor(t_s * s[S_RATE]) + 1.0) / s[S_RATE]
    return s[S_LAST]


class BendSensor:
    """One limb's strip: its row of state and constants (``state``), and its own seeded noise.

    The simulated rig reads its strips inside its compiled advance (:func:`strip_read` on each limb's
    row); :meth:`read` is the same function for one strip on its own. ``adopt`` moves the row and the
    noise block into the rig's arrays, so both see one state."""

    def __init__(self, params: BendParams | None = None, seed: int | None = None, noise: bool = True) -> None:
        self.params = p = params or BendParams()
        self.noise = noise
        self.rng = np.random.default_rng(None if seed is None else (seed, 0xBE4D))
        self.g = 1.0 + float(self.rng.uniform(-p.gain_err, p.gain_err))
        self.b0 = float(self.rng.uniform(-p.offset_err_deg, p.offset_err_deg))
        self.state = np.zeros(N_S)
        self.state[[S_T, S_LAST, S_STEP]] = np.nan
        self.state[[S_G, S_B0, S_HALF_WIDTH, S_K_G, S_K_B, S_COUPLING, S_TAU, S_DRIFT_COEF, S_NOISE, S_LAG_S,
                    S_RATE]] = (self.g, self.b0, 0.5 * p.hysteresis_frac * p.span_deg, p.k_g_per_C, p.k_b_deg_per_C,
                                p.coupling, p.tau_thermal_s, p.drift_deg_per_sqrt_min, p.noise_deg, p.lag_s, p.rate_hz)
        self.normals = self.rng.standard_normal(BLOCK)

    def adopt(self, state: np.ndarray, normals: np.ndarray) -> None:
        """Keep the state in ``state`` and the noise block in ``normals`` (rows of the rig's arrays)."""
        state[:], normals[:] = self.state, self.normals
        self.state, self.normals = state, normals

    def refill(self) -> None:
        """A fresh block of the generator's normals once the last is nearly used."""
        used = int(self.state[S_CURSOR])
        if used > LOW:                        # the unread tail first, then as many fresh: one sequence
            self.normals[:] = np.concatenate([self.normals[used:], self.rng.standard_normal(used)])
            self.state[S_CURSOR] = 0.0

    def read(self, t_s: float, theta_deg: float, coil_rise_C: float) -> float:
        """The latest line the bridge has sent by ``t_s``, given the true angle and the coils' mean
        temperature rise over ambient at that time."""
        self.refill()
        return float(strip_read(self.state, self.normals, t_s, theta_deg, coil_rise_C, self.noise))

    @property
    def h_deg(self) -> float:
        return float(self.state[S_H])

    @property
    def dT_s_C(self) -> float:
        return float(self.state[S_DT_S])
