"""The contact reflex's law and its measurements, and the tick that applies it (one coil and several)."""

from __future__ import annotations

import pytest

from smasense.control.plans import one_coil
from smasense.control.reflex import Cut, Reflex, ReflexArm, arm_for, decide_all
from smasense.control.tick import ControlTick
from smasense.control.trip import HardTrip
from smasense.rig.base import Reading, RigDescription


def arm(limit=0.1, **kw) -> ReflexArm:
    return ReflexArm(Reflex(limit, "limb", **kw), {"F_hat": "F_hat", "F_ext": "F_ext"})


@pytest.mark.parametrize("bad", [{"limit_N": 0.0}, {"limit_N": float("nan")}, {"limit_N": 0.1, "release_fraction": 0.0},
                                 {"limit_N": 0.1, "onset_N": 0.2}])
def test_a_reflex_that_cannot_be_is_refused(bad):
    with pytest.raises(ValueError):
        Reflex(limb="limb", **bad)


def test_it_cuts_on_the_first_tick_past_the_limit_holds_and_releases_below_the_release_fraction():
    a = arm(0.1, release_fraction=0.8, hold_s=0.0)
    decisions = [a.cut(0.05 * k, {"F_hat": f, "F_ext": None}) for k, f in
                 enumerate([0.05, 0.09, 0.1, 0.11, 0.095, None, 0.085, 0.079, 0.09])]
    # 0.1 is not past the limit; 0.11 is; it holds at 0.095 and 0.085 and through a missing estimate; 0.079 releases
    assert decisions == [False, False, False, True, True, True, True, False, False]
    assert (
        len(a.firings) == 1
        and a.firings[0].t_s == pytest.approx(0.15)
        and a.firings[0].released_t_s == pytest.approx(0.35)
    )
    assert a.unjudged_ticks == 1 and a.public()["unjudged_ticks"] == 1


def test_a_confirmation_time_lets_a_lone_tick_over_the_limit_pass_and_cuts_once_it_has_lasted():
    """With ``confirm_s`` the estimate must stay over the limit, the indicator at contact, that long: a tick
    under it, or one where the indicator says none, starts the count again; a tick with no estimate keeps it."""
    a = arm(0.1, hold_s=0.0, confirm_s=0.15)
    F = [0.2, 0.05, 0.2, 0.2, 0.2, None, 0.2, 0.2, 0.2]
    decisions = [a.cut(0.05 * k, {"F_hat": f, "F_ext": None, "contact": 1}) for k, f in enumerate(F)]
    # 0 s over, 0.05 s under: no cut; over again from 0.10 s, lasted 0.15 s at 0.25 s (the missing estimate at
    # 0.25 s keeps the count, and judges nothing): cut at 0.30 s
    assert decisions == [False] * 6 + [True] * 3 and a.firings[0].t_s == pytest.approx(0.30)
    b = ReflexArm(Reflex(0.1, "limb", hold_s=0.0, confirm_s=0.1),
                  {"F_hat": "F_hat", "F_ext": "F_ext", "contact": "contact"})
    says = [1, 1, 0, 1, 1, 1]
    assert [b.cut(0.05 * k, {"F_hat": 0.2, "F_ext": None, "contact": c}) for k, c in enumerate(says)] == \
        [False] * 5 + [True], "the indicator's none restarts the count"
    assert Reflex(0.1, "limb", confirm_s=0.25).describe()["confirm_s"] == 0.25
    with pytest.raises(ValueError):
        Reflex(0.1, "limb", confirm_s=-0.1)


def test_ticks_with_no_estimate_neither_fire_nor_release_and_are_counted():
    """The contact model gives no estimate outside what it was trained on: the reflex has nothing to judge."""
    a = arm(0.1, release_fraction=0.8, hold_s=0.0)
    seen = [a.cut(0.05 * k, {"F_hat": None, "F_ext": 0.5, "contact": None}) for k in range(20)]
    assert seen == [False] * 20 and not a.firings and a.unjudged_ticks == 20
    a.cut(1.0, {"F_hat": 0.2, "F_ext": None})
    assert a.cut_now and [a.cut(1.05 + 0.05 * k, {"F_hat": None, "F_ext": None}) for k in range(5)] == [True] * 5


def test_a_cut_lasts_at_least_its_hold_even_when_the_estimate_falls_at_once():
    a = arm(0.1, release_fraction=0.8, hold_s=1.0)
    decisions = [a.cut(0.1 * k, {"F_hat": 0.2 if k == 0 else 0.01, "F_ext": None}) for k in range(15)]
    assert decisions == [True] * 10 + [False] * 5, "cut from 0 s, released at the first tick 1 s on"


def test_a_firing_measures_its_detection_latency_and_the_fall_of_the_force():
    a = arm(0.1)
    a.smooth_s = 1e-6                       # no low-pass: the fall read off the samples as given
    t, F_ext, F_hat = 0.0, 0.0, 0.0
    events = []
    for k in range(400):
        t = 0.05 * k
        if t < 1.0:
            F_ext = 0.0
        elif t < 2.0:                       # the contact's onset at 1 s: the plate's force rises
            F_ext = 0.2 * (t - 1.0)
        else:                               # after the cut (at 2 s) it falls with a time constant of 1 s
            F_ext = 0.2 * 2.718281828 ** (-(t - 2.0))
        F_hat = F_ext if t < 2.0 else F_ext     # the estimate follows the force: it passes 0.1 at 1.5 s
        events.append(a.cut(t, {"F_hat": F_hat, "F_ext": F_ext}))
    f = a.firings[0]
    assert f.t_s == pytest.approx(1.55) and f.detection_latency_s == pytest.approx(0.5, abs=0.06)
    assert f.F_at_cut_N == pytest.approx(0.11, abs=0.011)
    # from 0.11 N at the cut it rose to the 0.2 N peak (the force went on rising): a rise, reported as such
    assert f.rise_after_cut_N == pytest.approx(0.2 - f.F_at_cut_N, abs=0.011)
    assert f.fall_50_s is not None and f.fall_10_s is not None and f.fall_10_s > f.fall_50_s
    f.overlaps(7)                           # a run it overlaps: reported on it once
    assert f.complete and a.take_completed(7) == [f] and a.take_completed(7) == [] and a.take_completed(8) == []
    assert "detection 0.5" in f.text() and "ROSE" in f.text()


def test_a_second_firing_in_the_same_contact_is_a_refire_without_a_detection_latency():
    a = arm(0.1, release_fraction=0.5, hold_s=0.0)
    seq = [(0.0, 0.05, 0.0), (0.1, 0.2, 0.12), (0.2, 0.04, 0.12), (0.3, 0.2, 0.12)]   # (t, F_hat, F_ext)
    for t, F_hat, F_ext in seq:
        a.cut(t, {"F_hat": F_hat, "F_ext": F_ext})
    first, second = a.firings
    assert not first.refire and first.detection_latency_s == pytest.approx(0.0) and first.complete
    assert second.refire and second.detection_latency_s is None


def _step_reading(t):
    return Reading(t, {"V": 2.0, "i": 1.0, "T": 60.0, "theta": 20.0, "F_ext": 0.0})


def test_the_tick_floors_the_command_on_the_tick_the_reflex_cuts_and_not_before():
    step = ControlTick(RigDescription("sim", "test", 0.0, 3.2, 1.8, True), HardTrip(trip_C=120.0))
    a = arm(0.1)

    class Estimate:
        F = 0.05

        def apply(self, sample):
            sample["F_hat"] = self.F

    est = Estimate()
    def cut(t):
        return lambda s: Cut(("limb",)) if a.cut(t, s) else Cut()

    before = step.tick(_step_reading(0.0), t_run_s=None, manual_V={"coil": 2.5}, estimator=est, cut=cut(0.0))
    assert before.u["coil"] == pytest.approx(2.5) and before.cut == ()
    est.F = 0.15
    fired = step.tick(_step_reading(0.05), t_run_s=None, manual_V={"coil": 2.5}, estimator=est, cut=cut(0.05))
    assert (
        fired.cut == ("limb",)
        and fired.u["coil"] == pytest.approx(step.floor_V["coil"])
        and fired.sample["u_nom"] == 2.5
    )
    assert fired.fault is None and not fired.blind, "a cut is not a fault: the run goes on"


def test_on_a_rig_with_several_limbs_the_cut_floors_that_limbs_coils_only():
    from smasense.layout import two_limbs
    from smasense.rig.base import Reading

    d = RigDescription("sim", "test", 0.0, 3.2, 1.8, True, layout=two_limbs())
    step = ControlTick(d, HardTrip(trip_C=120.0))
    values = {}
    for a in d.layout.actuators:
        values |= {f"V.{a.name}": 1.0, f"i.{a.name}": 0.55, f"T.{a.name}": 50.0}
    values |= {"theta.limb0": 5.0, "theta.limb1": 0.0, "F_ext.limb0": 0.0, "F_ext.limb1": 0.0}
    manual = {"limb0_fwd": 2.0, "limb1_fwd": 1.5}
    tick = step.tick(Reading(0.0, values), t_run_s=None, manual_V=manual, cut=lambda s: Cut(("limb1",)))
    assert tick.cut == ("limb1",)
    assert tick.u["limb0_fwd"] == pytest.approx(2.0)
    assert tick.u["limb1_fwd"] == pytest.approx(step.floor_V["limb1_fwd"])


class _Track:
    """A plan holding 2 V and a 20 deg setpoint: the limb is under control on its angle."""

    def command(self, t_s, sample):
        return one_coil(2.0, 20.0)

    def done(self, t_s):
        return False

    def progress(self, t_s):
        return {}


def test_a_run_on_the_estimate_is_not_blind_without_the_camera_but_is_without_the_estimate():
    step = ControlTick(RigDescription("sim", "test", 0.0, 3.2, 1.8, True), HardTrip(trip_C=120.0))
    no_camera = Reading(0.0, {"V": 2.0, "i": 1.0, "T": 60.0, "theta": None, "F_ext": 0.0})
    plan = _Track()

    class Pose:
        value = 20.0

        def apply(self, sample):
            sample["theta_hat"] = self.value

    pose = Pose()
    on_camera = step.tick(no_camera, t_run_s=0.0, plan=plan)
    assert on_camera.blind, "the camera is the controller's angle: without it the tick is blind"
    on_estimate = step.tick(no_camera._replace(t_s=0.05), t_run_s=0.05, plan=plan, estimator=pose, angle="theta_hat")
    assert not on_estimate.blind and on_estimate.u["coil"] == pytest.approx(2.0)
    pose.value = None
    lost = step.tick(no_camera._replace(t_s=0.1), t_run_s=0.1, plan=plan, estimator=pose, angle="theta_hat")
    assert lost.blind and lost.u["coil"] == pytest.approx(step.floor_V["coil"])


def test_a_chattering_reflex_keeps_a_bounded_record():
    from smasense.control.reflex import KEPT_FIRINGS

    a = arm(0.1, release_fraction=0.5, hold_s=0.0)
    for k in range(3 * KEPT_FIRINGS):
        a.cut(0.1 * k, {"F_hat": 0.2 if k % 2 == 0 else 0.01, "F_ext": None})
    assert len(a.firings) == KEPT_FIRINGS and a.firings[-1].t_s == pytest.approx(0.1 * (3 * KEPT_FIRINGS - 2))
    assert len(a.public()["firings"]) == 50


class _ForcedEstimate:
    """A live estimator whose F_hat the test sets."""

    def __init__(self) -> None:
        self.F_hat = 0.0

    def describe(self) -> dict:
        return {"test": True}

    def apply(self, sample) -> None:
        sample["F_hat"] = self.F_hat


@pytest.mark.parametrize("how", ["disarm", "re-arm"])
def test_a_firing_open_when_the_reflex_is_disarmed_or_re_armed_is_still_recorded(tmp_path, how):
    """Issue 35: DELETE /api/reflex (or arming again) while a firing was open dropped it: the run ended
    with no reflex annotation and no summary although the reflex had cut the heating."""
    from smasense.control.reflex import Reflex
    from smasense.live.session import Session
    from smasense.rig.base import SimClock
    from smasense.rig.sim import SimulatedRig
    from smasense.storage import Storage
    from tests.conftest import RecordingBroadcaster
    from tests.waiting import wait_for

    storage = Storage(f"sqlite:///{tmp_path / 's.db'}")
    session = Session(SimulatedRig(seed=2, clock=SimClock(20.0)), storage, RecordingBroadcaster())
    est = session.estimator = _ForcedEstimate()
    session.start()
    try:
        run = session.start_run("manual", {})
        session.outputs.command_voltage(1.5)
        limb = session.description.layout.limbs[0].name
        session.outputs.arm_reflex(Reflex(0.04, limb, hold_s=5.0))
        wait_for(lambda: session.runs.active is not None and session.runs.active.idx > 20, what="samples")
        est.F_hat = 0.1
        wait_for(lambda: session.outputs.reflex_state()["armed"][limb]["cut"], what="the reflex to fire")
        wait_for(lambda: session.outputs.reflex_state()["armed"][limb]["firings"][-1]["cut_latency_s"] is not None,
                 what="the firing's cut latency")
        if how == "disarm":
            session.outputs.release_reflex(limb)
        else:
            session.outputs.arm_reflex(Reflex(0.5, limb))
        est.F_hat = 0.0
        n = session.runs.active.idx
        wait_for(lambda: session.runs.active.idx > n + 10, what="ticks after the change")
        session.runs.stop(run["id"])
        assert session.runs.wait_closed(run["id"], timeout_s=20)
        record = storage.get_run(run["id"])
        notes = [a for a in storage.list_annotations(run["id"]) if a["kind"] == "reflex"]
        assert len(notes) == 1 and "reflex fired" in notes[0]["text"]
        assert record["summary"]["reflex_firings_total"] == 1
    finally:
        session.close()
        storage.close()


def test_an_estimate_drifting_over_the_limit_at_rest_fires_nothing_while_the_indicator_says_no_contact():
    a = ReflexArm(Reflex(0.04, "limb", hold_s=1.0), {"F_hat": "F_hat", "F_ext": "F_ext", "contact": "contact"})
    rest = [a.cut(0.05 * k, {"F_hat": 0.06, "F_ext": 0.0, "contact": 0}) for k in range(100)]
    assert not any(rest) and not a.firings, "F_hat 0.06 N over a 0.04 N limit, under the calibrated threshold"
    assert a.cut(5.0, {"F_hat": 0.3, "F_ext": 0.25, "contact": 1}) and len(a.firings) == 1
    held = [a.cut(5.0 + 0.05 * k, {"F_hat": 0.06, "F_ext": 0.05, "contact": 0}) for k in range(1, 40)]
    # the indicator says no contact: released once the hold has passed, though F_hat is over the limit
    assert held[:19] == [True] * 19 and not any(held[20:]) and a.firings[0].released_t_s == pytest.approx(6.0)
    # where the model has no classifier (no contact column), the estimate alone decides
    plain = arm(0.04)
    assert plain.cut(0.0, {"F_hat": 0.06, "F_ext": 0.0})


def test_a_cut_that_began_before_a_run_is_that_runs_firing_too():
    a = arm(0.1, hold_s=30.0)
    a.cut(0.0, {"F_hat": 0.3, "F_ext": 0.2})          # fired outside any run
    assert a.firings[0].run_id is None
    a.overlap(4)                                     # a run starts while the limb is still cut
    a.cut(1.0, {"F_hat": 0.3, "F_ext": 0.2})
    a.overlap(5)                                     # and another
    f = a.firings[0]
    assert f.run_ids == [4, 5] and f.run_id is None and a.unreported_runs() == {4, 5}
    assert a.take_for_run(4) == [f] and a.take_for_run(4) == [] and a.unreported_runs() == {5}
    released = arm(0.1, hold_s=0.0)
    released.cut(0.0, {"F_hat": 0.3, "F_ext": 0.2})
    released.cut(0.1, {"F_hat": 0.01, "F_ext": 0.0})
    released.overlap(9)                              # released before the run: not the run's
    assert released.firings[0].run_ids == []


def _pair_tick(T_rev: float = 40.0):
    from smasense.layout import pair

    d = RigDescription("sim", "test", 0.0, 3.2, 1.8, True, layout=pair())
    return d, ControlTick(d, HardTrip(trip_C=150.0))


def _pair_reading(t: float, theta: float, T_rev: float = 40.0, i_rev: float = 0.22) -> Reading:
    return Reading(t, {"V.fwd": 2.0, "i.fwd": 1.1, "T.fwd": 90.0, "V.rev": 0.4, "i.rev": i_rev, "T.rev": T_rev,
                       "theta": theta, "F_ext": 0.2, "bend": theta})


class _Estimate:
    def __init__(self, F: float) -> None:
        self.F = F

    def apply(self, sample):
        sample["F_hat"], sample["contact"] = self.F, 1


def test_a_retracting_reflex_floors_the_pushing_coil_and_drives_the_opposite_one_for_its_pulse_only():
    d, tick = _pair_tick()
    a = arm_for(Reflex(0.1, "limb", hold_s=0.0, retract=True, retract_V=1.5, retract_s=1.0), d.layout)
    est, manual = _Estimate(0.3), {"fwd": 2.5}
    ticks = [tick.tick(_pair_reading(0.1 * k, 20.0, 40.0 + k), t_run_s=None, manual_V=manual, estimator=est,
                       cut=lambda s, k=k: decide_all({"limb": a}, 0.1 * k, s)) for k in range(15)]
    first = ticks[0]
    assert first.cut == ("limb",) and first.retracting == ("rev",)
    assert first.u["fwd"] == pytest.approx(tick.floor_V["fwd"]) and first.u["rev"] == pytest.approx(1.5)
    assert first.sample["u_nom.rev"] == 1.5, "the pulse is the retracting coil's nominal command on its ticks"
    pulling = [k for k, r in enumerate(ticks) if r.retracting]
    assert pulling == list(range(10)), "the pulse lasts retract_s (1 s at 10 Hz), not as long as the cut"
    assert all(r.cut == ("limb",) and r.u["rev"] == pytest.approx(tick.floor_V["rev"]) for r in ticks[10:])
    f = a.firings[0]
    assert f.retracted_with == ("rev",) and f.retract_s == pytest.approx(0.9) and f.retract_peak_T_C == 49.0
    assert "retracted with rev" in f.text() and f.public()["retracted_with"] == ["rev"]


def test_the_retraction_pulls_against_the_bend_the_contact_stopped_and_is_bounded_by_that_coils_supervisor():
    from smasense.control.supervisor import Supervisor
    from smasense.control.thermal import ThermalModel

    d, tick = _pair_tick()
    a = arm_for(Reflex(0.1, "limb", retract=True, retract_V=3.0), d.layout)
    hot = Supervisor(ThermalModel(a1=0.99, a2=0.5, a3=0.3, dt_s=0.05), T_max_C=60.0, gamma=0.8)
    r = tick.tick(_pair_reading(0.0, -20.0, T_rev=59.0), t_run_s=None, manual_V={"rev": 2.5}, estimator=_Estimate(0.3),
                  supervisors={"fwd": hot}, cut=lambda s: decide_all({"limb": a}, 0.0, s))
    assert r.retracting == ("fwd",), "bent negative (the rev coil pushed): the fwd coil pulls it back"
    assert r.u["rev"] == pytest.approx(tick.floor_V["rev"])
    assert r.u["fwd"] < 3.0 and "fwd" in r.limited, "the retracting coil's own supervisor bounds its pulse"


def test_a_retraction_is_refused_on_a_limb_with_coils_on_one_side_and_over_the_supply():
    import threading

    from smasense.errors import ParamError
    from smasense.layout import ONE_COIL, pair
    from smasense.live.broadcast import Broadcaster
    from smasense.live.interlock import Interlock
    from smasense.live.outputs import OperatorCommands

    def outputs(layout):
        return OperatorCommands(RigDescription("sim", "test", 0.0, 3.2, 1.8, True, layout=layout),
                       Interlock(Broadcaster()), threading.Lock(), lambda: None)

    one = outputs(ONE_COIL)
    with pytest.raises(ParamError) as e:
        one.arm_reflex(Reflex(0.1, "limb", retract=True, retract_V=1.0))
    assert e.value.field == "retract"
    two = outputs(pair())
    with pytest.raises(ParamError) as e:
        two.arm_reflex(Reflex(0.1, "limb", retract=True, retract_V=5.0))
    assert e.value.field == "retract_V"
    assert two.arm_reflex(Reflex(0.1, "limb", retract=True, retract_V=1.0))["armed"]["limb"]["retract"]
    with pytest.raises(ValueError):
        Reflex(0.1, "limb", retract=True, retract_V=1.0, retract_s=30.0)


def test_a_coils_pull_ends_once_its_resistance_has_fallen_through_its_transformation():
    """Heating the pulling wire past its transformation only heats it (on the identified twin a 10-s pulse at the
    supply's maximum took it to 352 degC while its thermocouple read under 100): its own R says when it is done."""
    d, tick = _pair_tick()
    a = arm_for(Reflex(0.1, "limb", retract=True, retract_V=1.5, retract_s=2.0), d.layout)
    currents = [0.22, 0.22, 0.225, 0.23, 0.24, 0.245, 0.25, 0.25]       # R.rev 1.82 -> 1.60 ohm (-12 %)
    ticks = [tick.tick(_pair_reading(0.1 * k, 20.0, i_rev=i), t_run_s=None, manual_V={"fwd": 2.5},
                       estimator=_Estimate(0.3), cut=lambda s, k=k: decide_all({"limb": a}, 0.1 * k, s))
             for k, i in enumerate(currents)]
    assert [bool(r.retracting) for r in ticks] == [True, True, True, True, False, False, False, False], (
        "the pull ends on the first tick its R is 8 % below the start (0.4/0.24 = 1.667 against 1.818)")
    assert a.firings[0].retract_s == pytest.approx(0.3) and ticks[-1].cut == ("limb",)
