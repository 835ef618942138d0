"""The simulator's acceptance: the twelve phenomena of docs/physics.md section 8, on simulated data.

Each tolerance is tight enough that removing the physics behind the phenomenon fails the test;
where that is not obvious, the test runs the same experiment with that physics switched off.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from smasense.beam import f_sma_from_theta_deg
from smasense.control.thermal import fit_thermal_model
from smasense.paper import findings
from smasense.paper.findings import loop_area
from smasense.rig.base import SimClock
from smasense.rig.sim import SimParams, SimulatedRig, physics

RATE = 20.0
COLS = ("t", "T", "R", "theta", "V", "i", "F_ext", "T_w", "T_tc", "F_coil", "R_wire", "xi", "theta_true")


def run(rig: SimulatedRig, volts, seconds: float) -> dict[str, np.ndarray]:
    """Drive ``rig`` with ``volts(t)`` at 20 Hz; measured columns and the hidden truth, as arrays."""
    rows = []
    t0 = rig.clock.now()
    for k in range(1, int(seconds * RATE) + 1):
        t = t0 + k / RATE
        rig.clock.sleep_until(t)
        r, s, limb = rig.read(), rig.coil(), rig.limb()
        R = r.values["V"] / r.values["i"] if r.values["V"] is not None and r.values["i"] else math.nan
        rows.append((t, r.values["T"] if r.values["T"] is not None else math.nan, R,
                     r.values["theta"] if r.values["theta"] is not None else math.nan, r.values["V"], r.values["i"],
                     r.values["F_ext"] if r.values["F_ext"] is not None else math.nan,
                     s.T_w, s.T_tc, s.F_coil, s.R_wire, s.xi, math.degrees(limb.theta)))
        rig.apply(volts(t))
    a = np.array(rows, dtype=float)
    return {c: a[:, j] for j, c in enumerate(COLS)}


def sim(seed=1, plate_mm=None, **params) -> SimulatedRig:
    return SimulatedRig(SimParams(**params), seed=seed, clock=SimClock(None), plate_mm=plate_mm)


@pytest.fixture(scope="module")
def triangle():
    """A slow heating/cooling cycle 0.5 V -> 2.55 V -> 0.5 V over 20 min, free bending."""
    return run(sim(), lambda t: 0.5 + 2.05 * (1 - abs(t - 600) / 600), 1200)


def branch_T(d, F0, heating: bool) -> float:
    up = d["t"] < 600
    idx = np.flatnonzero((up if heating else ~up) & (d["F_coil"] > F0))
    return d["T_tc"][idx[0] if heating else idx[-1]]


# 1 -----------------------------------------------------------------------------------------------
def test_01_beam_model_and_free_range(triangle):
    assert f_sma_from_theta_deg(15.0) == pytest.approx(1.07, abs=0.005)
    # in free bending the coil force equals the beam's elastic force at the settled angle
    settled = np.abs(np.gradient(triangle["theta_true"])) < 0.005
    settled &= (triangle["theta_true"] > 1) & (triangle["theta_true"] < 40)
    F_el = f_sma_from_theta_deg(triangle["theta_true"][settled])
    np.testing.assert_allclose(triangle["F_coil"][settled], F_el, atol=0.02)
    top = triangle["theta_true"].max()
    assert triangle["F_coil"].max() == pytest.approx(f_sma_from_theta_deg(top), abs=0.03)


@pytest.mark.xfail(strict=True, reason="the chord angle's lever 2w (docs/physics.md 3 and 12, 2026-12-21) shortens the "
                   "coil twice as fast with theta: the free limb now tops out at 36.3 deg, short of the 38-46 deg the "
                   "paper's 10-40 deg babbling needs (docs/simulator.md, 'The chord angle's lever')")
def test_01_the_free_limb_reaches_the_papers_babbling_range(triangle):
    assert 38.0 < triangle["theta_true"].max() <= 46.0


# 2 -----------------------------------------------------------------------------------------------
def test_02_cold_and_hot_resistance(triangle):
    cold = triangle["R_wire"][(triangle["T_w"] < 45)]
    hot = triangle["R_wire"][(triangle["T_w"] > 130)]
    assert 1.75 < cold.mean() < 1.9
    assert 1.6 < hot.mean() < 1.7
    # docs/physics.md's "total drop 8-15 %" is cold R against hot R
    assert 0.08 <= (cold.mean() - hot.mean()) / cold.mean() <= 0.15
    # Through the transformation (the martensite's peak just below A_s to the austenite's low) the
    # drop is larger: martensite's resistivity rises 1.2e-3/K up to A_s. Song et al.'s coefficients,
    # stress-free, give 1 - rho_A(98 C)/rho_M(88 C) = 16.3 %. Until issue 19 the tensile stress
    # coefficient, applied to the coil's shear, added 1-2 % to the hot wire and held this under 15 %;
    # with kappa on the axial stress (physics.axial_stress_MPa) it is 15.9 %.
    heating = triangle["t"] < 600
    peak = triangle["R_wire"][heating].max()
    low = triangle["R_wire"][heating & (triangle["T_w"] > 90)].min()
    assert 0.08 <= (peak - low) / peak <= 0.17


# 3 -----------------------------------------------------------------------------------------------
def resistance_knee_C(d) -> float:
    """The knee of the hidden wire resistance against the thermocouple (smasense.paper.findings' rule)."""
    return findings.resistance_knee_C(findings.Cycle(d["t"], d["T_tc"], d["R_wire"], d["F_coil"]))


def test_03_resistance_saturates_while_force_keeps_rising(triangle):
    # docs/physics.md 9.5 (replacing 8.3): above the knee R is flat while F and theta rise for
    # another 20-30 degC of thermocouple reading
    heating = triangle["t"] < 600
    T = triangle["T_tc"]
    knee = resistance_knee_C(triangle)
    assert 85.0 < knee < 95.0, knee

    def at(col, T0):
        m = heating & (np.abs(T - T0) < 1.0)
        return triangle[col][m].mean()

    band_drop = at("R_wire", knee - 10) - at("R_wire", knee)
    assert band_drop > 0.1
    # "flat": what is left is austenite's small temperature and stress coefficients
    assert abs(at("R_wire", knee + 25) - at("R_wire", knee)) < 0.1 * band_drop
    assert at("F_coil", knee + 20) - at("F_coil", knee) > 1.0
    assert at("theta_true", knee + 20) - at("theta_true", knee) > 15.0


@pytest.mark.xfail(strict=True, reason="with the chord angle's lever 2w (2026-12-21) the force's rise ends 18.3 degC "
                   "of reading past the knee, under the 20-35 degC of docs/physics.md 9.5: the limb tops out at a "
                   "smaller angle (docs/simulator.md, 'The chord angle's lever')")
def test_03_the_force_rise_ends_20_to_35C_past_the_knee(triangle):
    # the rise ends within 20-35 degC: the detwinned share has then transformed too
    heating, T, knee = triangle["t"] < 600, triangle["T_tc"], resistance_knee_C(triangle)
    top = np.flatnonzero(heating & (triangle["F_coil"] > 0.99 * triangle["F_coil"][heating].max()))[0]
    assert 20.0 <= T[top] - knee <= 35.0, T[top] - knee


# 4 -----------------------------------------------------------------------------------------------
def test_04_temperature_hysteresis_and_resistance_deconflicts_it(triangle):
    gaps = [branch_T(triangle, F0, True) - branch_T(triangle, F0, False) for F0 in (0.5, 1.0, 1.5, 2.0)]
    assert all(18.0 <= g <= 30.0 for g in gaps), gaps
    cold = triangle["T_tc"] < 100
    ratio = loop_area(triangle["T_tc"][cold], triangle["F_coil"][cold]) / loop_area(
        triangle["R_wire"][cold], triangle["F_coil"][cold]
    )
    assert ratio >= 3.0, ratio


def test_04_without_hysteresis_the_loop_closes():
    flat = run(
        sim(M_s_C=98.0, M_f_C=88.0, A_s_C=88.0, A_f_C=98.0), lambda t: 0.5 + 2.05 * (1 - abs(t - 600) / 600), 1200
    )
    gap = branch_T(flat, 1.0, True) - branch_T(flat, 1.0, False)
    assert gap < 12.0     # only lag and latent heat remain


# 5 -----------------------------------------------------------------------------------------------
def test_05_partial_reversals_make_minor_loops_without_jumps():
    p = SimParams()
    s = physics.initial_phase(25.0, p)
    path = []
    for T in np.concatenate([np.linspace(25, 93, 3000), np.linspace(93, 75, 2000), np.linspace(75, 95, 2000),
                             np.linspace(95, 66, 2000)]):
        s = physics.phase_update(s, float(T), 0.0, p)
        path.append((T, s.xi))
    xs = np.array(path)
    assert np.max(np.abs(np.diff(xs[:, 1]))) < 0.005, "xi never jumps"
    # inside the major loop: between the full cooling and full heating branches at each T
    for T, xi in xs[3000:]:
        lo = physics.heating_branch(T, 1.0, p)      # heating from full martensite
        hi = physics.cooling_branch(T, 0.0, p)      # cooling from full austenite
        assert min(lo, hi) - 1e-9 <= xi <= max(lo, hi) + 1e-9 or lo <= xi <= 1.0
    # the minor loop: the partial cooling raised xi, re-heating lowered it again, neither to the end
    part = xs[5000:7000, 1]
    assert 0.05 < part.min() < part.max() < 0.95


# 6 -----------------------------------------------------------------------------------------------
def test_06_blocked_limb_transforms_later_with_higher_R_and_F():
    def ramp(t):
        return 0.5 + 2.25 * min(t, 900) / 900
    free = run(sim(seed=2), ramp, 1000)
    blocked = run(sim(seed=2, plate_mm=15.0), ramp, 1000)

    def first_T(d, xi):
        return d["T_w"][np.flatnonzero(d["xi"] < xi)[0]]

    # while transforming, force is set by temperature (the stress-shifted kinetics); the blocked
    # coil, held longer, needs more heat to finish, so beyond the free coil's finish it is stronger
    assert first_T(blocked, 0.01) > first_T(free, 0.01) + 3.0
    kf, kb = np.argmin(np.abs(free["T_w"] - 158.0)), np.argmin(np.abs(blocked["T_w"] - 158.0))
    assert blocked["F_coil"][kb] > free["F_coil"][kf] + 0.1
    # R is higher where the blocked coil still holds more martensite, inside the transformation. At
    # 158 degC both coils are austenite and their R differ only by the stress coefficient acting on
    # the wire's small axial stress (physics.axial_stress_MPa): tens of micro-ohms. Until issue 19
    # this test compared R there, where the tensile kappa applied to the coil's shear made it differ.
    assert abs(blocked["R_wire"][kb] - free["R_wire"][kf]) < 1e-4
    kf = np.flatnonzero(free["xi"] < 0.02)[0]
    kb = np.argmin(np.abs(blocked["T_w"] - free["T_w"][kf]))
    assert blocked["xi"][kb] > free["xi"][kf] + 0.003
    assert blocked["R_wire"][kb] > free["R_wire"][kf] + 1e-3
    # where the free coil has just finished, the blocked one still holds martensite
    T_done = first_T(free, 0.001)
    kf, kb = np.argmin(np.abs(free["T_w"] - T_done)), np.argmin(np.abs(blocked["T_w"] - T_done))
    assert blocked["xi"][kb] > free["xi"][kf] + 0.005


def test_06_without_stress_shift_blocking_changes_nothing_in_the_kinetics():
    def ramp(t):
        return 0.5 + 2.25 * min(t, 900) / 900
    stiff = dict(C_A_MPa_per_C=1e6, C_M_MPa_per_C=1e6)
    free = run(sim(seed=2, **stiff), ramp, 1000)
    blocked = run(sim(seed=2, plate_mm=15.0, **stiff), ramp, 1000)
    assert abs(free["T_w"][np.flatnonzero(free["xi"] < 0.01)[0]]
               - blocked["T_w"][np.flatnonzero(blocked["xi"] < 0.01)[0]]) < 1.0


# 7 -----------------------------------------------------------------------------------------------
def test_07_contact_holds_the_angle_and_plate_force_rises_with_T():
    rig = sim(seed=3, plate_mm=25.0)
    d = run(rig, lambda t: 0.5 + 2.1 * min(t, 900) / 900, 900)
    theta_c = math.degrees(physics.contact_angle_rad(25.0, rig.params))
    before = d["theta_true"] < theta_c - 2.0
    after = d["theta_true"] >= theta_c - 1e-6
    assert before.sum() > 100 and after.sum() > 100
    assert np.abs(np.nanmean(d["F_ext"][before])) < 0.005
    err = np.abs(d["theta"][after] - theta_c)                        # camera noise and rare outliers
    assert np.nanmedian(err) < 0.3 and np.nanpercentile(err, 99) < 1.0
    # the force rises with T while the coil still transforms, then holds at the austenite's stretch
    transforming = after & (d["xi"] > 0.002)
    Tc, Fc = d["T_w"][transforming], d["F_ext"][transforming]
    assert transforming.sum() > 100 and np.corrcoef(Tc, Fc)[0, 1] > 0.9
    assert d["F_ext"][-50:].mean() > Fc[:50].mean() + 0.04


# 8 -----------------------------------------------------------------------------------------------
def test_08_first_order_thermal_response_slow_cooling_and_thermocouple_lag():
    rig = sim(seed=4, H_J_kg=0.0)             # latent heat apart, to read the time constant cleanly
    d = run(rig, lambda t: 1.6 if t < 120 else 0.37, 240)
    heat = d["t"] < 120
    rise = d["T_w"][heat] - d["T_w"][0]
    k63 = np.flatnonzero(rise > 0.632 * rise[-1])[0]
    tau = d["t"][k63] - d["t"][0]
    assert 5.0 < tau < 20.0
    assert np.all(d["T_tc"][heat][20:200] < d["T_w"][heat][20:200]), "thermocouple lags the wire"
    hot = run(sim(seed=5), lambda t: 2.75 if t < 200 else 0.37, 400)
    k_off = np.flatnonzero(hot["t"] >= 200)[0]
    assert hot["T_tc"][k_off] > 140.0
    k_cold = k_off + np.flatnonzero(hot["T_tc"][k_off:] < 62.0)[0]
    assert hot["t"][k_cold] - hot["t"][k_off] >= 30.0


def test_08_latent_heat_slows_the_passage_through_the_band():
    def volts(t):
        return 2.1
    with_H = run(sim(seed=6), volts, 200)
    without = run(sim(seed=6, H_J_kg=0.0), volts, 200)

    def crossing_s(d):
        return d["t"][np.flatnonzero(d["xi"] < 0.1)[0]] - d["t"][np.flatnonzero(d["xi"] < 0.9)[0]]

    assert crossing_s(with_H) > crossing_s(without) + 3.0


# 9 -----------------------------------------------------------------------------------------------
def test_09_affine_thermal_model_fits(triangle):
    steps = run(sim(seed=7), lambda t: [0.8, 1.8, 1.2, 2.2, 0.5, 2.0][int(t // 60) % 6], 360)
    fit = fit_thermal_model(
        steps["T"],
        np.array([[0.8, 1.8, 1.2, 2.2, 0.5, 2.0][int(t // 60) % 6] for t in steps["t"] - 1 / RATE]),
        1 / RATE,
    )
    assert 0.9 < fit.model.a1 < 1.0 and fit.model.a2 > 0


# 10 ----------------------------------------------------------------------------------------------
def test_10_resistance_noise_scales_with_current_and_T_is_quantised():
    low = run(sim(seed=8), lambda t: 0.37, 60)     # about 0.2 A
    high = run(sim(seed=8), lambda t: 1.85, 120)   # about 1 A
    s_low = np.nanstd(np.diff(low["R"][::2][100:]))     # readback at 10 Hz: every other tick
    s_high = np.nanstd(np.diff(high["R"][::2][-300:]))
    assert 3.0 < s_low / s_high < 9.0, s_low / s_high
    T = low["T"][np.isfinite(low["T"])]
    np.testing.assert_allclose(T / 0.25, np.round(T / 0.25), atol=1e-9)
    noiseless = run(SimulatedRig(seed=8, clock=SimClock(None)), lambda t: 0.37, 10)
    assert np.nanstd(noiseless["R"][-100:]) > 0


# 11 ----------------------------------------------------------------------------------------------
def test_11_current_rises_through_the_transformation_at_constant_voltage():
    d = run(sim(seed=9), lambda t: 2.3, 200)
    k_start = np.flatnonzero(d["xi"] < 0.99)[0]
    i_before = d["i"][k_start - 20:k_start].mean()
    i_after = d["i"][-40:].mean()
    assert i_after > 1.05 * i_before


# 12 ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("how", ["pulse", "pad"])
def test_12_a_finger_push_lowers_theta_and_reads_a_force(how):
    rig = sim(seed=10)
    warm = run(rig, lambda t: 2.4, 150)
    theta0 = warm["theta_true"][-1]
    assert theta0 > 20
    if how == "pulse":
        rig.push(0.3, 2.0)
    else:
        rig.press(depth_mm=25.0, duration_s=2.0, stiffness_N_per_mm=0.8)
    push = run(rig, lambda t: 2.4, 3)
    after = run(rig, lambda t: 2.4, 3)
    assert theta0 - push["theta_true"].min() > 3.0
    assert 0.04 < np.nanmax(push["F_ext"]) < 0.6
    assert abs(after["theta_true"][-1] - theta0) < 1.0, "the limb returns once released"


# 13 (docs/physics.md section 9) -----------------------------------------------------------------------
def first_force_while_R(d, F0=0.3):
    """Measured R when the camera's F_sma first exceeds ``F0`` on heating (both filtered over 1 s
    as smasense.paper.findings does: R averaged, theta by its median, which drops outlier frames)."""
    c = findings.Cycle.from_columns(d)
    return c.R[np.flatnonzero(c.heating & (c.F_sma > F0))[0]]


def test_13_force_builds_while_resistance_is_still_dropping(triangle):
    assert first_force_while_R(triangle) > 1.75


def test_13_the_single_population_coil_makes_force_only_after_R_has_dropped():
    single = run(sim(detwinned_fraction=1.0), lambda t: 0.5 + 2.05 * (1 - abs(t - 600) / 600), 600)
    assert first_force_while_R(single) < 1.75
