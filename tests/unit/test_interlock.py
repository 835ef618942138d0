"""The interlock's states and transitions, and the session's lock never held over a database write."""

from __future__ import annotations

import threading

import pytest

from smasense.errors import RunConflict
from smasense.lifecycle import IllegalTransition
from smasense.live.broadcast import Broadcaster
from smasense.live.interlock import Interlock, OutputState
from smasense.live.session import Session
from smasense.rig.base import SimClock
from smasense.rig.sim import SimulatedRig
from smasense.storage import Storage
from tests.conftest import RecordingBroadcaster
from tests.waiting import wait_for


def test_the_output_moves_only_by_the_table():
    assert OutputState.LIVE.check("faulted") is OutputState.FAULTED
    assert OutputState.LIVE.check("off") is OutputState.OFF       # a hard trip turns the output off
    with pytest.raises(IllegalTransition):
        OutputState.OFF.check("off")
    with pytest.raises(IllegalTransition):
        OutputState.LOST.check("live")         # a lost rig comes back off, never live


def test_a_fault_a_loss_and_a_return_walk_the_states_with_events():
    events = RecordingBroadcaster()
    lock = Interlock(events)
    lock.report("thermocouple silent for over 1.0 s")
    assert (lock.state, lock.fault, lock.faults_seen) == (OutputState.FAULTED, "thermocouple silent for over 1.0 s", 1)
    lock.report("thermocouple silent for over 1.0 s")      # the same fault on the next tick: one episode
    assert lock.faults_seen == 1
    lock.report(None)
    assert lock.state is OutputState.LIVE
    assert lock.lose(RuntimeError("no answer")) and not lock.lose(RuntimeError("no answer"))
    lock.report("rig: no answer")
    assert lock.state is OutputState.LOST, "a fault does not bring a lost rig back"
    assert lock.reconnected() and lock.state is OutputState.OFF and lock.output_off
    assert not lock.reconnected(), "only a lost rig reconnects"
    lock.report("camera silent for over 1.0 s")
    assert lock.state is OutputState.OFF, "off stays off: 0 V is below the floor"
    lock.operator_acts()
    assert lock.state is OutputState.FAULTED, "the operator's command meets the fault still reported"
    lock.report(None)
    assert lock.state is OutputState.LIVE
    names = [n for n, _ in events.seen]
    assert names == ["fault", "fault_cleared", "fault", "rig_reconnected", "fault", "fault_cleared"]


def test_the_emergency_stop_is_a_handshake():
    lock = Interlock(RecordingBroadcaster())
    assert not lock.wait_stop(0.0)
    lock.request_stop()
    assert lock.stop_requested and not lock.wait_stop(0.0)
    lock.acknowledge_stop()
    assert not lock.stop_requested and lock.wait_stop(0.0)


class SlowStorage(Storage):
    """``create_run`` waits for the test to let it finish."""

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self.writing = threading.Event()
        self.release = threading.Event()

    def create_run(self, *args, **kw):
        self.writing.set()
        assert self.release.wait(10), "the test never released the write"
        return super().create_run(*args, **kw)


def test_starting_a_run_holds_no_lock_while_its_record_is_written(tmp_path):
    storage = SlowStorage(f"sqlite:///{tmp_path / 's.db'}")
    session = Session(SimulatedRig(seed=1, clock=SimClock(20.0)), storage, Broadcaster())
    session.start()
    try:
        started: dict = {}
        t = threading.Thread(target=lambda: started.update(session.start_run("manual", {})))
        t.start()
        assert storage.writing.wait(10)
        # the loop's lock is free while the record is written: the loop can end runs meanwhile
        assert session.runs.lock.acquire(timeout=2), "start_run held the loop's lock over the database write"
        session.runs.lock.release()
        ticks = session.ticks
        wait_for(lambda: session.ticks >= ticks + 5, "the loop ticks during the write")
        with pytest.raises(RunConflict, match="being started"):
            session.start_run("manual", {})
        storage.release.set()
        t.join(10)
        assert session.runs.active is not None and session.runs.active.id == started["id"]
        session.runs.stop(started["id"])
    finally:
        storage.release.set()
        session.close()
        storage.close()
