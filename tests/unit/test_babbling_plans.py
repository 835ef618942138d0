"""Babbling and calibration plans on every layout: one request, one signed command per limb mapped to its
coils, co-contraction, and the thermal calibration that steps each actuator in turn."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from smasense.control.babbling import BabblingParams, BabblingPlan
from smasense.control.batch import simulate_babbling
from smasense.control.plans import ThermalCalibrationParams, ThermalCalibrationPlan
from smasense.control.thermal import ThermalModel
from smasense.errors import ParamError
from smasense.layout import ONE_COIL, Actuator, Layout, Limb, pair, two_limbs

TM = ThermalModel(0.9984, 0.096, -0.02, 0.05)


def test_a_limbs_signed_command_heats_the_coil_on_the_side_of_its_sign():
    plan = BabblingPlan(
        BabblingParams(setpoints={"limb": [20.0]}, hold_s=10.0, kp=0.1, ki=0.0), 3.2, 0.05, pair()
    )
    up = plan.command(0.0, {"theta": 0.0})          # error +20 deg: c = +2 V
    assert up.u_nom == {"fwd": pytest.approx(2.0), "rev": 0.0} and up.setpoints == {"limb": 20.0}
    down = plan.command(0.05, {"theta": 45.0})      # error -25 deg: c = -2.5 V
    assert down.u_nom == {"fwd": 0.0, "rev": pytest.approx(2.5)}
    held = plan.command(0.10, {"theta": None})      # a lost frame holds the last command
    assert held.u_nom == down.u_nom


def test_co_contraction_keeps_both_coils_warm_with_the_bias():
    p = BabblingParams(setpoints={"limb": [10.0]}, hold_s=10.0, kp=0.1, ki=0.0, mode="co_contraction", bias_V=0.9)
    plan = BabblingPlan(p, 3.2, 0.05, pair())
    cmd = plan.command(0.0, {"theta": 5.0})          # c = +0.5 V
    assert cmd.u_nom == {"fwd": pytest.approx(1.4), "rev": pytest.approx(0.9)}
    long = BabblingParams(setpoints={"limb": [10.0]}, hold_s=90.0, mode="co_contraction", bias_V=1.6, T_max=110.0)
    samples, info = simulate_babbling(long, thermal_model=TM, rig="sim:pair", seed=3)
    assert info["end_reason"] == "completed" and len(samples) == 1801
    T_rev = np.array([s["T.rev"] for s in samples[-400:] if s["T.rev"] is not None])
    assert T_rev.min() > 55.0                        # the opposite coil is kept warm, not at ambient


def test_babbling_names_only_limbs_the_rig_has():
    with pytest.raises(ValueError, match="no limb 'arm'"):
        BabblingPlan(BabblingParams(limbs=["arm"]), 3.2, 0.05, two_limbs())
    with pytest.raises(ValidationError, match="within"):
        BabblingParams(setpoints={"limb0": [95.0]})
    plan = BabblingPlan(BabblingParams(limbs=["limb1"], n_setpoints=3, seed=4), 3.2, 0.05, two_limbs())
    cmd = plan.command(0.0, {"theta.limb0": 0.0, "theta.limb1": 0.0})
    assert cmd.u_nom["limb0_fwd"] == cmd.u_nom["limb0_rev"] == 0.0      # an unnamed limb stays at its floor
    assert set(cmd.setpoints) == {"limb1"}


def test_the_thermal_calibration_steps_each_actuator_in_turn():
    plan = ThermalCalibrationPlan(ThermalCalibrationParams(steps_V=[1.0, 2.0], hold_s=10.0), 3.2, two_limbs())
    assert plan.total_s == 80.0
    seen = [(t, plan.command(t, {}).u_nom) for t in (0.0, 15.0, 25.0, 75.0)]
    assert seen[0][1] == {"limb0_fwd": 1.0, "limb0_rev": 0.0, "limb1_fwd": 0.0, "limb1_rev": 0.0}
    assert seen[1][1]["limb0_fwd"] == 2.0 and seen[2][1]["limb0_rev"] == 1.0 and seen[3][1]["limb1_rev"] == 2.0
    hot = plan.command(30.0, {"T.limb0_rev": 120.0})      # above the cap: that step stays at the floor
    assert hot.u_nom["limb0_rev"] == 0.0 and plan.command(31.0, {"T.limb0_rev": 60.0}).u_nom["limb0_rev"] == 0.0
    assert plan.command(40.0, {}).u_nom["limb1_fwd"] == 1.0


def test_the_t_max_sweep_on_the_pair_reads_the_named_coils_columns(tmp_path):
    from smasense.errors import ParamError
    from smasense.estimation.analyses import operating_limit
    from smasense.storage import Storage

    st = Storage(f"sqlite:///{tmp_path / 'pair.db'}")
    ids = []
    for plate, T_max in ((20.0, 110.0), (30.0, 125.0)):
        p = BabblingParams(T_max=T_max, setpoint_range=(10.0, 40.0), n_setpoints=8, hold_s=30.0, seed=int(plate))
        samples, info = simulate_babbling(p, thermal_model=TM, rig="sim:pair", seed=int(plate + T_max),
                                          plate=("limb", plate, 1))
        ids.append(st.import_run("babbling", {}, samples, columns=info["columns"],
                                 rig={"kind": "sim", "layout": info["layout"]})["id"])
    with pytest.raises(ParamError, match="name the one"):
        operating_limit(st, ids, T_max_from=80, T_max_to=120, step=20)
    sweep = operating_limit(st, ids, T_max_from=80, T_max_to=120, step=20, actuator="fwd")
    assert sweep["columns"] == {"T": "T.fwd", "R": "R.fwd", "theta": "theta", "F_ext": "F_ext"}
    assert [row["T_max"] for row in sweep["sweep"]] == [80.0, 100.0, 120.0]
    assert all(row["mae_T_theta_N"] > 0 and row["mae_R_theta_N"] > 0 for row in sweep["sweep"][1:])
    assert sweep["sweep"][0]["n_samples"] < sweep["sweep"][-1]["n_samples"]      # fwd's T passes 80 degC
    rev = operating_limit(st, ids, T_max_from=80, T_max_to=120, step=20, actuator="rev")
    # the cold coil's thermocouple never reaches 80 degC: every level keeps every sample of it
    assert rev["columns"]["T"] == "T.rev" and len({row["n_samples"] for row in rev["sweep"]}) == 1
    st.close()


def test_each_limbs_f_sma_uses_that_limbs_stiffness():
    from smasense.beam import PAPER_LIMB, f_sma_from_theta_deg
    from smasense.control.tick import ControlTick
    from smasense.control.trip import HardTrip
    from smasense.rig.base import Reading, SimClock
    from smasense.rig.sim.rig import built_in

    rig = built_in("sim:two-limbs", seed=1, clock=SimClock(None))
    step = ControlTick(rig.describe(), HardTrip())
    values = {f"{b}.{a}": v for a in ("limb0_fwd", "limb0_rev", "limb1_fwd", "limb1_rev")
              for b, v in (("V", 1.0), ("i", 0.55), ("T", 40.0))} | {"theta.limb0": 20.0, "theta.limb1": 20.0}
    sample = step.tick(Reading(0.0, values), t_run_s=None).sample
    zeta = rig.describe().details["zeta_N"]["limb0"]
    assert zeta > PAPER_LIMB.zeta_N * 1.1                             # 94 mm limbs: stiffer than the paper's 105 mm
    assert sample["F_sma.limb0"] == pytest.approx(f_sma_from_theta_deg(20.0, zeta))


def test_one_babbling_plan_bounds_each_limbs_pi_by_what_its_coils_can_give():
    """One coil is the layout of one: its PI cannot ask for a negative voltage, so it does not wind up below
    0 V, and it keeps its integral (the effort that holds the bend) into the next setpoint; a limb with a
    coil on each side restarts it, as its signed command would otherwise have to unwind it first."""
    def run(plan):
        over = plan.command(0.0, {"theta": 40.0, "theta.limb": 40.0})        # past the setpoint
        inside = plan.command(0.05, {"theta": 15.0})                         # error +5 deg
        at_new = plan.command(1.0, {"theta": 30.0})                          # the next setpoint, met exactly
        return over.u_nom, inside.u_nom, at_new.u_nom

    one = BabblingPlan(BabblingParams(setpoints=[20.0, 30.0], hold_s=1.0, kp=0.1, ki=0.5), 3.2, 0.05)
    over, inside, at_new = run(one)
    assert over == {"coil": 0.0} and one._pi["limb"].integral == pytest.approx(0.125), \
        "below 0 V nothing integrates: only the in-range tick's integral is kept"
    assert inside["coil"] == pytest.approx(0.5 + 0.125)
    assert at_new["coil"] == pytest.approx(0.125), "one coil carries its integral into the next setpoint"
    two = BabblingPlan(BabblingParams(setpoints={"limb": [20.0, 30.0]}, hold_s=1.0, kp=0.1, ki=0.5), 3.2, 0.05,
                       pair())
    over, _, at_new = run(two)
    assert over["rev"] == pytest.approx(2.5), "a pair's limb drives its opposite coil past the setpoint"
    assert at_new == {"fwd": 0.0, "rev": 0.0}, "a pair restarts its integral on a new setpoint"
    with pytest.raises(ValueError, match="per limb"):
        BabblingPlan(BabblingParams(setpoints=[20.0]), 3.2, 0.05, two_limbs())


def test_a_planned_runs_state_has_its_progress_from_the_moment_it_is_accepted():
    """``GET /api/rig`` right after ``POST /api/runs`` (before the loop's first tick of the run) already says
    where the plan stands: at 0 s, at its first setpoint of every limb."""
    from smasense.live.runs import ActiveRun
    from smasense.live.status import run_state

    plan = BabblingPlan(BabblingParams(setpoints={"limb0": [15.0], "limb1": [-15.0]}, hold_s=60.0), 3.2, 0.05,
                        two_limbs())
    accepted = run_state(ActiveRun(id=1, kind="babbling", params={}, plan=plan))
    assert accepted is not None and accepted["n_samples"] == 0
    assert accepted["progress"]["elapsed_s"] == 0.0
    assert accepted["progress"]["setpoints"] == {"limb0": 15.0, "limb1": -15.0}


def test_one_babbling_request_reads_the_layout_for_the_way_each_limb_bends():
    """One request for every layout: a list of setpoints is the one limb's; each limb takes the angles its
    coils can hold it at (one coil: 0..80 deg, a coil on each side: signed), and with no setpoints it draws
    from the range its coils give (the paper's 10..40 deg on one coil, -30..30 on a pair)."""
    signed = BabblingParams(setpoints=[-20.0, 15.0], hold_s=10.0)
    assert BabblingPlan(signed, 3.2, 0.05, pair()).setpoints == {"limb": [-20.0, 15.0]}
    with pytest.raises(ParamError) as refused:
        BabblingPlan(BabblingParams(setpoints=[-20.0, 15.0], hold_s=10.0), 3.2, 0.05, ONE_COIL)
    assert refused.value.field == "params.setpoints" and "positive angles only" in refused.value.message
    with pytest.raises(ParamError) as refused:
        BabblingPlan(BabblingParams(setpoint_range=(-30.0, 30.0)), 3.2, 0.05, ONE_COIL)
    assert refused.value.field == "params.setpoint_range"
    one = BabblingPlan(BabblingParams(n_setpoints=50, seed=3), 3.2, 0.05).setpoints["limb"]
    both = BabblingPlan(BabblingParams(n_setpoints=50, seed=3), 3.2, 0.05, pair()).setpoints["limb"]
    assert 10.0 <= min(one) and max(one) <= 40.0
    assert min(both) < 0.0 < max(both) and -30.0 <= min(both) and max(both) <= 30.0
    # a limb whose coils are on side -1 only bends the other way, and draws the mirrored range
    back = Layout((Actuator("back", "limb", -1),), (Limb("limb", ("back",)),))
    drawn = BabblingPlan(BabblingParams(n_setpoints=20), 3.2, 0.05, back).setpoints["limb"]
    assert -40.0 <= min(drawn) and max(drawn) <= -10.0
    # one stored model id is the one actuator's; with several, a model per actuator
    with pytest.raises(ParamError) as refused:
        BabblingPlan(BabblingParams(thermal_model_id=1), 3.2, 0.05, pair())
    assert refused.value.field == "params.thermal_model_id"
    with pytest.raises(ParamError) as refused:
        BabblingPlan(BabblingParams(limbs=["arm"]), 3.2, 0.05, two_limbs())
    assert refused.value.field == "params.limbs"
