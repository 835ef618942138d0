import numpy as np
import pytest

from smasense.beam import (
    PAPER_LIMB,
    LimbGeometry,
    elastic_force_N,
    f_sma_from_theta_deg,
    tip_displacement_mm,
    tip_jacobian_mm,
)


def test_zeta_of_the_papers_limb():
    assert PAPER_LIMB.zeta_N == pytest.approx(4.1767, abs=5e-5)


def test_f_sma_at_15_degrees():
    assert f_sma_from_theta_deg(15.0) == pytest.approx(1.07, abs=0.005)


def test_zeta_scales_with_geometry():
    stiffer = LimbGeometry(E_MPa=2 * 1.79)
    assert stiffer.zeta_N == pytest.approx(2 * PAPER_LIMB.zeta_N)


def test_free_range_0_to_40_deg_spans_0_to_2_5_N():
    forces = f_sma_from_theta_deg(np.array([0.0, 10.0, 20.0, 30.0, 40.0]))
    assert forces[0] == 0.0
    assert np.all(np.diff(forces) > 0)
    assert forces[-1] == pytest.approx(2.47, abs=0.03)


def test_jacobian_is_the_derivative_of_the_tip_displacement():
    theta = np.linspace(0.05, 1.0, 20)
    h = 1e-6
    numeric = (tip_displacement_mm(theta + h) - tip_displacement_mm(theta - h)) / (2 * h)
    np.testing.assert_allclose(tip_jacobian_mm(theta), numeric, rtol=1e-6)


def test_elastic_force_is_zero_at_zero():
    assert elastic_force_N(0.0) == 0.0


def test_tip_displacement_is_the_papers_delta_L():
    # docs/physics.md 9.1: plates at delta_L = 20/30/40/50 mm meet the tip near 11, 17, 23 and 30 deg
    theta = np.deg2rad(np.array([11.0, 17.0, 23.0, 30.0]))
    np.testing.assert_allclose(tip_displacement_mm(theta), [20.0, 30.0, 40.0, 50.0], atol=1.5)


def test_the_beam_force_at_the_plates_is_the_papers_numbers():
    # by hand, with the paper's zeta = 4.1767 N: zeta sin^2(theta)/theta at 17 and 30 deg
    # (0.2967 rad: sin^2 = 0.085470; 0.5236 rad: sin^2 = 0.25)
    np.testing.assert_allclose(elastic_force_N(np.array([0.29671, 0.52360])),
                               [4.1767 * 0.085470 / 0.29671, 4.1767 * 0.25 / 0.52360], rtol=2e-4)


def test_small_angles_are_a_linear_spring_of_stiffness_zeta():
    # sin^2(t)/t = t - t^3/3 + ...: below 1 degree the force is zeta * theta within 0.01 %
    theta = np.deg2rad(np.array([0.05, 0.2, 0.9]))
    np.testing.assert_allclose(elastic_force_N(theta), PAPER_LIMB.zeta_N * theta, rtol=1e-4)
    np.testing.assert_allclose(tip_displacement_mm(theta), PAPER_LIMB.L_mm * theta, rtol=1e-4)


def test_the_tip_is_farthest_where_tan_theta_is_two_theta():
    # d/dtheta sin^2/theta = 0  <=>  tan(theta) = 2 theta, root 1.16556 rad (solved independently here)
    from scipy.optimize import brentq

    root = brentq(lambda t: np.tan(t) - 2 * t, 1.0, 1.3)
    assert root == pytest.approx(1.16556, abs=1e-5)
    assert abs(tip_jacobian_mm(root)) < 1e-6 * PAPER_LIMB.L_mm
    assert tip_jacobian_mm(root - 0.05) > 0 > tip_jacobian_mm(root + 0.05)


def test_the_compiled_scalar_path_agrees_with_the_array_path():
    # two implementations: the physics step's compiled scalars and numpy's arrays
    for t in (0.0, 1e-8, 0.3, 1.1, 2.0):
        assert tip_displacement_mm(t) == pytest.approx(float(tip_displacement_mm(np.array(t))), rel=1e-12, abs=1e-15)
        assert tip_jacobian_mm(t) == pytest.approx(float(tip_jacobian_mm(np.array(t))), rel=1e-12, abs=1e-15)
