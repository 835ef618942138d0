"""The simulator with several coils: docs/physics.md section 10's phenomena 18-22, each beside the control
that removes the physics behind it; and one coil as the layout of one, on the same step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smasense.rig.base import SimClock
from smasense.rig.sim import kernel
from smasense.rig.sim.rig import SimulatedRig, built_in


def pair_rig(q: kernel.CouplingParams | None = None, *, noise: bool = False, seed: int = 1) -> SimulatedRig:
    rig = built_in("sim:pair", coupling=q, seed=seed, clock=SimClock(None))
    rig.noise.enabled = noise
    return rig


def hold(rig: SimulatedRig, volts: dict[str, float], seconds: float, every_s: float = 0.5) -> list[dict]:
    """Apply ``volts`` for ``seconds``; the hidden state every ``every_s``."""
    rig.apply(volts)
    t0, out = rig.clock.now(), []
    for k in range(1, int(round(seconds / every_s)) + 1):
        rig.clock.sleep_until(t0 + k * every_s)
        rig.read()
        out.append({"theta": math.degrees(rig.limb("limb").theta), "fwd": rig.coil("fwd"), "rev": rig.coil("rev")})
    return out


def test_18_each_coil_bends_its_own_way_and_the_two_are_mirror_images():
    fwd = hold(pair_rig(), {"fwd": 2.2}, 40)
    rev = hold(pair_rig(), {"rev": 2.2}, 40)
    f = np.array([s["theta"] for s in fwd])
    r = np.array([s["theta"] for s in rev])
    assert f.max() > 8.0 and r.min() < -8.0
    assert np.max(np.abs(f + r)) < 1e-9                      # equal parameters: exact mirrors without noise
    noisy_f = hold(pair_rig(noise=True, seed=4), {"fwd": 2.2}, 40)
    noisy_r = hold(pair_rig(noise=True, seed=5), {"rev": 2.2}, 40)
    gap = np.abs(np.array([s["theta"] for s in noisy_f]) + np.array([s["theta"] for s in noisy_r]))
    assert np.median(gap) < 1.0                              # with noise, within the instruments' scatter


@pytest.mark.parametrize("detwinning", [True, False])
def test_19_the_cold_coil_detwins_and_pulls_harder_at_its_own_temperature(detwinning):
    rig = pair_rig(kernel.CouplingParams(detwinning=detwinning))
    before = rig.coil("rev")
    states = hold(rig, {"fwd": 2.4}, 30)
    after = states[-1]["rev"]
    assert states[-1]["theta"] > 15.0
    assert after.T_w - before.T_w < 1.0                       # the cold coil stays cold (below A_s by 60 C)
    assert after.F_coil > before.F_coil + 0.02               # it is stretched: its force grows
    if detwinning:
        assert after.detwinned > before.detwinned + 0.002    # and part of its twinned martensite detwins
    else:
        assert after.detwinned == pytest.approx(before.detwinned, abs=1e-12)


def test_19_the_extra_detwinned_strain_is_recovered_by_the_next_heating():
    """What the next heating of a stretched coil recovers is its extra detwinned strain: the detwinned
    population's weight is back at the installed share once the coil has been austenite. (At equal
    geometry a fully recovered coil then pulls as hard as one never stretched: docs/physics.md 10.2's
    "pulls harder" is not what this constitutive law gives; docs/simulator.md says so.)"""
    rig = pair_rig()
    installed = rig.coil("rev").detwinned_weight
    hold(rig, {"fwd": 2.4}, 30)
    hold(rig, {"fwd": 0.0}, 120)
    assert rig.coil("rev").detwinned_weight > installed + 0.002
    hot = hold(rig, {"rev": 2.6}, 40)
    assert min(s["rev"].xi for s in hot) < 0.02
    assert min(s["rev"].detwinned_weight for s in hot) == pytest.approx(installed, abs=1e-9)


@pytest.mark.parametrize("detwinning", [True, False])
def test_20_a_residual_bend_remains_until_the_opposite_coil_is_heated(detwinning):
    rig = pair_rig(kernel.CouplingParams(detwinning=detwinning))
    hold(rig, {"fwd": 2.2}, 40)
    late = hold(rig, {"fwd": 0.0}, 120)
    at_60, at_120 = late[119]["theta"], late[-1]["theta"]
    if not detwinning:
        assert abs(at_120) < 0.02
        return
    assert 0.5 < abs(at_120) < 4.0                           # the group's recordings: 1-4 deg after 2 min
    assert abs(at_120 - at_60) < 0.05                        # held, not still relaxing
    hold(rig, {"rev": 2.2}, 40)
    after_rev = hold(rig, {"rev": 0.0}, 120)[-1]["theta"]
    assert abs(after_rev) < 0.3 * abs(at_120)                # gone once the opposite coil has been heated


def test_21_heating_both_coils_stiffens_the_limb():
    def give(volts: float) -> float:
        rig = pair_rig()
        rest = hold(rig, {"fwd": volts, "rev": volts}, 120)[-1]
        rig.push(0.02, 4.0, "limb")
        pushed = hold(rig, {"fwd": volts, "rev": volts}, 2.0, every_s=0.1)[-1]
        return rest["theta"] - pushed["theta"]
    cold, warm = give(0.0), give(2.0)
    assert cold > 2.0                                        # a 20 mN push moves the soft limb degrees
    assert warm < 0.95 * cold                                # about 8 % less (7.0 against 6.5 deg)


@pytest.mark.parametrize("g", [kernel.CouplingParams().cross_conductance_W_K, 0.0])
def test_22_the_opposite_thermocouple_rises_by_at_most_one_percent(g):
    rig = pair_rig(kernel.CouplingParams(cross_conductance_W_K=g))
    end = hold(rig, {"fwd": 1.6}, 300, every_s=5)[-1]
    hot_rise, cold_rise = end["fwd"].T_tc - 25.0, end["rev"].T_tc - 25.0
    assert hot_rise > 40.0
    if g == 0.0:
        assert abs(cold_rise) < 1e-9
    else:
        assert 0.002 * hot_rise < cold_rise <= 0.01 * hot_rise


def test_one_coil_is_the_layout_of_one_a_push_on_its_straight_limb_bends_it_past_zero():
    """One coil runs the step of every layout: its angle is signed, so a push on the straight cold limb
    bends it backwards and stretches the coil, which resists and whose R sees the stress. (The one-coil
    step this replaced clamped theta at 0: the push moved none of theta, F or R.)"""
    rig = SimulatedRig(seed=3, clock=SimClock(None))
    rig.noise.enabled = False
    rig.clock.sleep_until(5.0)
    rig.read()
    theta0, coil0 = rig.limb().theta, rig.coil()
    assert abs(theta0) < 1e-6 and coil0.F_coil < 1e-6                       # at rest: straight, slack
    rig.push(0.02, 4.0)                                                      # 20 mN at the tip, peak at 2 s
    rig.clock.sleep_until(7.0)
    rig.read()
    pushed = rig.coil()
    assert rig.limb().theta < theta0 - math.radians(1.0)
    assert pushed.F_coil > 0.005 and pushed.R_wire != coil0.R_wire
    assert set(rig.read().values) == {"V", "i", "T", "T_wire", "theta", "F_ext", "bend"}   # a layout of one: bare names


def test_two_limbs_in_series_the_base_limb_carries_the_tip_limbs_load():
    rig = built_in("sim:two-limbs", seed=1, clock=SimClock(None))
    rig.noise.enabled = False
    rig.clock.sleep_until(5)
    rig.read()
    base0, tip0 = rig.limb("limb0").theta, rig.limb("limb1").theta
    rig.push(0.01, 4.0, "limb1")
    rig.clock.sleep_until(7)
    cols = rig.read().values
    assert rig.limb("limb1").theta < tip0 - 0.02              # the pushed limb bends back
    assert rig.limb("limb0").theta < base0 - 0.02             # and the limb that carries it too
    assert set(cols) >= {"T.limb0_fwd", "T.limb1_rev", "theta.limb0", "theta.limb1", "F_ext.limb1"}


def test_each_coil_has_its_own_instruments_and_faults():
    rig = built_in("sim:two-limbs", seed=2, clock=SimClock(None))
    rig.set_faults(actuator="limb1_rev", tc_open=True)
    rig.apply({"limb0_fwd": 2.0})
    rig.clock.sleep_until(3)
    cols = rig.read().values
    assert cols["T.limb1_rev"] is None and cols["T.limb0_rev"] is not None
    assert cols["i.limb0_fwd"] > 0.5 and cols["i.limb1_fwd"] < 0.01
    with pytest.raises(ValueError, match="no actuator"):
        rig.apply({"fwd": 1.0})


def test_faults_are_checked_whole_before_anything_changes():
    """Issue 31: set_faults(actuator="fwd", tc_open=True, psu_disconnected=True, read_delay_s=10) raised
    and left both faults set, though its docstring said "checked whole before anything changes"."""
    from smasense.rig.base import SimClock
    from smasense.rig.sim import SimulatedRig
    from smasense.rig.sim.rig import built_in

    rig = built_in("sim:pair", seed=1, clock=SimClock(None))
    before = rig.faults()
    for bad in ({"actuator": "fwd", "tc_open": True, "psu_disconnected": True, "read_delay_s": 10},
                {"actuator": "fwd", "tc_open": True, "tc_dropout_prob": 2.0},
                {"psu_disconnected": True, "camera_lost": True, "limb": "arm"}):
        with pytest.raises(ValueError):
            rig.set_faults(**bad)
        assert rig.faults() == before, bad
    one = SimulatedRig(seed=1, clock=SimClock(None))
    with pytest.raises(ValueError, match="unknown fault"):
        one.set_faults(tc_open=True, no_such_fault=1)
    assert one.faults()["actuators"]["coil"]["tc_open"] is False


def test_a_contact_beyond_the_limb_names_its_field():
    """Typed errors: the rig names the field (the route no longer matches the message's text)."""
    from smasense.errors import ParamError
    from smasense.rig.base import SimClock
    from smasense.rig.sim import SimulatedRig
    from smasense.rig.sim.rig import built_in

    for rig, where in ((SimulatedRig(seed=1, clock=SimClock(None)), {}),
                       (built_in("sim:pair", seed=1, clock=SimClock(None)), {"limb": "limb"})):
        with pytest.raises(ParamError) as err:
            rig.push(0.1, 1.0, at_mm=500.0, **where)
        assert err.value.field == "at_mm"
        with pytest.raises(ParamError) as err:
            rig.set_scenario(plate_mm=20.0, plate_at_mm=500.0, **where)
        assert err.value.field == "plate_at_mm"


def test_the_only_limb_need_not_be_named_and_every_simulated_rig_takes_the_same_scenario_calls():
    """One SimControls for every simulated rig: the pair's plate placed without naming its only limb is that
    limb's (it was stored under no name); the one-coil rig takes its limb's name and refuses another's."""
    from smasense.errors import ParamError
    from smasense.rig.base import SimClock
    from smasense.rig.sim import SimulatedRig
    from smasense.rig.sim.rig import built_in

    pair = built_in("sim:pair", seed=0, clock=SimClock(None))
    pair.set_scenario(plate_mm=30.0)
    assert pair.scenario()["plates"] == {"limb": {"plate_mm": 30.0, "side": 1}}
    one = SimulatedRig(seed=0, clock=SimClock(None))
    assert one.set_scenario(plate_mm=25.0, limb="limb")["plates"] == {"limb": {"plate_mm": 25.0, "side": 1}}
    one.push(0.1, 1.0, limb="limb")
    with pytest.raises(ParamError) as bad:
        one.set_scenario(plate_mm=25.0, limb="limb1")
    assert bad.value.field == "limb"
    with pytest.raises(ParamError) as bad:
        one.press(2.0, 1.0, side=0)
    assert bad.value.field == "side"
    with pytest.raises(ValueError, match="no actuator 'fwd'"):
        one.set_faults(actuator="fwd", tc_open=True)
    assert one.set_faults(actuator="coil", tc_open=True)["actuators"]["coil"]["tc_open"] is True
