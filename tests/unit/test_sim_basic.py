"""The first simulated rig: physics stepping in time (not canned curves), seeded, behind the Rig protocol."""

import math

import pytest

from smasense.rig.base import SimClock
from smasense.rig.sim import SimParams, SimulatedRig, physics


def run_rig(rig: SimulatedRig, voltage: float, seconds: float, rate_hz: float = 20.0):
    out = []
    period = 1.0 / rate_hz
    t0 = rig.clock.now()
    for k in range(1, int(seconds * rate_hz) + 1):
        rig.clock.sleep_until(t0 + k * period)
        out.append(rig.read())
        rig.apply(voltage)
    return out


def test_joule_heating_and_cooling_follow_the_thermal_time_constant():
    p = SimParams()
    rig = SimulatedRig(p, seed=0, clock=SimClock(None))
    rig.apply(1.5)                                                  # about 0.8 A, below A_s
    rig.clock.sleep_until(p.thermal_tau_s)
    rig.read()
    rise_after_tau = rig.coil().T_w - 25.0
    rig.clock.sleep_until(21 * p.thermal_tau_s)
    rig.read()
    s = rig.coil()
    # first order: 63 % of the final rise after one time constant; about +54 K at 1 A
    assert rise_after_tau / (s.T_w - 25.0) == pytest.approx(1 - math.exp(-1), abs=0.035)  # R(T) shifts it slightly
    # steady state P/(h A)
    i = 1.5 / s.R_wire
    assert s.T_w - 25.0 == pytest.approx(i**2 * s.R_wire / (p.h_W_m2K * p.wire_surface_m2), rel=0.01)


def test_steady_state_check_of_the_spec():
    # docs/physics.md 4: R' = 4.3 ohm/m, h = 50 W/m2K: 1 A gives +54 K, 1.5 A gives +121 K
    p = SimParams(h_W_m2K=50.0)
    per_metre = 4.3 / (p.h_W_m2K * math.pi * p.d_mm * 1e-3)
    assert per_metre * 1.0**2 == pytest.approx(54.0, abs=0.5)
    assert per_metre * 1.5**2 == pytest.approx(121.0, abs=1.5)


def test_martensite_fraction_is_hysteretic():
    p = SimParams()
    heat = physics.initial_phase(25.0, p)
    xs_heat = {}
    for T in range(25, 140):
        heat = physics.phase_update(heat, float(T), 0.0, p)
        xs_heat[T] = heat.xi
    cool = heat
    xs_cool = {}
    for T in range(140, 24, -1):
        cool = physics.phase_update(cool, float(T), 0.0, p)
        xs_cool[T] = cool.xi
    assert xs_heat[80] == 1.0 and xs_cool[80] == 0.0       # same T, two phases
    assert xs_heat[120] == 0.0 and xs_cool[40] == 1.0


def test_heating_the_wire_bends_the_limb_and_lowers_resistance():
    rig = SimulatedRig(seed=3, clock=SimClock(None))
    cold = run_rig(rig, 1.2, 5)[-1]
    hot = run_rig(rig, 2.45, 90)[-1]
    assert cold.values["theta"] < 2.0 and hot.values["theta"] > 30.0
    assert cold.values["V"] / cold.values["i"] > 1.75 and hot.values["V"] / hot.values["i"] < 1.75
    assert hot.values["T"] > 100.0


def test_plate_blocks_the_limb_and_reads_a_force():
    rig = SimulatedRig(seed=3, clock=SimClock(None), plate_mm=20.0)
    last = run_rig(rig, 2.45, 90)[-1]
    theta_c = math.degrees(physics.contact_angle_rad(20.0, rig.params))
    assert last.values["theta"] == pytest.approx(theta_c, abs=1.0)
    assert last.values["F_ext"] > 0.02


def test_same_seed_same_commands_same_samples():
    a = run_rig(SimulatedRig(seed=11, clock=SimClock(None)), 2.0, 20)
    b = run_rig(SimulatedRig(seed=11, clock=SimClock(None)), 2.0, 20)
    c = run_rig(SimulatedRig(seed=12, clock=SimClock(None)), 2.0, 20)
    assert a == b
    assert a != c


def test_rigs_on_one_instrument_share_its_calibration_errors_and_not_its_noise():
    # one bench's runs read through the same supply and thermocouple: the same offsets and gains
    def rig(seed, instrument):
        r = SimulatedRig(seed=seed, clock=SimClock(None), instrument_seed=instrument)
        r.noise.enabled = False
        return r

    def settled(r):
        last = run_rig(r, 1.0, 20)[-1]
        return last.values["V"], last.values["i"], last.values["T"]

    assert settled(rig(1, 7)) == settled(rig(2, 7))            # noise off: only calibration differs
    assert settled(rig(1, 7)) != settled(rig(1, 8))
    assert settled(rig(1, None)) != settled(rig(2, None))     # without one, each run has its own
    noisy = [run_rig(SimulatedRig(seed=s, clock=SimClock(None), instrument_seed=7), 1.0, 5) for s in (1, 2)]
    assert noisy[0] != noisy[1]


def test_out_of_range_voltage_is_refused():
    rig = SimulatedRig(seed=1, clock=SimClock(None))
    with pytest.raises(ValueError, match="3.2 V"):
        rig.apply(5.0)


def test_every_parameter_is_documented_with_its_source():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "simulator.md").read_text()
    for name, field in SimParams.model_fields.items():
        assert field.description, f"{name} has no source"
        assert f"`{name}`" in doc, f"{name} missing from docs/simulator.md"


def test_parameters_load_from_a_file_and_unknown_keys_are_refused(tmp_path):
    from smasense.rig.sim import load_params

    (tmp_path / "p.toml").write_text("h_W_m2K = 60.0\nT_amb_C = 20.0\n")
    p = load_params(tmp_path / "p.toml")
    assert (p.h_W_m2K, p.T_amb_C, p.d_mm) == (60.0, 20.0, 0.508)
    (tmp_path / "bad.json").write_text('{"h_W_m2k": 60}')
    with pytest.raises(Exception, match="h_W_m2k"):
        load_params(tmp_path / "bad.json")


def test_injected_faults():
    from smasense.rig.base import DeviceNotConnectedError

    rig = SimulatedRig(seed=5, clock=SimClock(None))
    run_rig(rig, 1.5, 2)
    rig.set_faults(tc_dropout_prob=0.5)
    lost = [r.values["T"] is None for r in run_rig(rig, 1.5, 20)]
    # a lost conversion holds nothing: about half the 10 Hz conversions give no reading
    assert 0.3 < sum(lost) / len(lost) < 0.7
    rig.set_faults(tc_dropout_prob=0.0, camera_lost=True)
    assert all(r.values["theta"] is None for r in run_rig(rig, 1.5, 2)[-10:])
    rig.set_faults(camera_lost=False, current_stuck_A=0.5)
    stuck = run_rig(rig, 2.0, 3)
    assert {r.values["i"] for r in stuck[-20:]} == {0.5}
    rig.set_faults(current_stuck_A=None, psu_disconnected=True)
    with pytest.raises(DeviceNotConnectedError):
        rig.read()
    rig.set_faults(psu_disconnected=False)
    assert run_rig(rig, 2.0, 1)[-1].values["i"] != 0.5
    with pytest.raises(ValueError, match="unknown fault"):
        rig.set_faults(smoke=True)


def test_lead_resistance_is_counted_once():
    # the supply sees R_wire + R_lead; only the wire's share of the Joule heat warms the wire
    R_lead = 0.4
    rig = SimulatedRig(SimParams(R_lead_ohm=R_lead, H_J_kg=0.0), seed=2, clock=SimClock(None))
    rig.noise.enabled = False
    last = run_rig(rig, 1.5, 200)[-1]              # 20 thermal time constants: steady state, cold phase
    s, p = rig.coil(), rig.params
    i = 1.5 / (s.R_wire + R_lead)
    assert last.values["i"] == pytest.approx(i, abs=7e-3)          # readback accuracy 0.15 % + 5 mA, 1 mA steps
    assert last.values["V"] / last.values["i"] == pytest.approx(s.R_wire + R_lead, rel=0.015)
    assert s.T_w - 25.0 == pytest.approx(i**2 * s.R_wire / (p.h_W_m2K * p.wire_surface_m2), rel=1e-3)
    # the same wire without leads runs hotter at the same voltage (more current, all its heat)
    bare = SimulatedRig(SimParams(H_J_kg=0.0), seed=2, clock=SimClock(None))
    run_rig(bare, 1.5, 200)
    assert bare.coil().T_w > s.T_w + 10.0


def test_null_faults_switch_off_and_the_rig_keeps_reading():
    rig = SimulatedRig(seed=1, clock=SimClock(None))
    rig.set_faults(tc_open=True, camera_lost=True)
    assert run_rig(rig, 1.0, 1)[-1].values["T"] is None
    f = rig.set_faults(tc_open=None, camera_lost=None, psu_disconnected=None, tc_dropout_prob=None)
    coil = f["actuators"]["coil"]
    assert (coil["tc_open"], f["camera_lost"]["limb"], f["psu_disconnected"], coil["tc_dropout_prob"]) == \
        (False, False, False, 0.0)
    last = run_rig(rig, 1.0, 1)[-1]
    assert last.values["T"] is not None and last.values["theta"] is not None


def test_noise_switched_off_on_the_noise_source_reaches_the_sensors():
    rig = SimulatedRig(seed=4, clock=SimClock(None))
    rig.noise.enabled = False
    readings = run_rig(rig, 0.37, 30)[-200:]            # cold and settled: nothing physical changes
    assert len({r.values["V"] for r in readings}) == 1 and len({r.values["theta"] for r in readings}) == 1
    assert len({r.values["F_ext"] for r in readings}) == 1
    rig.set_scenario(noise=True)
    assert len({r.values["F_ext"] for r in run_rig(rig, 0.37, 5)}) > 10


def test_a_long_gap_between_reads_never_runs_past_the_noise_block():
    # one read after 10 simulated minutes: 60,000 physics steps, hundreds of thousands of draws
    rig = SimulatedRig(seed=5, clock=SimClock(None))
    rig.apply(1.2)
    rig.clock.sleep_until(600.0)
    r = rig.read()
    assert r.values["T"] is not None and 40.0 < r.values["T"] < 70.0 and r.values["V"] == pytest.approx(1.2, abs=0.05)
    assert max(rig.noise.state[:2]) <= rig.noise.BLOCK


def test_building_the_rig_compiles_what_the_loop_will_call():
    """The first tick must not compile (about 3 s without numba's cache: the watchdog fired at start-up):
    a new process's rig has every kernel of a read compiled when its constructor returns."""
    import subprocess
    import sys

    code = ("from smasense.rig.sim import SimulatedRig, physics, rig\n"
            "kernels = [rig.advance, physics._contact_angle, physics.wire_resistance_jit]\n"
            "assert not any(k.signatures for k in kernels), 'compiled before the rig was built'\n"
            "SimulatedRig(seed=1)\n"
            "missing = [k.py_func.__name__ for k in kernels if not k.signatures]\n"
            "assert not missing, missing\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]


def test_an_edit_to_any_kernel_source_starts_a_fresh_compiled_cache(tmp_path):
    """Numba's cache checks only the stamp of the compiled function's own file: after an edit to physics.py
    the cached advance of the rig (rig.py, which calls into physics) ran the old physics. The cache lives in a
    directory named by the content of every kernel source (smasense/jit.py): numba writes the loop's kernels
    there, an edit to any kernel source (physics.py's wire resistance here) names another directory, and an
    edit elsewhere, or the same source in another place, names the same one. (Checked in process on the
    warm cache: the two cold compiles of a subprocess that showed the edit in the reading took 50 s of the
    suite's two cores.)"""
    import shutil
    from pathlib import Path

    import numba

    import smasense
    from smasense import jit

    run_rig(SimulatedRig(seed=1, clock=SimClock(None)), 1.0, 2)    # compiled, or loaded from this source's cache
    d = jit.cache_dir()
    assert numba.config.CACHE_DIR == str(d)
    indexed = {p.name.split("-")[0] for p in d.rglob("*.nbi")}
    assert {"rig.advance", "physics.wire_resistance_jit", "kernel.coil_force", "sensors.sample_due"} <= indexed, indexed

    pkg = tmp_path / "smasense"
    shutil.copytree(Path(smasense.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    key = jit.cache_key(jit.kernel_sources(pkg))
    assert [p.name for p in jit.kernel_sources(pkg)] == [p.name for p in jit.kernel_sources()]
    assert key == d.name, "the key follows the sources' content, not their place"
    (pkg / "columns.py").write_text((pkg / "columns.py").read_text() + "\n# an edit outside the kernels\n")
    assert jit.cache_key(jit.kernel_sources(pkg)) == key
    physics = pkg / "rig" / "sim" / "physics.py"
    src = physics.read_text()
    edited = src.replace("    return xi * r_M + (1.0 - xi) * r_A\n", "    return 2.0 * (xi * r_M + (1.0 - xi) * r_A)\n")
    assert edited != src, "the line this test edits is in physics.py"
    physics.write_text(edited)
    assert jit.cache_key(jit.kernel_sources(pkg)) != key, "an edited kernel source is never run from the old cache"
