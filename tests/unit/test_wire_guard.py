"""The two-node thermal model (the wire and the thermocouple's junction), its fit, the wire's observer, and the
supervisor's law applied to the wire (docs/thermal.md)."""

import math

import numpy as np
import pytest

from smasense.control.supervisor import Supervisor, SupervisorError
from smasense.control.thermal import (
    ThermalModel,
    ThermalModelError,
    TwoNodeModel,
    WireObserver,
    fit_thermal_model,
    fit_two_node,
    observer_gain,
)

DT = 0.05


def lab_like(rho: float = 0.4) -> TwoNodeModel:
    """A wire of 14 s and a junction of 3 s, 8 degC/W on the wire: the shape of the lab's coils."""
    a1 = math.exp(-DT / 14.0)
    return TwoNodeModel(a1, 8.0 * (1.0 - a1), 24.0, 3.0, rho, DT, "P")


def test_the_simulated_states_follow_the_models_recursion():
    m = lab_like()
    u = np.repeat([0.0, 4.0, 1.0, 6.0, 0.0], 300)
    Tw, Tj = m.simulate(u, 30.0)
    A, B, _ = m.matrices()
    x = m.at_rest(30.0)
    for k in range(len(u)):
        assert x[0] + m.T_amb_C == pytest.approx(Tw[k], abs=1e-9) and x[1] + m.T_amb_C == pytest.approx(Tj[k], abs=1e-9)
        x = A @ x + B * u[k]
    # steady: the junction holds its share of the wire's rise
    Tw_s, Tj_s = m.simulate(np.full(4000, 5.0), 24.0)
    assert (Tj_s[-1] - 24.0) == pytest.approx(m.rho * (Tw_s[-1] - 24.0), rel=1e-6)


def test_the_fit_recovers_the_model_that_made_the_readings_and_states_its_uncertainty():
    m = lab_like()
    rng = np.random.default_rng(3)
    u = np.repeat(rng.uniform(0.0, 8.0, 30), 500)
    _, Tj = m.simulate(u, 24.0)
    T = np.round(Tj + rng.normal(0.0, 0.1, len(Tj)), 2)
    fit = fit_two_node(T, u, DT, input="P", rho=m.rho)
    got = fit.estimate.model
    assert got.tau_w_s == pytest.approx(14.0, rel=0.02) and got.tau_j_s == pytest.approx(3.0, rel=0.05)
    assert got.a2 / (1 - got.a1) == pytest.approx(8.0, rel=0.02) and got.T_amb_C == pytest.approx(24.0, abs=0.2)
    assert fit.rmse_C == pytest.approx(0.1, rel=0.3)
    for name, s in fit.sigma.items():
        assert 0.0 < s < math.inf, name
    # at the wrong share the reading is fitted as well, and the wire is wrong: rho is stated, never fitted
    other = fit_two_node(T, u, DT, input="P", rho=0.8)
    assert other.rmse_C == pytest.approx(fit.rmse_C, rel=0.05)
    assert other.estimate.model.a2 / (1 - other.estimate.model.a1) == pytest.approx(8.0 * 0.4 / 0.8, rel=0.03)
    with pytest.raises(ThermalModelError):
        fit_two_node(T, u, DT, rho=0.0)


def test_the_observer_finds_a_hot_wire_the_reading_lags_and_a_lost_reading_predicts():
    m = lab_like()
    est = observer_gain(m, q_wire_C2=0.05, r_tc_C2=0.01)
    assert all(0.0 < g for g in est.gain)
    u = np.concatenate([np.zeros(100), np.full(400, 7.0), np.zeros(600)])
    Tw, Tj = m.simulate(u, 24.0)
    obs = WireObserver(est)
    err = []
    for k in range(len(u)):
        reading = None if 700 <= k < 760 else float(Tj[k])         # three seconds without a reading
        err.append(obs.step(reading, float(u[k - 1]) if k else None) - Tw[k])
    err = np.abs(err)
    assert err.max() < 1e-6, "with the true model and exact readings the estimate is the wire"
    # from a wrong start (the observer starts at rest at the reading, the wire already 40 degC above it)
    obs = WireObserver(est)
    hot = m.at_rest(24.0) + np.array([40.0, 0.0])
    x, errs = hot, []
    A, B, C = m.matrices()
    for k in range(600):
        errs.append(abs(obs.step(float(x[1] + 24.0), 0.0 if k else None) - (x[0] + 24.0)))
        x = A @ x
    assert errs[0] > 30.0 and max(errs[400:]) < 0.5 * errs[0] * math.exp(-1), "the error decays"


def test_guarding_the_wire_keeps_the_modelled_wire_under_T_max_where_the_readings_guard_does_not():
    """On the model itself: the paper's law bounds the reading, so a junction at 0.4 of the wire's rise lets
    the wire go to 24 + (T_max - 24) / 0.4; the wire's guard holds the wire at T_max."""
    m = lab_like()
    T_max, R = 80.0, 2.0
    est = observer_gain(m, q_wire_C2=0.05, r_tc_C2=0.01)
    reading_model = fit_thermal_model(*_calibration(m), DT, input="P").model
    peaks = {}
    for guard in ("thermocouple", "wire"):
        sup = Supervisor(reading_model, T_max, 0.8, guard=guard, wire=est)
        obs = WireObserver(est)
        x, u_prev, peak = m.at_rest(24.0), None, -math.inf
        A, B, _ = m.matrices()
        for k in range(6000):
            T_reading = float(x[1] + m.T_amb_C)
            T_hat = obs.step(T_reading, u_prev)
            V = sup.limit(6.0, T_hat if guard == "wire" else T_reading, 0.0, R)
            u_prev = V * V / R
            x = A @ x + B * u_prev
            peak = max(peak, float(x[0] + m.T_amb_C))
        peaks[guard] = peak
    assert peaks["wire"] <= T_max + 1e-6
    assert peaks["thermocouple"] > T_max + 0.5 * (T_max - 24.0), peaks


def _calibration(m: TwoNodeModel):
    u = np.repeat([0.0, 2.0, 4.0, 6.0, 8.0, 0.0], 1200)
    _, Tj = m.simulate(u, 24.0)
    return Tj, u


def test_the_wire_guard_needs_a_two_node_model_and_no_lead():
    reading = ThermalModel(0.99, 0.01, 0.2, DT, "P")
    with pytest.raises(SupervisorError, match="two-node"):
        Supervisor(reading, 80.0, 0.8, guard="wire")
    est = observer_gain(lab_like(), 0.05, 0.01)
    with pytest.raises(SupervisorError, match="lead_s"):
        Supervisor(reading, 80.0, 0.8, lead_s=2.6, guard="wire", wire=est)
    with pytest.raises(SupervisorError, match="guard"):
        Supervisor(reading, 80.0, 0.8, guard="junction")
    s = Supervisor(reading, 80.0, 0.8, guard="wire", wire=est)
    assert s.law == est.model.wire() and s.describe()["guard"] == "wire"
    assert Supervisor(reading, 80.0, 0.8, wire=est).law == reading, "the reading's guard keeps the paper's model"
