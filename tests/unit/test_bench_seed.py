"""One bench, one instrument: the simulated supplies' and thermocouples' calibration errors come from the bench's
seed (``--bench-seed``, default 0) in every command, and runs on one bench share them (docs/simulator.md, "One
bench")."""

from __future__ import annotations

import numpy as np

from smasense.config import Settings
from smasense.paper.pipeline import Context
from smasense.rig.factory import build_rig
from smasense.rig.sim.sensors import F_TC_BIAS, F_V_GAIN
from tests.forkserver import run_cli


def same(a: np.ndarray, b: np.ndarray) -> bool:
    return np.array_equal(a, b, equal_nan=True)        # a stuck-current slot is NaN when no fault is on


def errors(rig) -> np.ndarray:
    try:
        return rig.Fc.copy()
    finally:
        rig.close()


def test_servers_of_one_bench_share_its_instrument_and_another_bench_draws_its_own():
    one, two = (errors(build_rig(Settings(sim_seed=s, sim_speed=1000))) for s in (1, 2))
    other = errors(build_rig(Settings(sim_seed=1, sim_speed=1000, sim_bench_seed=7)))
    assert same(one, two) and not same(one, other)
    own = errors(build_rig(Settings(sim_seed=1, sim_speed=1000, sim_bench_seed=None)))   # null: from the run's seed
    assert not same(own, one)


def test_an_emulated_bench_takes_its_bench_seed():
    from smasense.emulate.limb import EmulatedBench

    a, b, c = (EmulatedBench("sim:pair", seed=s, bench_seed=k) for s, k in ((1, 0), (2, 0), (1, 4)))
    try:
        assert same(a.rig.Fc, b.rig.Fc) and not same(a.rig.Fc, c.rig.Fc)
        assert a.rig.Fc[0, F_TC_BIAS] != a.rig.Fc[1, F_TC_BIAS]     # each coil its own channel and thermocouple
    finally:
        for bench in (a, b, c):
            bench.rig.close()


def test_simulate_runs_on_one_bench_read_one_thermocouple(tmp_path):
    """The first reading of a noiseless thermocouple is the room plus the bench's bias: the same on one bench
    whatever the run's seed, another on another bench."""
    import pandas as pd

    quiet = tmp_path / "quiet.json"
    quiet.write_text('{"tc_noise_C": 0.0}')

    def first_T(seed, bench):
        out = tmp_path / f"s{seed}b{bench}.csv"
        run_cli(["simulate", "--kind", "babbling", "--duration", "10", "--hold-s", "5", "--seed", str(seed),
                 "--bench-seed", str(bench), "--sim-params", str(quiet), "--out", str(out), "--quiet"], check=True)
        return float(pd.read_csv(out)["T"].dropna().iloc[0])

    a, b, other = first_T(1, 0), first_T(2, 0), first_T(1, 9)
    assert a == b != other and abs(a - 25.0) <= 1.0, (a, b, other)


def test_reproduce_runs_every_stage_on_the_bench_it_names():
    from pathlib import Path

    from smasense.rig.sim import SimParams

    def ctx(**kw):
        return Context(storage=None, registry=None, quick=True, seed=3, sim_params=SimParams(),
                                 real_data=Path("/nonexistent"), minutes=5.0, **kw)

    assert ctx().bench == 3 and ctx(bench_seed=0).bench == 0


def test_the_bench_seed_draws_the_gain_it_reports():
    a = errors(build_rig(Settings(sim_seed=1, sim_speed=1000, sim_bench_seed=11)))
    b = errors(build_rig(Settings(sim_seed=5, sim_speed=1000, sim_bench_seed=11)))
    assert a[0, F_V_GAIN] == b[0, F_V_GAIN] != 1.0


def test_a_runs_drift_moves_its_errors_about_its_benchs_within_that_share_of_the_specification():
    from smasense.rig.sim import SimParams
    from smasense.rig.sim.rig import SimulatedRig
    from smasense.rig.sim.sensors import CALIBRATED, F_I_OFFSET

    def rig(seed: int, drift: float) -> SimulatedRig:
        return SimulatedRig(SimParams(run_drift=drift), seed=seed, instrument_seed=5)

    still = [rig(s, 0.0) for s in (1, 2)]
    assert same(still[0].Fc, still[1].Fc), "without drift a bench's runs read through one instrument"
    moved = [rig(s, 0.5) for s in (1, 2)]
    assert not same(moved[0].Fc, moved[1].Fc) and same(moved[0].Fc, rig(1, 0.5).Fc)   # the run's own, repeatably
    p = SimParams()
    spec = {F_TC_BIAS: p.tc_bias_C, F_I_OFFSET: p.i_offset_err_A, F_V_GAIN: p.V_gain_err}
    for j, limit in spec.items():
        assert abs(moved[0].Fc[0, j] - still[0].Fc[0, j]) <= 0.5 * limit + 1e-15, j
    assert all(moved[0].Fc[0, j] != still[0].Fc[0, j] for j, _ in CALIBRATED)
    # the drift draws apart from the run's noise: the noise stream is the one the run had without it
    assert np.array_equal(moved[0].noise.normals, still[0].noise.normals)


def test_each_limbs_camera_reads_its_benchs_zero_error_at_rest():
    from smasense.rig.base import SimClock
    from smasense.rig.sim import SimParams
    from smasense.rig.sim.rig import SimulatedRig
    from smasense.rig.sim.sensors import FL_CAM_BIAS

    def rest_theta(seed: int, bench: int) -> tuple[float, float]:
        rig = SimulatedRig(SimParams(), seed=seed, instrument_seed=bench, clock=SimClock(None))
        rig.noise.enabled = False
        rig.clock.sleep_until(2.0)
        theta = rig.read().values["theta"]
        rig.close()
        return theta, float(rig.Fl[0, FL_CAM_BIAS])

    (a, bias_a), (b, _), (c, bias_c) = rest_theta(1, 3), rest_theta(2, 3), rest_theta(1, 4)
    assert a == b != c, "one bench's camera, whatever the run; another bench's its own"
    # a straight limb at rest reads its camera's zero error (to the 1e-9 deg the rest pose leaves)
    assert abs(a - bias_a) < 1e-6 and abs(c - bias_c) < 1e-6 and 0 < abs(bias_a) <= SimParams().cam_bias_deg
