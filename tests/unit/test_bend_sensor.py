"""The simulated bend sensor's error model (docs/physics.md 11): one test per term, each against its control."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smasense.rig.sim.bend import BendParams, BendSensor, play

QUIET = dict(noise_deg=0.0, drift_deg_per_sqrt_min=0.0, gain_err=0.0, offset_err_deg=0.0, k_g_per_C=0.0,
             k_b_deg_per_C=0.0, hysteresis_frac=0.0, lag_s=0.0)


def sensor(**kw) -> BendSensor:
    return BendSensor(BendParams(**(QUIET | kw)), seed=1)


def hold(s: BendSensor, theta: float, rise: float = 0.0, t0: float = 0.0, seconds: float = 2.0, dt: float = 0.01):
    t, y = t0, None
    while t < t0 + seconds - 1e-9:
        t += dt
        y = s.read(t, theta, rise)
    return t, y


def test_an_ideal_sensor_reads_the_angle():
    _, y = hold(sensor(), 30.0)
    assert y == pytest.approx(30.0, abs=1e-3)


def test_gain_and_offset_are_drawn_once_within_their_bounds():
    s = BendSensor(BendParams(**(QUIET | {"gain_err": 0.02, "offset_err_deg": 1.0})), seed=4)
    assert abs(s.g - 1.0) <= 0.02 and abs(s.b0) <= 1.0 and (s.g != 1.0 or s.b0 != 0.0)
    _, y10 = hold(s, 10.0)
    _, y40 = hold(s, 40.0, t0=2.0)
    assert (y40 - y10) / 30.0 == pytest.approx(s.g, abs=1e-4) and y10 == pytest.approx(s.g * 10.0 + s.b0, abs=1e-3)


def test_the_strips_temperature_moves_gain_and_offset_through_its_own_lag():
    s = sensor(k_g_per_C=5e-4, k_b_deg_per_C=0.02, coupling=0.3, tau_thermal_s=20.0)
    _, cold = hold(s, 30.0, rise=0.0, seconds=1.0)
    _, early = hold(s, 30.0, rise=60.0, t0=1.0, seconds=1.0)      # the coils at +60 C: the strip lags behind
    _, late = hold(s, 30.0, rise=60.0, t0=2.0, seconds=200.0, dt=0.5)
    dT = 0.3 * 60.0
    assert cold == pytest.approx(30.0, abs=1e-3)
    assert late == pytest.approx(30.0 * (1 + 5e-4 * dT) + 0.02 * dT, abs=0.01)
    assert 30.0 < early < 30.0 + 0.1 * (late - 30.0), "a 20 s thermal lag: one second in, barely moved"


def test_hysteresis_is_a_play_of_half_its_width_either_way():
    s = sensor(hysteresis_frac=0.01, span_deg=90.0)               # 0.9 deg wide: +-0.45
    hold(s, 0.0)
    _, up = hold(s, 30.0, t0=2.0)
    _, down = hold(s, 30.0 - 0.3, t0=4.0)                         # a reversal inside the play: no change
    assert up == pytest.approx(30.0 - 0.45, abs=1e-3) and down == pytest.approx(up, abs=1e-3)
    _, back = hold(s, 20.0, t0=6.0)
    assert back == pytest.approx(20.0 + 0.45, abs=1e-3)
    assert play(5.0, 0.0, 1.0) == 4.0 and play(0.5, 0.0, 1.0) == 0.0


def test_drift_is_a_random_walk_that_grows_as_the_root_of_time():
    ends = []
    for seed in range(40):
        s = BendSensor(BendParams(**(QUIET | {"drift_deg_per_sqrt_min": 0.05})), seed=seed)
        ends.append(hold(s, 10.0, seconds=3600.0, dt=5.0)[1] - 10.0)
    spread = float(np.std(ends))
    assert spread == pytest.approx(0.05 * math.sqrt(60.0), rel=0.35), spread     # 0.39 deg after an hour


def test_noise_is_white_of_its_stated_size():
    s = sensor(noise_deg=0.1)
    ys = [s.read(0.01 * k, 25.0, 0.0) for k in range(1, 3001)]
    assert np.std(ys) == pytest.approx(0.1, rel=0.1) and np.mean(ys) == pytest.approx(25.0, abs=0.01)


def test_the_lag_is_first_order_of_its_time_constant():
    s = sensor(lag_s=0.015)
    s.read(0.0, 0.0, 0.0)
    y = s.read(0.015, 10.0, 0.0)                                  # one time constant after a 10 deg step
    assert y == pytest.approx(10.0 * (1 - math.exp(-1)), abs=0.01)


def test_a_line_comes_at_the_bridges_rate_and_holds_between():
    s = sensor(rate_hz=100.0, noise_deg=0.1)
    a = s.read(0.0101, 10.0, 0.0)
    assert s.read(0.0105, 10.0, 0.0) == a, "within one 10 ms line period the same line"
    assert s.read(0.0201, 10.0, 0.0) != a


def test_the_simulated_rig_reports_the_bend_beside_the_camera():
    from smasense.rig.base import SimClock
    from smasense.rig.sim.rig import SimulatedRig

    rig = SimulatedRig(seed=3, clock=SimClock(None))
    rig.apply(2.2)
    rig.clock.sleep_until(60.0)
    r = rig.read()
    assert r.values["bend"] is not None and r.values["theta"] is not None
    assert abs(r.values["bend"] - math.degrees(rig.limb().theta)) < 3.0 and rig.describe().has_bend
