"""Fail-safe loop: every injected fault puts the output at its safe level on the tick that sees it,
ends the run ``aborted`` with the reason, and keeps every sample recorded before it.

"The tick that sees it" is the first tick whose reading carries the fault (a thermocouple
conversion comes every 0.1 s, so an open circuit shows on the next conversion, not the instant it
is injected). The loop runs on a simulated clock 20x real time; every wait is on an event or a
count, bounded.
"""

from __future__ import annotations

import math

import pytest

from smasense.live.broadcast import Broadcaster
from smasense.live.session import Session
from smasense.rig.base import SimClock
from smasense.rig.sim import SimulatedRig
from smasense.storage import Storage
from tests.conftest import RecordingBroadcaster
from tests.waiting import wait_for

NOMINAL_V = 1.5
FLOOR_MAX_V = 0.2 * 2.0 * 1.03        # the current floor at the hottest resistance the wire reaches


@pytest.fixture
def storage(tmp_path):
    s = Storage(f"sqlite:///{tmp_path / 's.db'}")
    yield s
    s.close()


@pytest.fixture
def make_session(storage):
    sessions = []

    def make(**kw) -> Session:
        s = Session(SimulatedRig(seed=5, clock=SimClock(20.0)), storage, RecordingBroadcaster(), **kw)
        s.start()
        sessions.append(s)
        return s

    yield make
    for s in sessions:
        s.close()


def manual_run(session: Session, n_before: int = 40) -> int:
    # the camera's first frame comes 45 ms after start; a run started on the loop's first tick would
    # begin blind, and the tick "that sees" an injected camera loss would be its first
    wait_for(lambda: (session.last_sample or {}).get("theta") is not None, what="a first camera frame")
    run = session.start_run("manual", {})
    session.outputs.command_voltage(NOMINAL_V)
    wait_for(
        lambda: session.runs.active is not None and session.runs.active.idx >= n_before, what="samples before the fault"
    )
    return run["id"]


def closed_run(session: Session, run_id: int):
    assert session.runs.wait_closed(run_id, 10), "the run closes"
    record = session.storage.get_run(run_id)
    samples = session.storage.samples(run_id)
    assert record["n_samples"] == len(samples)
    return record, samples


def assert_safe_from_first(samples, sees, n_before: int):
    """Before the first sample that sees the fault: the nominal command; from it on: the floor."""
    first = next(k for k, s in enumerate(samples) if sees(s))
    assert first >= n_before - 1, "the fault showed only after it was injected"
    assert all(s["u"] == pytest.approx(NOMINAL_V) for s in samples[5:first]), "nominal until the fault"
    assert all(s["u"] <= FLOOR_MAX_V for s in samples[first:]), "the floor from the tick that saw the fault"
    return first


@pytest.mark.parametrize(
    "fault,changes,sees,reason",
    [
        ("thermocouple open", {"tc_open": True}, lambda s: s["T"] is None, "thermocouple silent"),
        (
            "thermocouple dropout (every conversion)",
            {"tc_dropout_prob": 1.0},
            lambda s: s["T"] is None,
            "thermocouple silent",
        ),
        ("thermocouple NaN", {"tc_nan": True}, lambda s: s["T"] is None, "implausible thermocouple reading nan"),
        ("camera lost", {"camera_lost": True}, lambda s: s["theta"] is None, "camera silent"),
        ("current readback stuck high", {"current_stuck_A": 0.3}, lambda s: s["i"] == 0.3, "resistance readback"),
    ],
)
def test_a_sensor_fault_floors_the_output_on_the_tick_that_sees_it(make_session, fault, changes, sees, reason):
    session = make_session()
    run_id = manual_run(session)
    n_before = session.runs.active.idx
    session.rig.set_faults(**changes)
    record, samples = closed_run(session, run_id)
    assert record["status"] == "aborted" and reason in record["end_reason"], record["end_reason"]
    assert len(samples) >= n_before, "every sample recorded before the fault is kept"
    assert_safe_from_first(samples, sees, n_before)
    assert session.rig.applied_V["coil"] <= FLOOR_MAX_V
    assert session.state()["manual_V"] == {"coil": 0.0}, "nothing typed before the fault comes back"


def test_intermittent_dropouts_floor_each_blind_tick_and_the_run_goes_on(make_session):
    session = make_session()
    run_id = manual_run(session)
    session.rig.set_faults(tc_dropout_prob=0.5)
    start = session.runs.active.idx
    wait_for(lambda: session.runs.active.idx >= start + 200, what="200 ticks with dropouts")
    session.rig.set_faults(tc_dropout_prob=0.0)
    record = session.runs.stop(run_id)
    assert record["status"] == "stopped"
    samples = session.storage.samples(run_id)[start:start + 200]
    blind = [s for s in samples if s["T"] is None]
    seen = [s for s in samples if s["T"] is not None]
    assert len(blind) > 20 and len(seen) > 20
    assert all(s["u"] <= FLOOR_MAX_V for s in blind), "no reading, no heat"
    assert all(s["u"] == pytest.approx(NOMINAL_V) for s in seen)
    assert session.control.blind_ticks >= len(blind)


def test_current_stuck_while_the_voltage_moves_is_a_fault(make_session):
    session = make_session()
    run_id = manual_run(session)
    stuck = session.last_sample["i"]
    session.rig.set_faults(current_stuck_A=stuck)
    wait_for(lambda: session.runs.active is None or session.runs.active.idx > 50, what="a few stuck ticks")
    session.outputs.command_voltage(2.2)
    record, samples = closed_run(session, run_id)
    assert record["status"] == "aborted" and "current readback stuck" in record["end_reason"]
    k = next(k for k, s in enumerate(samples) if s["u_nom"] == 2.2 and s["V"] is not None and s["V"] > 1.8)
    assert samples[k]["u"] <= FLOOR_MAX_V, "the tick whose readback moved without its current is floored"


def test_supply_disconnect_declares_the_rig_lost_and_reconnects_with_the_output_off(make_session):
    session = make_session()
    run_id = manual_run(session)
    session.rig.set_faults(psu_disconnected=True)
    record, samples = closed_run(session, run_id)
    assert record["status"] == "aborted" and "power supply not responding" in record["end_reason"]
    assert session.rig_lost
    out = session.emergency_stop()                    # bounded by its own timeout, whatever the rig does
    assert out["rig_lost"], "the stop is acknowledged: the rig is declared lost"
    session.rig.set_faults(psu_disconnected=False)
    wait_for(lambda: not session.rig_lost, what="reconnection")
    ticks = session.ticks
    wait_for(lambda: session.ticks > ticks + 5, what="ticks after reconnection")
    assert session.output_off and session.rig.applied_V["coil"] == 0.0 and session.last_sample["u"] == 0.0
    session.outputs.command_voltage(1.0)                      # the operator acts: output back under control
    wait_for(lambda: session.last_sample["u_nom"] == 1.0, what="the operator's command")
    assert not session.output_off and session.rig.applied_V["coil"] == pytest.approx(1.0)


def test_a_tick_that_overruns_floors_the_output_and_aborts(make_session):
    session = make_session()
    run_id = manual_run(session)
    session.rig.set_faults(read_delay_s=0.5)          # each read now holds the output 0.5 s (rig time)
    wait_for(lambda: session.runs.active is None, what="the run to end")
    session.rig.set_faults(read_delay_s=0.0)
    record, samples = closed_run(session, run_id)
    assert record["status"] == "aborted" and "tick overran" in record["end_reason"]
    late = next(k for k in range(1, len(samples)) if samples[k]["t"] - samples[k - 1]["t"] > 0.25)
    assert samples[late]["u"] <= FLOOR_MAX_V
    assert all(s["u"] == pytest.approx(NOMINAL_V) for s in samples[5:late])


def test_an_exception_anywhere_in_the_tick_makes_it_safe(make_session):
    session = make_session()
    run_id = manual_run(session)
    real_publish = session.broadcaster.publish

    def broken(*a, **kw):                       # raises after the tick has commanded the nominal voltage
        raise RuntimeError("viewer bookkeeping exploded")

    session.broadcaster.publish = broken
    record, samples = closed_run(session, run_id)
    session.broadcaster.publish = real_publish
    assert record["status"] == "aborted" and "control tick failed: RuntimeError" in record["end_reason"]
    assert session.loop_errors >= 1 and session.rig.applied_V["coil"] <= FLOOR_MAX_V


def test_a_driver_raising_something_unexpected_is_made_safe(make_session):
    session = make_session()
    run_id = manual_run(session)
    real_read = session.rig.read
    session.rig.read = lambda: (_ for _ in ()).throw(ValueError("could not parse '+9.9E+37' from the meter"))
    record, _ = closed_run(session, run_id)
    session.rig.read = real_read
    assert record["status"] == "aborted" and "ValueError" in record["end_reason"]
    assert session.rig.applied_V["coil"] <= FLOOR_MAX_V


def test_the_watchdog_floors_the_output_while_the_loop_is_stuck(make_session):
    session = make_session(watchdog_s=0.3)
    run_id = manual_run(session)
    assert session.rig.applied_V["coil"] == pytest.approx(NOMINAL_V)
    session.rig.set_faults(read_hang_s=2.0)           # the next read blocks for 2 s of wall time
    # the watchdog counts its trip, then floors the output: wait for the floor itself (a loaded machine once
    # read the count between the two)
    wait_for(lambda: session.watchdog.trips >= 1 and session.rig.applied_V["coil"] <= FLOOR_MAX_V, timeout_s=10,
             what="the watchdog to floor the output")
    # the loop is still inside the hung read: the watchdog, not the loop, set the floor
    assert session.rig.applied_V["coil"] <= FLOOR_MAX_V
    assert session.fault.startswith("watchdog")
    assert session.interlock.state.value == "faulted"
    # the stream is not silent while the loop is stuck: the watchdog's fault went to the viewers
    assert any(name == "fault" and fields["reason"].startswith("watchdog") for name, fields in session.broadcaster.seen)
    session.rig.set_faults(read_hang_s=0.0)
    record, _ = closed_run(session, run_id)
    assert record["status"] == "aborted" and "watchdog" in record["end_reason"]


def test_emergency_stop_is_acknowledged_after_the_floor_is_commanded(make_session):
    session = make_session()
    run_id = manual_run(session)
    out = session.emergency_stop()
    assert out["safe"] and out["aborted_run_id"] == run_id
    assert session.rig.applied_V["coil"] <= FLOOR_MAX_V, "acknowledged only once the floor was commanded"
    record, _ = closed_run(session, run_id)
    assert record["status"] == "aborted"


def test_a_stop_and_a_completing_plan_do_not_race(make_session):
    """Whoever asks first decides the run's end; a later request changes nothing."""
    from smasense.lifecycle import EndRequest, RunStatus

    end = EndRequest()
    assert end.request(RunStatus.COMPLETED, "plan finished")
    assert not end.request(RunStatus.STOPPED, "stopped by user")
    assert end.value == (RunStatus.COMPLETED, "plan finished")
    session = make_session()
    run_id = manual_run(session, n_before=5)
    session.runs.active.end.request(RunStatus.COMPLETED, "plan finished")
    record = session.runs.stop(run_id)
    assert record["status"] == "completed"
    assert not math.isnan(record["n_samples"])


def test_closing_the_session_stops_the_run_writes_every_sample_and_switches_off(storage):
    session = Session(SimulatedRig(seed=5, clock=SimClock(20.0)), storage, Broadcaster())
    session.start()
    run_id = manual_run(session)
    rig = session.rig
    session.close("server shut down (SIGTERM)")
    record = storage.get_run(run_id)
    assert record["status"] == "stopped" and record["end_reason"] == "server shut down (SIGTERM)"
    assert record["n_samples"] == len(storage.samples(run_id)) >= 40
    assert rig.applied_V == {"coil": 0.0}, "output off"
