"""Contact anywhere on the limb (docs/physics.md 11): a load at arc length s has the moment F s about the
base, the point it touches follows the arc up to s, and at the tip nothing changed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smasense.beam import tip_displacement_scalar, tip_jacobian_scalar
from smasense.rig.base import SimClock
from smasense.rig.sim import physics
from smasense.rig.sim.params import SimParams
from smasense.rig.sim.rig import SimulatedRig

L = SimParams().L_mm


@pytest.mark.parametrize("frac", [0.25, 0.5, 0.75, 1.0])
def test_a_load_at_s_has_the_moment_F_s_about_the_base(frac):
    s, F = frac * L, 0.1
    for theta in (1e-4, math.radians(1.0)):
        assert F * physics.load_arm_mm(theta, s, L) == pytest.approx(F * s, rel=2e-3)


def test_at_the_tip_the_lever_and_the_displacement_are_the_tip_loads_exactly():
    for theta in np.linspace(0.01, 1.2, 25):
        assert physics.load_arm_mm(theta, L, L) == tip_jacobian_scalar(theta, L)
        assert physics.point_displacement_scalar(theta, L, L) == tip_displacement_scalar(theta, L)
        assert physics.point_displacement_scalar(theta, 0.5 * L, L) < physics.point_displacement_scalar(theta, L, L)


def test_a_plate_facing_mid_limb_is_reached_at_a_larger_angle():
    p = SimParams()
    tip, mid = physics.contact_angle_rad(10.0, p), physics.contact_angle_rad(10.0, p, 0.5 * L)
    assert mid > tip
    assert physics.point_displacement_scalar(mid, 0.5 * L, L) == pytest.approx(10.0, abs=1e-6)


def _pushed_drop(at_mm, force_N=0.02):
    rig = SimulatedRig(seed=2, clock=SimClock(None))
    rig.set_scenario(noise=False)
    rig.apply(2.1)
    rig.clock.sleep_until(120.0)
    rig.read()
    before = rig.limb().theta
    rig.push(force_N, 4.0, at_mm=at_mm)
    rig.clock.sleep_until(122.0)                     # the pulse's peak
    rig.read()
    return before - rig.limb().theta


def test_the_same_push_at_mid_limb_bends_the_limb_back_about_half_as_much():
    tip, mid = _pushed_drop(None), _pushed_drop(0.5 * L)
    assert tip > 0.0 and 0.4 < mid / tip < 0.6, (tip, mid)


def test_loads_beyond_the_limb_are_refused():
    rig = SimulatedRig(seed=2, clock=SimClock(None))
    with pytest.raises(ValueError):
        rig.push(0.1, 1.0, at_mm=2 * L)
    with pytest.raises(ValueError):
        rig.set_scenario(plate_at_mm=0.0)


def _pair_drop(at_mm, force_N=0.02):
    from smasense.rig.sim.rig import built_in

    rig = built_in("sim:pair", seed=2, clock=SimClock(None))
    rig.set_scenario(noise=False)
    rig.apply({"fwd": 2.1})
    rig.clock.sleep_until(120.0)
    rig.read()
    before = rig.limb("limb").theta
    rig.push(force_N, 4.0, at_mm=at_mm)
    rig.clock.sleep_until(122.0)
    rig.read()
    return before - rig.limb("limb").theta


def test_on_the_pair_the_same_push_at_mid_limb_bends_it_back_about_half_as_much():
    tip, mid = _pair_drop(None), _pair_drop(0.5 * L)
    assert tip > 0.0 and 0.4 < mid / tip < 0.6, (tip, mid)


def test_a_push_on_the_outer_limb_passes_the_moment_F_s_to_the_inner_one():
    from smasense.rig.sim import kernel
    from smasense.rig.sim.rig import built_in

    rig = built_in("sim:two-limbs", seed=2, clock=SimClock(None))
    rig.set_scenario(noise=False)
    s = 40.0
    rig.push(0.05, 4.0, limb="limb1", at_mm=s)
    rig.clock.sleep_until(2.0)                      # the pulse's peak, the limbs cold and straight
    rig.read()
    outer = rig.limb_names.index("limb1")
    F = rig.LS[outer, kernel.L_LOAD]
    assert F == pytest.approx(0.05, rel=0.05)
    assert rig.LS[outer, kernel.L_LOAD_M] == pytest.approx(F * s, rel=1e-9)
