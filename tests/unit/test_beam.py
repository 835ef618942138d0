import numpy as np
import pytest

from smasense.estimation.beam import PAPER_LIMB, LimbGeometry, elastic_force_N, f_sma_from_theta_deg, tip_jacobian_mm, tip_displacement_mm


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
    # SIMULATOR.md 9.1: plates at delta_L = 20/30/40/50 mm meet the tip near 11, 17, 23 and 30 deg,
    # and the beam force there is zeta d / L
    theta = np.deg2rad(np.array([11.0, 17.0, 23.0, 30.0]))
    np.testing.assert_allclose(tip_displacement_mm(theta), [20.0, 30.0, 40.0, 50.0], atol=1.5)
    np.testing.assert_allclose(elastic_force_N(theta), PAPER_LIMB.zeta_N * tip_displacement_mm(theta) / PAPER_LIMB.L_mm)
    assert tip_displacement_mm(0.3) == pytest.approx(float(tip_displacement_mm(np.array(0.3))))
