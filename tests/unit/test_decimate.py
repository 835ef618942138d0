"""Min/max decimation: bounded rows, every extreme kept."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from smasense.decimate import minmax, to_rows, window


def test_a_one_sample_spike_in_a_day_survives():
    t = np.arange(0, 24 * 3600, 0.05)                      # a day at 20 Hz: 1.7 M samples
    T = 25 + np.sin(t / 600)
    T[1_234_567] = 160.0
    theta = np.full_like(t, np.nan)
    theta[::7] = 10.0
    out = minmax({"t": t, "T": T, "theta": theta}, max_points=2000)
    assert len(out["t"]) <= 2000
    assert out["T"].max() == 160.0 and out["T"].min() == T.min()
    k = int(np.argmax(out["T"]))
    assert abs(out["t"][k] - t[1_234_567]) <= 24 * 3600 / 1000, "within one bucket of where it happened"
    assert np.all(np.diff(out["t"]) >= 0)
    assert np.nanmax(out["theta"]) == 10.0


@settings(max_examples=100, deadline=None)
@given(n=st.integers(3, 3000), max_points=st.integers(2, 400), seed=st.integers(0, 2**16))
def test_bounded_and_extremes_kept_per_column(n, max_points, seed):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 100, n))
    v = rng.normal(size=n)
    v[rng.uniform(size=n) < 0.2] = np.nan
    out = minmax({"t": t, "v": v}, max_points)
    assert len(out["t"]) == n if n <= max_points else len(out["t"]) <= max_points
    if np.isfinite(v).any():
        assert np.nanmax(out["v"]) == np.nanmax(v) and np.nanmin(out["v"]) == np.nanmin(v)


def test_window_and_rows():
    arrays = {"t": np.arange(10.0), "T": np.arange(10.0) * 2}
    w = window(arrays, 2.5, 6.0)
    assert w["t"].tolist() == [3.0, 4.0, 5.0, 6.0]
    arrays["T"][4] = np.nan
    assert to_rows(window(arrays, 4, 4), ["t", "T"]) == [{"t": 4.0, "T": None}]
