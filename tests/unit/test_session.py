"""The session in process: the loop survives what requests and models throw at it."""

import pytest

from smasense.errors import CommandRejected, RunConflict
from smasense.live.broadcast import Broadcaster
from smasense.live.session import Session
from smasense.rig.base import SimClock
from smasense.rig.sim import SimulatedRig
from smasense.storage import Storage
from tests.waiting import wait_for


@pytest.fixture
def session(tmp_path):
    storage = Storage(f"sqlite:///{tmp_path / 's.db'}")
    s = Session(SimulatedRig(seed=1, clock=SimClock(20.0)), storage, Broadcaster())
    s.start()
    yield s
    s.close()
    storage.close()


def wait_ticks(s, n):
    start = s.ticks
    wait_for(lambda: s.ticks >= start + n, f"{n} ticks")


def test_a_failing_estimator_counts_errors_and_never_stops_the_loop(session):
    class Broken:
        def apply(self, sample):
            raise RuntimeError("model exploded")

        def describe(self):
            return None

    session.estimator = Broken()
    t_before = session.last_sample["t"] if session.last_sample else -1.0
    # the tick in flight when the estimator was swapped may still have run the old one: count from the
    # first failure (a fresh-clone CI on a busy machine saw 19 errors in the 20 ticks after the swap)
    wait_for(lambda: session.tick_errors >= 1, what="the first failing estimate")
    errors = session.tick_errors
    wait_ticks(session, 21)                 # the tick in flight at the snapshot may have counted its error already
    assert session.tick_errors - errors >= 20
    assert session.last_sample["t"] > t_before, "samples keep coming"
    # the command path still works while the estimator fails
    session.outputs.command_voltage(1.0)
    wait_ticks(session, 20)
    assert session.last_sample["u_nom"] == 1.0


def test_commands_are_checked_and_runs_exclusive(session):
    with pytest.raises(CommandRejected, match="3.2 V"):
        session.outputs.command_voltage(3.3)
    with pytest.raises(CommandRejected):
        session.outputs.command_voltage(float("nan"))
    run = session.start_run("manual", {})
    with pytest.raises(RunConflict):
        session.start_run("manual", {})
    wait_for(lambda: session.runs.active.idx >= 10, "the run's own samples, not the loop's ticks")
    done = session.runs.stop(run["id"])
    assert done["status"] == "stopped" and done["n_samples"] >= 10


def test_a_stop_answered_before_the_record_is_final_says_so_with_the_samples_so_far(session):
    """The recorder finishes a run's record behind its samples: a stop answered while it is still doing so
    says running (not a status it does not have yet) with the samples recorded, not the stored 0."""
    import threading

    release = threading.Event()
    finish = session.storage.finish_run
    session.storage.finish_run = lambda *a, **k: (release.wait(30), finish(*a, **k))[1]
    run = session.start_run("manual", {})
    wait_for(lambda: session.runs.active.idx >= 10, "the run's own samples")
    try:
        reply = session.runs.stop(run["id"], timeout_s=0.2)
        assert reply["status"] == "running" and reply["n_samples"] >= 10, reply
        assert session.storage.get_run(run["id"])["n_samples"] == 0
    finally:
        release.set()
    assert session.runs.wait_closed(run["id"], 30)
    assert session.storage.get_run(run["id"])["status"] == "stopped"


def test_a_rig_that_disconnects_faults_and_recovers(session):
    run = session.start_run("manual", {})
    wait_ticks(session, 5)
    session.rig.set_faults(psu_disconnected=True)
    wait_ticks(session, 5)
    assert session.fault and session.fault.startswith("rig:")
    assert session.runs.wait_closed(run["id"], 5)
    assert session.storage.get_run(run["id"])["status"] == "aborted"
    session.rig.set_faults(psu_disconnected=False)
    wait_ticks(session, 5)
    assert session.fault is None


def test_a_loop_faster_than_the_database_waits_for_it_on_simulated_time(tmp_path):
    """Unpaced, the loop makes samples far faster than a slow disk stores them: simulated time waits for
    the recorder, so none is dropped, the backlog stays bounded and the run closes promptly. The wait is
    no stall: the watchdog (0.1 s here, shorter than one hold-back of up to 0.2 s) times the rig's unpaced
    clock, which stands still while the loop waits (a busy CI run once aborted this run at 1.25 s of wall)."""
    import time

    storage = Storage(f"sqlite:///{tmp_path / 'fast.db'}")
    insert = storage.insert_samples
    # a slow disk, 200 ms a batch: slower than the unpaced loop even on a loaded machine (at 50 ms a busy CI
    # run once made the loop the slower one, and it never had to wait)
    storage.insert_samples = lambda rows: (time.sleep(0.2), insert(rows))[1]
    s = Session(SimulatedRig(seed=2, clock=SimClock(None)), storage, Broadcaster(), watchdog_s=0.1)
    s.start()
    try:
        run = s.start_run("manual", {})
        s.outputs.command_voltage(1.5)
        wait_for(lambda: s.runs.active is None or s.runs.active.idx >= 20_000, "20,000 samples", timeout_s=120)
        assert s.runs.active is not None, storage.get_run(run["id"])["end_reason"]
        assert s.watchdog.trips == 0
        s.runs.stop(run["id"])
        assert s.runs.wait_closed(run["id"], 30)
        recorded = storage.get_run(run["id"])
        recorder = s.state()["recorder"]
    finally:
        s.close()
        storage.close()
    assert recorder["dropped"] == 0 and recorder["storage_waits"] > 0
    assert recorder["max_backlog"] <= 4 * 500 + 10, recorder
    assert recorded["n_samples"] >= 20_000


def test_the_tick_floors_every_coil_when_one_coil_is_blind_or_faulted():
    from smasense.control.tick import ControlTick
    from smasense.control.trip import HardTrip
    from smasense.layout import two_limbs
    from smasense.rig.base import Reading, RigDescription

    d = RigDescription("sim", "test", 0.0, 3.2, 1.8, True, layout=two_limbs())
    step = ControlTick(d, HardTrip(trip_C=120.0))
    names = [a.name for a in d.layout.actuators]

    def reading(t, **T):
        values = {}
        for n in names:
            values |= {f"V.{n}": 1.0, f"i.{n}": 0.55, f"T.{n}": T.get(n, 110.0)}
        values |= {"theta.limb0": 5.0, "theta.limb1": 0.0, "F_ext.limb0": 0.0, "F_ext.limb1": 0.0}
        return Reading(t, values)

    manual = {"limb0_fwd": 2.0, "limb1_fwd": 1.5}
    ok = step.tick(reading(0.0), t_run_s=None, manual_V=manual)
    assert ok.fault is None and not ok.blind and ok.u["limb0_fwd"] == 2.0 and ok.u["limb1_fwd"] == 1.5
    blind = step.tick(reading(0.05, limb1_rev=None), t_run_s=None, manual_V=manual)
    assert blind.blind and all(blind.u[n] == pytest.approx(step.floor_V[n]) for n in names)
    hot = step.tick(reading(0.10, limb0_rev=125.0), t_run_s=None, manual_V=manual)     # 110 -> 125: above the trip
    assert hot.fault.startswith("limb0_rev: over-temperature")
    assert hot.tripped and all(hot.u[n] == 0.0 for n in names), "over-temperature on one coil: every coil off"
    assert hot.sample["T.limb0_rev"] == 125.0 and hot.sample["u.limb0_fwd"] == 0.0


def test_supervisors_are_kept_per_actuator_and_restored_from_their_key(tmp_path):
    """One storage key for every layout (``<rig_id>/<actuator>``), restored at start-up (a one-coil rig's older
    key is moved there by migration 0007: tests/unit/test_storage.py)."""
    from smasense.errors import ParamError
    from smasense.experiments.supervision import activate_supervisor, restore_supervisor

    storage = Storage(f"sqlite:///{tmp_path / 's.db'}")
    run = storage.create_run("manual", {}, {"kind": "sim"})
    tm = storage.add_thermal_model(a1=0.9984, a2=0.0956, a3=-0.024, dt_s=0.05, rmse_C=0.18, n_pairs=800,
                                   run_ids=[run["id"]])
    storage.set_supervisor("default/coil", tm["id"], 95.0, 0.8)
    s = Session(SimulatedRig(seed=1, clock=SimClock(None)), storage, Broadcaster())
    try:
        restore_supervisor(s)
        assert s.outputs.supervisors["coil"].thermal_model_id == tm["id"]
        assert storage.get_supervisor("default/coil")["T_max"] == 95.0
        assert activate_supervisor(s, tm["id"], 90.0, 0.8)["actuator"] == "coil", "naming none: the only one"
        with pytest.raises(ParamError, match="no actuator 'rev'"):
            activate_supervisor(s, tm["id"], 90.0, 0.8, actuator="rev")
    finally:
        s.close()
        storage.close()


def test_a_sink_of_ones_own_subscribes_to_every_tick_and_its_failures_never_stop_the_loop(session):
    """The session hands each tick to its subscribers (live/subscribers.py): one joins without an edit to the
    session, sees what the page and the recorder see, and what it raises is counted, not the loop's end."""
    seen, broken = [], []

    def fails(doc):
        broken.append(doc.t_session)
        raise RuntimeError("a sink that breaks")

    stop_seen = session.subscribe(seen.append)
    stop_fails = session.subscribe(fails)
    wait_ticks(session, 10)
    stop_fails()
    n_broken = len(broken)
    assert session.subscriber_errors == n_broken >= 10 and session.tick_errors >= n_broken
    run = session.start_run("manual", {})                     # a recording run: its documents carry it
    wait_for(lambda: any(d.run is not None for d in seen), "a tick the run records")
    stop_seen()
    n_seen = len(seen)
    wait_ticks(session, 5)
    assert len(seen) == n_seen and len(broken) == n_broken, "an unsubscribed sink hears nothing more"
    free = [d for d in seen if d.run is None]
    recorded = [d for d in seen if d.run is not None]
    assert free and all(d.idx is None and d.sample["t"] == d.t == d.t_session for d in free)
    assert [d.idx for d in recorded] == list(range(recorded[0].idx, recorded[0].idx + len(recorded)))
    assert all(d.run.id == run["id"] for d in recorded)
    assert session.last_sample["t"] >= 0.0, "the loop went on through every failure"
