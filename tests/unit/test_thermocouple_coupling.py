"""A thermocouple come off its wire (control/coupling.py): the resistance says the wire has transformed while
the reading has hardly moved. The attack: tc_beta 0.05 and V_max held, the wire at 245 degC for 660 s with the
reading at 36 degC and nothing tripping."""

import pytest

from smasense.control.babbling import BabblingParams
from smasense.control.batch import calibrate_thermal, new_sim_rig, run_plan, simulate_babbling
from smasense.control.plans import HoldPlan as Hold
from smasense.control.supervisor import Supervisor
from smasense.rig.sim.document import load_params

DETACHED = "thermocouple off the wire"


@pytest.mark.parametrize("rig", ["sim", "sim:pair", "sim:two-limbs"])
def test_a_detached_thermocouple_floors_the_coil_before_the_wire_passes_150(rig):
    r = new_sim_rig(1, rig=rig, params=load_params(tc_beta=0.05))
    coil = r.layout.actuators[-1].name
    samples, reason = run_plan(r, Hold(coil, r.describe().V_max_V), rate_hz=20.0)
    assert DETACHED in reason, reason
    if rig != "sim":
        assert reason.startswith(f"fault: {coil}:"), "the fault names the coil"
    wire = max(s[r.layout.column("T_wire", coil)] for s in samples)
    assert wire < 150.0, f"the wire reached {wire:.1f} degC before the fault"
    assert samples[-1]["t"] < 60.0


def test_a_thermal_model_does_not_hide_it():
    """A model fitted while the junction was on the wire, and the junction since come off: the paper's law
    reads the cold thermocouple and limits nothing; the check, which trusts no model, floors the coil."""
    fit, _ = calibrate_thermal(new_sim_rig(5))
    r = new_sim_rig(1, params=load_params(tc_beta=0.05))
    samples, reason = run_plan(r, Hold("coil", r.describe().V_max_V), rate_hz=20.0,
                               supervisor=Supervisor(fit.model, 100.0, 0.8))
    assert DETACHED in reason, reason
    assert max(s["T_wire"] for s in samples) < 150.0


def test_a_normal_babbling_run_with_the_wire_transforming_raises_no_alarm():
    samples, info = simulate_babbling(BabblingParams(T_max=110.0, n_setpoints=6, hold_s=40.0, seed=3), seed=3)
    assert info["end_reason"] == "completed", info["end_reason"]
    # the check was asked: the resistance fell past its 12 % while the coil was heated
    R = [s["R"] for s in samples if s["R"] is not None and s["V"] is not None and s["V"] >= 0.8]
    assert min(R) <= 0.88 * max(R), (min(R), max(R))
