"""Every fault of docs/reliability.md on a rig with several actuators (``sim:two-limbs``): injected on one
coil (or one limb's camera, or the rig's supply), it floors every coil on the tick that sees it, ends the
run ``aborted`` with the reason named by its actuator, and keeps every sample recorded before it."""

from __future__ import annotations

import pytest

from smasense.live.session import Session
from smasense.rig.base import SimClock
from smasense.rig.sim.rig import built_in
from smasense.storage import Storage
from tests.conftest import RecordingBroadcaster
from tests.waiting import wait_for

ACTS = ("limb0_fwd", "limb0_rev", "limb1_fwd", "limb1_rev")
NOMINAL = {"limb0_fwd": 1.5, "limb1_rev": 1.2}
FLOOR_MAX_V = 0.2 * 2.0 * 1.03


@pytest.fixture
def session(tmp_path):
    storage = Storage(f"sqlite:///{tmp_path / 's.db'}")
    s = Session(
        built_in("sim:two-limbs", seed=5, clock=SimClock(20.0)), storage, RecordingBroadcaster(), watchdog_s=1.0
    )   # the default limit: at 0.3 s a busy machine's 0.35-s stall aborted a run that tests something else
    s.start()
    yield s
    s.close()
    storage.close()


def manual_run(session: Session, n_before: int = 40) -> int:
    wait_for(lambda: (session.last_sample or {}).get("theta.limb1") is not None, what="a first camera frame")
    run = session.start_run("manual", {})
    session.outputs.command_voltage(dict(NOMINAL))
    wait_for(
        lambda: session.runs.active is not None and session.runs.active.idx >= n_before, what="samples before the fault"
    )
    return run["id"]


@pytest.mark.parametrize(
    "changes, sees, reason",
    [
        (
            {"tc_open": True, "actuator": "limb1_fwd"},
            lambda s: s["T.limb1_fwd"] is None,
            "limb1_fwd: thermocouple silent",
        ),
        (
            {"tc_dropout_prob": 1.0, "actuator": "limb0_rev"},
            lambda s: s["T.limb0_rev"] is None,
            "limb0_rev: thermocouple silent",
        ),
        (
            {"tc_nan": True, "actuator": "limb0_fwd"},
            lambda s: s["T.limb0_fwd"] is None,
            "limb0_fwd: implausible thermocouple",
        ),
        ({"camera_lost": True, "limb": "limb1"}, lambda s: s["theta.limb1"] is None, "camera silent"),
        (
            {"current_stuck_A": 0.3, "actuator": "limb1_rev"},
            lambda s: s["i.limb1_rev"] == 0.3,
            "limb1_rev: resistance readback",
        ),
    ],
    ids=["thermocouple open", "thermocouple dropout", "thermocouple NaN", "camera lost", "current stuck"],
)
def test_a_fault_on_one_coil_floors_every_coil_on_the_tick_that_sees_it(session, changes, sees, reason):
    run_id = manual_run(session)
    n_before = session.runs.active.idx
    session.rig.set_faults(**changes)
    assert session.runs.wait_closed(run_id, 10)
    record, samples = session.storage.get_run(run_id), session.storage.samples(run_id)
    assert record["status"] == "aborted" and reason in record["end_reason"], record["end_reason"]
    assert len(samples) >= n_before
    first = next(k for k, s in enumerate(samples) if sees(s))
    assert first >= n_before - 1
    assert all(s["u.limb0_fwd"] == pytest.approx(1.5) for s in samples[5:first]), "nominal until the fault"
    for s in samples[first:]:
        assert all(s[f"u.{a}"] <= FLOOR_MAX_V for a in ACTS), "every coil at its floor from that tick"
    assert all(v <= FLOOR_MAX_V for v in session.rig.V), "and the rig's outputs with them"
    assert session.outputs.manual_V == dict.fromkeys(ACTS, 0.0)


def test_an_overrunning_tick_and_a_stalled_loop_floor_every_coil(session):
    run_id = manual_run(session)
    session.rig.set_faults(read_delay_s=0.5)
    assert session.runs.wait_closed(run_id, 10)
    assert "tick overran" in session.storage.get_run(run_id)["end_reason"]
    session.rig.set_faults(read_delay_s=0.0)
    run_id = manual_run(session)
    session.rig.set_faults(read_hang_s=3.0)                   # three times the watchdog's limit
    wait_for(lambda: session.watchdog.trips >= 1, what="the watchdog", timeout_s=10)
    assert all(v <= FLOOR_MAX_V for v in session.rig.V), "floored by the watchdog while the read hangs"
    session.rig.set_faults(read_hang_s=0.0)
    assert session.runs.wait_closed(run_id, 10)
    assert "watchdog" in session.storage.get_run(run_id)["end_reason"]


def test_a_disconnected_supply_loses_the_rig_and_floors_it_when_back(session):
    run_id = manual_run(session)
    session.rig.set_faults(psu_disconnected=True)
    wait_for(lambda: session.rig_lost, what="the rig declared lost")
    assert session.runs.wait_closed(run_id, 10)
    assert "power supply not responding" in session.storage.get_run(run_id)["end_reason"]
    session.rig.set_faults(psu_disconnected=False)
    wait_for(lambda: session.output_off, what="the rig back, its output off")
    wait_for(lambda: all(v == 0.0 for v in session.rig.V), what="every coil at 0 V until the operator acts")
