"""The paper's supervisor and the affine thermal model."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from smasense.control.supervisor import Supervisor, SupervisorError
from smasense.control.thermal import ThermalModel, ThermalModelError, fit_thermal_model


@settings(max_examples=300, deadline=None)
@given(
    a1=st.floats(0.5, 0.9999), a2=st.floats(1e-3, 2.0), a3=st.floats(-1.0, 2.0),
    T_max=st.floats(40.0, 150.0), gamma=st.floats(1e-3, 1.0),
    start_frac=st.floats(0.0, 1.0), u_nom=st.lists(st.floats(0.0, 1e4), min_size=1, max_size=200),
)
def test_supervisor_keeps_the_modelled_temperature_below_T_max(a1, a2, a3, T_max, gamma, start_frac, u_nom):
    # physical models: with no input the wire settles below T_max (a3/(1-a1) is about ambient);
    # otherwise no command u >= 0 can hold T_max and no supervisor could
    assume(a3 <= (1.0 - a1) * T_max)
    model = ThermalModel(a1, a2, a3, 0.05)
    sup = Supervisor(model, T_max, gamma)
    T = start_frac * T_max            # any start T <= T_max (from 0 degC)
    for un in u_nom:
        u = sup.limit(un, T)
        assert u <= un + 1e-12
        T = float(model.step(T, u))
        assert T <= T_max + 1e-9 * max(1.0, abs(T_max))


def test_supervisor_law_and_T_adj():
    m = ThermalModel(0.99, 0.1, 0.2, 0.05)
    sup = Supervisor(m, 100.0, 0.5)
    T_adj = (1 / 0.5 - 0.99 * 0.5 / 0.5) * 100.0 - 0.2 * 0.5 / 0.5
    assert sup.T_adj_C == pytest.approx(T_adj)
    assert sup.u_star(90.0) == pytest.approx((T_adj - 0.99 * 90.0 - 0.2) / 0.1)
    assert sup.limit(1.0, 90.0) == 1.0                        # nominal under the limit passes
    assert sup.limit(1e3, 90.0) == pytest.approx(0.5 * sup.u_star(90.0))
    assert sup.limit(0.0, 99.9, u_floor=0.37) == 0.37         # never below the current floor


@pytest.mark.parametrize("gamma", [0.0, -0.1, 1.01])
def test_gamma_outside_0_1_is_refused(gamma):
    with pytest.raises(SupervisorError, match="gamma"):
        Supervisor(ThermalModel(0.99, 0.1, 0.2, 0.05), 100.0, gamma)


@pytest.mark.parametrize("a1,a2,match", [(1.0, 0.1, "a1"), (-1.2, 0.1, "a1"), (0.99, 0.0, "a2"), (0.99, -0.1, "a2")])
def test_unphysical_thermal_models_are_refused(a1, a2, match):
    with pytest.raises(ThermalModelError, match=match):
        ThermalModel(a1, a2, 0.0, 0.05).validate()


def test_fit_recovers_known_coefficients_and_respects_segments():
    rng = np.random.default_rng(0)
    true = ThermalModel(0.97, 0.8, 0.75, 0.05)
    def simulate(T0, u):
        T = np.empty_like(u)
        T[0] = T0
        for k in range(len(u) - 1):
            T[k + 1] = true.step(T[k], u[k]) + rng.normal(0, 0.01)
        return T

    u = np.repeat(rng.uniform(0, 3, 40), 50)
    T = simulate(25.0, u)
    T2 = simulate(140.0, u[::-1].copy())      # a second run, starting hot: no pair may join the two
    seg = np.repeat([1, 2], len(u))
    fit = fit_thermal_model(np.concatenate([T, T2]), np.concatenate([u, u[::-1]]), 0.05, segments=seg)
    np.testing.assert_allclose([fit.model.a1, fit.model.a2, fit.model.a3], [true.a1, true.a2, true.a3], rtol=5e-3)
    assert fit.rmse_C < 0.02
    joined = fit_thermal_model(np.concatenate([T, T2]), np.concatenate([u, u[::-1]]), 0.05)
    assert joined.rmse_C > 2 * fit.rmse_C
    T[100:110] = np.nan                                      # lost readings are skipped, not fatal
    assert fit_thermal_model(T, u, 0.05).n_pairs == len(u) - 1 - 11


def test_fit_needs_varying_input():
    with pytest.raises(ThermalModelError, match="never changes"):
        fit_thermal_model(np.linspace(25, 30, 100), np.ones(100), 0.05)


def test_a_model_fitted_on_a_real_clocks_run_steps_at_its_loops_period(tmp_path):
    """On hardware a run's sample times are the rig's clock: the gaps jitter, and a loop under load runs each
    tick a little late, so their median was 0.05005 s on a 20-Hz loop. The model took that median as its
    period and was then refused by the loop it was fitted on ("holds for 19.98 Hz, the loop runs at 20 Hz").
    A run records its loop's rate; the fit steps at that period, and refuses samples far off it."""
    from smasense.errors import ParamError
    from smasense.experiments.supervision import fit_thermal_from_runs
    from smasense.storage import Storage

    rng = np.random.default_rng(3)
    n = 1200
    t = np.cumsum(0.05 + np.abs(rng.normal(0.0, 1e-4, n)))           # every gap a little long, as under load
    u = np.repeat([1.0, 2.5, 0.5, 2.0], n // 4)
    T = np.empty(n)
    T[0] = 25.0
    for k in range(n - 1):
        T[k + 1] = 0.998 * T[k] + 0.09 * u[k] + 0.05
    rows = [{"t": float(t[k]), "T": float(T[k]), "u": float(u[k]), "V": float(u[k]), "i": float(u[k]) / 3.0,
             "R": 3.0} for k in range(n)]
    storage = Storage(f"sqlite:///{tmp_path / 'db.sqlite'}")
    try:
        assert np.median(np.diff(t)) > 0.05 * (1 + 1e-3)            # the gaps alone would not give the loop's period
        run = storage.import_run("thermal_calibration", {}, rows, rig={"kind": "hardware", "loop_rate_hz": 20.0})
        assert fit_thermal_from_runs(storage, [run["id"]])["dt_s"] == 0.05
        slow = storage.import_run("thermal_calibration", {}, rows, rig={"kind": "hardware", "loop_rate_hz": 10.0})
        with pytest.raises(ParamError, match="did not keep its rate"):
            fit_thermal_from_runs(storage, [slow["id"]])
    finally:
        storage.close()
