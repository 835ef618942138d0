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
integrated over the interval since the previous read, from the angle at the read); it draws from its
own seeded generator, so adding it changed no other sensor's noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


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


def play(x: float, last: float, half_width: float) -> float:
    """The play (backlash) operator: the output follows ``x`` only once it is more than ``half_width`` away."""
    return min(max(last, x - half_width), x + half_width)


def bend_reading(h_deg: float, dT_s_C: float, drift_deg: float, g: float, b0_deg: float, p: BendParams) -> float:
    """The sensor's noiseless reading (deg) for the play output ``h_deg`` and the strip's rise ``dT_s_C``."""
    return g * (1.0 + p.k_g_per_C * dT_s_C) * h_deg + b0_deg + p.k_b_deg_per_C * dT_s_C + drift_deg


@dataclass
class BendSensor:
    """One limb's strip: its state between reads and its own seeded noise."""

    params: BendParams = field(default_factory=BendParams)
    seed: int | None = None
    noise: bool = True
    t_s: float | None = None
    theta_lag_deg: float = 0.0
    h_deg: float = 0.0
    dT_s_C: float = 0.0
    drift_deg: float = 0.0
    last: float | None = None
    next_sample_t: float = 0.0

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(None if self.seed is None else (self.seed, 0xBE4D))
        p = self.params
        self.g = 1.0 + float(self.rng.uniform(-p.gain_err, p.gain_err))
        self.b0 = float(self.rng.uniform(-p.offset_err_deg, p.offset_err_deg))
        self._normals: list[float] = []        # the generator's next standard normals, drawn a block at a time
        self._dt: float | None = None        # the last interval, and its decay factors (a loop reads at one period)
        self._factors: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def _normal(self) -> float:
        """The generator's next standard normal (the same sequence as drawing one at a time)."""
        if not self._normals:
            self._normals = self.rng.standard_normal(256).tolist()[::-1]
        return self._normals.pop()

    def read(self, t_s: float, theta_deg: float, coil_rise_C: float) -> float:
        """The latest line the bridge has sent by ``t_s``, given the true angle and the coils' mean
        temperature rise over ambient at that time."""
        p = self.params
        if self.t_s is None:
            self.t_s, self.theta_lag_deg, self.h_deg = t_s, theta_deg, theta_deg
        dt = max(0.0, t_s - self.t_s)
        self.t_s = t_s
        if dt > 0:
            if dt != self._dt:
                self._dt, self._factors = dt, (1.0 - math.exp(-dt / p.lag_s) if p.lag_s > 0 else 1.0,
                                               1.0 - math.exp(-dt / p.tau_thermal_s),
                                               p.drift_deg_per_sqrt_min * math.sqrt(dt / 60.0))
            lag, thermal, drift = self._factors
            self.theta_lag_deg += (theta_deg - self.theta_lag_deg) * lag
            self.dT_s_C += (p.coupling * coil_rise_C - self.dT_s_C) * thermal
            if self.noise and p.drift_deg_per_sqrt_min > 0:
                self.drift_deg += drift * self._normal()
        self.h_deg = play(self.theta_lag_deg, self.h_deg, 0.5 * p.hysteresis_frac * p.span_deg)
        if self.last is None or t_s + 1e-12 >= self.next_sample_t:      # a new line at the bridge's rate
            y = bend_reading(self.h_deg, self.dT_s_C, self.drift_deg, self.g, self.b0, p)
            if self.noise and p.noise_deg > 0:
                y += p.noise_deg * self._normal()
            self.last = round(float(y), 3)
            self.next_sample_t = (math.floor(t_s * p.rate_hz) + 1) / p.rate_hz
        return self.last
