"""Control on the simulated rig (batch, same per-tick logic as the server)."""

import numpy as np
import pytest

from smasense.control.babbling import BabblingParams, BabblingPlan
from smasense.control.batch import (
    calibrate_thermal,
    new_sim_rig,
    run_plan,
    simulate_babbling,
)
from smasense.control.supervisor import Supervisor
from smasense.control.thermal import ThermalModel
from smasense.control.trip import HardTrip

RATE = 20.0


@pytest.fixture(scope="module")
def thermal():
    fit, samples = calibrate_thermal(new_sim_rig(101), rate_hz=RATE)
    return fit


def arr(samples, key):
    return np.array([np.nan if s[key] is None else s[key] for s in samples], dtype=float)


def test_thermal_fit_on_simulated_data_is_a_stable_heating_model(thermal):
    m = thermal.model
    assert 0.9 < m.a1 < 1.0 and m.a2 > 0
    assert thermal.rmse_C < 0.5


def test_babbling_at_100C_respects_T_max_and_the_supervisor_law(thermal):
    params = BabblingParams(T_max=100.0, gamma=0.8, n_setpoints=6, hold_s=40.0, seed=4)
    samples, info = simulate_babbling(params, seed=9, rate_hz=RATE, thermal_model=thermal.model)
    assert info["end_reason"] == "completed"
    T, u, u_nom = arr(samples, "T"), arr(samples, "u"), arr(samples, "u_nom")
    # the affine model is linear in volts while Joule heat goes as V^2, and the thermocouple lags:
    # the measured overshoot on the simulated rig is under 5 degC
    assert np.nanmax(T) <= 100.0 + 5.0, "measured T stays within 5 degC of T_max"
    assert np.nanmax(T) > 90.0, "the supervisor is what holds it, not a timid plan"
    assert np.any(u < u_nom - 0.05), "the supervisor limited the command at times"
    # every recorded (u_nom, u, T) follows u = max(floor, min(u_nom, gamma u*(T)))
    sup = Supervisor(thermal.model, 100.0, 0.8)
    V, i = arr(samples, "V"), arr(samples, "i")
    last_T, last_R = None, None
    checked = 0
    for k in range(len(samples)):
        if np.isfinite(T[k]):
            last_T = T[k]
        if np.isfinite(V[k]) and np.isfinite(i[k]) and i[k] > 1e-3:
            last_R = V[k] / i[k]
        if last_T is None or last_R is None:
            continue
        floor = 0.2 * last_R * 1.03
        expected = min(max(floor, min(u_nom[k], 0.8 * sup.u_star(last_T))), 3.2)
        assert u[k] == pytest.approx(expected, abs=1e-9), k
        checked += 1
    assert checked > 0.99 * len(samples)


def test_pi_holds_setpoints_in_free_motion(thermal):
    params = BabblingParams(T_max=135.0, setpoints=[25.0, 15.0, 30.0, 20.0], hold_s=60.0)
    samples, _ = simulate_babbling(params, seed=12, rate_hz=RATE, thermal_model=thermal.model)
    theta, sp, u = arr(samples, "theta"), arr(samples, "setpoint"), arr(samples, "u")
    hold = int(60 * RATE)
    for k in range(1, 4):                           # the first hold includes warming up from ambient
        last_quarter = slice(k * hold + 3 * hold // 4, (k + 1) * hold)
        err = np.nanmean(np.abs(theta[last_quarter] - sp[last_quarter]))
        if err < 2.0:
            continue
        # An overshoot the hysteresis holds: cooling, the limb keeps its angle until the wire reaches
        # the martensite line, so the PI backs the heat off and the angle stays put. Since issue 19
        # (kappa on the axial stress: the hot wire 2 % less resistive) the 30 deg step overshoots by
        # 2.1 deg and is held so, u falling 1.83 -> 1.70 V over the quarter.
        over, u_q = theta[last_quarter] - sp[last_quarter], u[last_quarter]
        assert err < 3.0 and np.nanmin(over) > 0, f"setpoint {sp[k * hold]}: settled mean error {err:.2f} deg"
        assert u_q[-20:].mean() < u_q[:20].mean() - 0.05, "an overshoot the PI does not back away from"


def test_hard_trip_fires_whatever_the_model_says():
    # a wrong model (claims heating barely raises T) lets the supervisor pass everything
    wrong = ThermalModel(0.5, 1e-4, 10.0, 1.0 / RATE)
    rig = new_sim_rig(3)
    plan = BabblingPlan(BabblingParams(T_max=140.0, setpoints=[60.0], hold_s=600.0), 3.2, 1.0 / RATE)
    samples, reason = run_plan(rig, plan, rate_hz=RATE, supervisor=Supervisor(wrong, 140.0, 1.0),
                               trip=HardTrip(trip_C=120.0))
    assert reason.startswith("fault: over-temperature")
    assert 120.0 < samples[-1]["T"] < 124.0
    assert samples[-1]["u"] < 0.5, "output to the floor on the tripping tick"


def test_hard_trip_fires_on_an_open_thermocouple():
    rig = new_sim_rig(3)
    plan = BabblingPlan(BabblingParams(T_max=100.0, setpoints=[20.0], hold_s=60.0), 3.2, 1.0 / RATE)
    sup = Supervisor(ThermalModel(0.998, 0.1, -0.02, 1.0 / RATE), 100.0, 0.8)
    calls = {"n": 0}
    original = plan.command

    def command(t, sample):
        calls["n"] += 1
        if calls["n"] == 200:
            rig.set_faults(tc_open=True)
        return original(t, sample)

    plan.command = command
    samples, reason = run_plan(rig, plan, rate_hz=RATE, supervisor=sup)
    assert reason.startswith("fault: thermocouple silent")
    assert 10.0 < samples[-1]["t"] < 11.5, "within about a second of the fault"


def test_each_hold_keeps_its_setpoint_to_its_end_and_the_list_repeats_over_a_longer_run():
    plan = BabblingPlan(BabblingParams(setpoints=[25.0, 15.0, 30.0], hold_s=5.0), 3.2, 1.0 / RATE)
    assert [plan.setpoint_at(t) for t in (0.0, 4.99, 5.0, 10.0, 15.0)] == [25.0, 25.0, 15.0, 30.0, 30.0], \
        "the tick that ends the run (t = duration) stays in the last hold rather than starting the next"
    longer = BabblingPlan(BabblingParams(setpoints=[25.0, 15.0, 30.0], hold_s=5.0, duration_s=22.0), 3.2, 1.0 / RATE)
    assert [longer.setpoint_at(t) for t in (15.0, 20.0, 22.0)] == [25.0, 15.0, 15.0]
    assert longer.progress(22.0)["setpoint_index"] == 4
