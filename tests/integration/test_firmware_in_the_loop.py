"""The board's firmware in the loop (docs/firmware.md): the very source, built for the host, between the
control tick and the simulated limb. The paper's first steps run through it (a thermal calibration, a
supervised babbling run) and its faults reach the run as faults with their cause."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from smasense.columns import sample_columns
from smasense.control.babbling import BabblingParams, BabblingPlan
from smasense.control.batch import fit_thermal_samples, run_plan
from smasense.control.plans import HoldPlan, ThermalCalibrationParams, ThermalCalibrationPlan
from smasense.control.supervisor import Supervisor
from smasense.emulate.board import FirmwareInLoopRig, HostBoard, build
from smasense.estimation.live_estimator import live_estimator
from smasense.estimation.registry import Registry
from smasense.rig.base import SimClock
from smasense.rig.sim import SimulatedRig
from smasense.storage import Storage
from tests.conftest import require


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    require(shutil.which("g++") is not None, "the host's C++ compiler (g++)")
    return build(tmp_path_factory.mktemp("firmware"))


def board_rig(lib, seed: int = 3) -> FirmwareInLoopRig:
    return FirmwareInLoopRig(SimulatedRig(seed=seed, clock=SimClock(None)), HostBoard(lib), clock=SimClock(None))


def test_the_papers_workflow_through_the_firmware(lib, tmp_path):
    """A thermal calibration, a supervised babbling run, a plate's contact data, a contact-force model, and a
    push seen live: every sample measured by the board."""
    rig = board_rig(lib)
    assert rig.describe().details["board"]["role"] == "driver"
    cal, reason = run_plan(rig, ThermalCalibrationPlan(ThermalCalibrationParams(steps_V=[1.2, 2.3, 0.7, 2.0],
                                                                                hold_s=40.0), rig.describe().V_max_V),
                           rate_hz=20.0)
    assert reason == "completed", reason
    fit = fit_thermal_samples(cal, 20.0)
    assert 0.9 < fit.model.a1 < 1.0 and fit.model.a2 > 0 and fit.rmse_C < 1.0, fit
    cols = sample_columns(cal, ("u", "V", "R", "T"))
    live = np.isfinite(cols["R"])
    assert live.mean() > 0.95 and np.all((cols["R"][live] > 1.5) & (cols["R"][live] < 2.1)), "R from the on-phase"
    held = cols["u"] > 1.0
    assert np.median(np.abs(cols["V"][held] - cols["u"][held])) < 0.02, "the duty gives the power the volts asked"

    T_max = 100.0
    plan = BabblingPlan(BabblingParams(T_max=T_max, n_setpoints=3, hold_s=25.0, seed=2), rig.describe().V_max_V,
                        0.05, rig.layout)
    samples, reason = run_plan(rig, plan, rate_hz=20.0, supervisor=Supervisor(fit.model, T_max, 0.8))
    assert reason == "completed", reason
    b = sample_columns(samples, ("T", "theta", "R"))
    assert np.nanmax(b["T"]) <= T_max + 3.0, "the supervisor held the thermocouple the board reads"
    assert np.nanmax(b["theta"]) - np.nanmin(b["theta"]) > 10, "the limb babbled"
    assert rig.driver.lost == 0 and rig.driver.garbled == 0 and rig.driver.board_garbled == 0

    # the contact data through the board: babbling against a plate 20 mm from the tip (the board's load cell
    # is the plate), a contact-force model fitted on it and the free run, and a finger push seen live
    rig.physics.set_scenario(plate_mm=20.0)
    plate = BabblingPlan(BabblingParams(T_max=120.0, n_setpoints=3, hold_s=25.0, seed=4, setpoint_range=[15, 45]),
                         rig.describe().V_max_V, 0.05, rig.layout)
    pressed, reason = run_plan(rig, plate, rate_hz=20.0, supervisor=Supervisor(fit.model, 120.0, 0.8))
    assert reason == "completed", reason
    assert max(s["F_ext"] or 0 for s in pressed) > 0.05, "the board's load cell read the plate"
    rig.physics.set_scenario(plate_mm=None)
    st = Storage(f"sqlite:///{tmp_path / 'board.db'}")
    try:
        ids = [st.import_run("babbling", {}, rows, columns=rig.layout.columns())["id"] for rows in (samples, pressed)]
        reg = Registry(st)
        m = reg.fit(kind="contact_force", run_ids=ids, inputs=["T", "R", "theta"], degree=2, folds=3, shuffle=False,
                    T_max=None, regimes="auto")
        reg.calibrate_threshold(m["id"], objective="f1", contact_floor_N=0.05, high_force_N=None, run_ids=None)
        st.activate_model(m["id"])
        est = live_estimator(st, rig.layout)
    finally:
        st.close()

    class PushAt(HoldPlan):
        def command(self, t_s, sample):
            if abs(t_s - 20.0) < 1e-6:
                rig.physics.push(0.4, 3.0)
            return super().command(t_s, sample)

    live, reason = run_plan(rig, PushAt("coil", 2.2, duration_s=26.0, start_s=0.5), rate_hz=20.0, estimator=est)
    assert reason == "completed", reason
    during = [s for s in live if 20.0 <= s["t"] <= 23.0]
    before = [s for s in live if 15.0 <= s["t"] < 20.0 and s["F_hat"] is not None]
    assert max(s["contact"] or 0 for s in during) >= 1, "the live indicator saw the push through the board"
    assert max(s["F_hat"] or 0 for s in during) > max(s["F_hat"] for s in before) + 0.03
    rig.close()


def test_an_opened_thermocouple_trips_its_channel_and_the_run_aborts_with_the_cause(lib):
    rig = board_rig(lib)

    class OpenAt(HoldPlan):
        def command(self, t_s, sample):
            if t_s >= 5.0:
                rig.junction_status[0] = 0x10
            return super().command(t_s, sample)

    samples, reason = run_plan(rig, OpenAt("coil", 2.0, duration_s=30.0, start_s=1.0), rate_hz=20.0)
    assert reason == "fault: board: channel 0 (coil) tripped: thermocouple open", reason
    assert 5.0 < samples[-1]["t"] < 5.5, "within a thermocouple read (100 ms) and a tick"
    on = rig.host.on_time_s(0)
    rig.host.run(1.0)
    assert rig.host.on_time_s(0) == on, "the tripped channel stays off with the host gone"


def test_the_host_gone_leaves_every_channel_at_its_floor_within_the_timeout_and_a_period(lib):
    rig = board_rig(lib)
    run_plan(rig, HoldPlan("coil", 3.0, duration_s=5.0, start_s=0.5), rate_hz=20.0)
    assert rig.host.gate(0) or rig.host.on_time_s(0) > 0
    rig.host.run(0.25 + rig.PERIOD_S)                     # the server killed: nothing more is sent
    on = rig.host.on_time_s(0)
    rig.host.run(0.4)
    assert (rig.host.on_time_s(0) - on) / 0.4 == pytest.approx(0.6e-3 / rig.PERIOD_S, abs=0.003)


def test_a_board_reset_mid_run_aborts_it_and_keeps_what_was_recorded(lib):
    rig = board_rig(lib)

    class ResetAt(HoldPlan):
        def command(self, t_s, sample):
            if abs(t_s - 4.0) < 1e-6:
                rig.host.run(0.3, hung=True)              # the loop hangs: the watchdog resets the chip
            return super().command(t_s, sample)

    samples, reason = run_plan(rig, ResetAt("coil", 2.0, duration_s=30.0, start_s=1.0), rate_hz=20.0)
    assert reason == "fault: board: it restarted (watchdog or power): every output off, disarmed", reason
    assert len(samples) >= 80 and samples[-1]["t"] < 4.5 and all(s["T"] is not None for s in samples[20:])
    assert not rig.host.gate(0)


def test_a_duty_above_the_cap_is_refused_with_an_error_line_that_faults_the_run(lib):
    rig = board_rig(lib)
    rig.driver.command("ARM", 500, pump=rig._pump)        # lowered while armed: allowed

    class Over(HoldPlan):
        def command(self, t_s, sample):
            if abs(t_s - 2.0) < 1e-6:
                rig.driver.send("DUTY", 0, 900)           # what a wrong host would send
            return super().command(t_s, sample)

    samples, reason = run_plan(rig, Over("coil", 1.0, duration_s=10.0, start_s=0.5), rate_hz=20.0)
    assert reason == "fault: board: refused DUTY above_cap", reason
