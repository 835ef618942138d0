"""The session owns one rig and runs its fixed-rate control loop, with safety in the loop.

The loop runs on its own thread. It never waits on the web server or the database: each tick's sample leaves
as a :class:`~smasense.live.subscribers.TickDocument` to the session's subscribers (the recorder's queue,
the run's markers, the broadcaster, the ring of recent samples; a caller's own through :meth:`Session.subscribe`).
Requests from the API only set what the loop reads at its next tick, through the session's parts:

- :class:`~smasense.live.runs.Runs` (``session.runs``): the run lifecycle;
- :class:`~smasense.live.outputs.OperatorCommands` (``session.outputs``): the operator's commands (manual voltage,
  active supervisors, armed reflexes);
- :mod:`smasense.live.status` (``session.state()``): the state report;
- the session itself: the loop and what it does when something fails.

Safety (docs/reliability.md): whatever fails in a tick, the tick ends with the output at the floor
(or the rig declared lost) and the run aborted with the reason; a watchdog thread puts the output at
the floor if the loop itself stalls; the active thermal supervisor bounds every volt.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections import deque
from typing import Callable

from smasense.columns import UNITS, Sample
from smasense.control.plans import Plan
from smasense.control.reflex import ReflexArm
from smasense.control.supervisor import Supervisor
from smasense.control.tick import ControlTick
from smasense.control.tracking import ANGLE_COLUMN
from smasense.control.trip import HardTrip
from smasense.control.watchdog import Watchdog
from smasense.errors import ControlConflict
from smasense.estimation.live_estimator import live_estimator
from smasense.lifecycle import RunStatus
from smasense.live import status
from smasense.live.broadcast import Broadcaster
from smasense.live.interlock import Interlock
from smasense.live.markers import Markers
from smasense.live.outputs import OperatorCommands
from smasense.live.ring import SampleRing
from smasense.live.runs import ActiveRun, Runs, start_notice
from smasense.live.subscribers import Subscriber, TickDocument
from smasense.rig.base import Rig, RigError
from smasense.safety import nominal_problem
from smasense.storage import Storage
from smasense.storage.recorder import Recorder

log = logging.getLogger(__name__)

class Session:
    """One rig's loop, with its parts: ``runs`` (the run lifecycle), ``outputs`` (the operator's commands)
    and :meth:`state` (the report). ``rig`` is a rig of any layout (its description's)."""

    def __init__(self, rig: Rig, storage: Storage, broadcaster: Broadcaster, *, rate_hz: float = 20.0,
                 trip: HardTrip | None = None, current_floor_A: float = 0.2, rig_id: str = "default",
                 watchdog_s: float = 1.0, overrun_limit_s: float = 0.25, recent_s: float = 3600.0) -> None:
        d = rig.describe()
        problem = nominal_problem(d.R_nominal_ohm, d.V_max_V, current_floor_A)
        if problem:                             # refused before anything starts or commands the rig
            raise RigError(f"{d.name}: {problem}")
        self.id = uuid.uuid4().hex[:12]
        self.rig_id = rig_id
        self.rig = rig
        self.storage = storage
        self.broadcaster = broadcaster
        self.recorder = Recorder(storage)
        self.rate_hz = rate_hz
        self.period = 1.0 / rate_hz
        self.description = d
        layout = self.description.layout
        self.actuators = [a.name for a in layout.actuators]
        # one tick for any layout: every check per actuator, a fault on one floors all (control.tick)
        self.control = ControlTick(self.description, trip or HardTrip(), current_floor_A)
        self.estimator = live_estimator(storage, layout)
        self.interlock = Interlock(broadcaster)     # fault, rig lost, output off, the emergency stop
        self.runs = Runs(storage, self.recorder, broadcaster)
        self.outputs = OperatorCommands(d, self.interlock, self.runs.lock, lambda: self.runs.active)
        self.limiting = False                       # the last tick's command was lowered by a supervisor
        self.limited: tuple[str, ...] = ()          # the actuators whose supervisor lowered it
        self.last_sample: Sample | None = None
        self.ticks = 0
        self.overruns = 0
        self.loop_errors = 0                        # ticks that raised (made safe, run aborted)
        # the gap between two commands beyond which the held output is a fault (a tick overran)
        self.overrun_limit_s = max(overrun_limit_s, 3 * self.period)
        self._last_command_t: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t_session0: float | None = None
        self._wall_ticks: deque[float] = deque(maxlen=200)
        self.cpu_fraction = 0.0
        # the stall is timed in wall seconds, except on a simulated rig's unpaced clock, whose wire heats
        # only as the loop advances it (control.watchdog)
        clock = rig.clock
        unpaced = getattr(clock, "virtual", False) and getattr(clock, "speed", 1.0) is None
        self.watchdog = Watchdog(watchdog_s, self._watchdog_fired, now=clock.now if unpaced else time.monotonic)
        self.recent = SampleRing(
            max(2, min(int(recent_s * rate_hz), 5_000_000)), layout.columns()
        )  # GET /api/stream/history
        # who each tick's sample goes to: the session's own (what they raise is the tick's failure), then the
        # subscribers callers add (live/subscribers.py)
        self._own: tuple[Subscriber, ...] = (self._record, self._mark, self._publish, self._remember)
        self._subscribers: tuple[Subscriber, ...] = ()
        self.subscriber_errors = 0

    def subscribe(self, subscriber: Subscriber) -> Callable[[], None]:
        """``subscriber(doc)`` for every tick from the next on (:mod:`smasense.live.subscribers`); returns the
        call that unsubscribes it."""
        with self.runs.lock:
            self._subscribers = (*self._subscribers, subscriber)

        def unsubscribe() -> None:
            with self.runs.lock:
                self._subscribers = tuple(s for s in self._subscribers if s is not subscriber)
        return unsubscribe

    # --- lifecycle ----------------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="smasense-loop", daemon=True)
        self._thread.start()
        self.watchdog.start()

    def close(self, reason: str = "server shut down") -> None:
        """Stop cleanly: the run ends ``stopped``, every sample is written, the output is off."""
        run = self.runs.active
        if run is not None:
            run.end.request(RunStatus.STOPPED, reason)
        self._stop.set()
        self.watchdog.stop()
        if self._thread:
            self._thread.join(timeout=2)
        if run is not None and not run.ended.is_set() and self.runs.closing(run.id) is None:
            self._end_run_if_requested(run)      # the loop stopped first: finish it behind its samples
        self.recorder.close()
        try:
            self.rig.apply(0.0)
        except Exception:
            log.exception("could not switch the output off at shutdown")
        self.rig.close()

    # --- what the session is asked (any thread) -------------------------------------------------------
    @property
    def fault(self) -> str | None:
        return self.interlock.fault

    @property
    def rig_lost(self) -> bool:
        return self.interlock.rig_lost

    @property
    def output_off(self) -> bool:
        return self.interlock.output_off

    @property
    def trip_C(self) -> float:
        """The hard trip's temperature (every actuator's), degC."""
        return self.control.trip.trip_C

    @property
    def tick_errors(self) -> int:
        """Ticks that raised, plus ticks whose live estimate failed, plus a subscriber's failures."""
        return self.loop_errors + self.control.estimator_errors + self.subscriber_errors

    def state(self) -> dict:
        return status.state(self)

    def rig_info(self) -> dict:
        return status.rig_info(self.description)

    def achieved_rate_hz(self) -> float | None:
        ticks = self._wall_ticks
        if len(ticks) < 2 or ticks[-1] == ticks[0]:
            return None
        return (len(ticks) - 1) / (ticks[-1] - ticks[0])

    def check_estimator_change(self, kind: str) -> None:
        """Refuse (ControlConflict) to activate a model of ``kind`` that would change what the active run's
        controller reads: a pose model while the run steers on ``theta_hat`` (the run records the pose
        model it started with, and a swap would make that record false)."""
        run = self.runs.active
        if kind == "pose" and run is not None and run.angle == "theta_hat":
            raise ControlConflict(f"run {run.id} ({run.kind}) is controlled on theta_hat from the active pose model; "
                                  "stop it before activating another pose model")

    def start_run(self, kind: str, params: dict, *, plan: Plan | None = None,
                  supervisors: dict[str, Supervisor] | None = None, units: dict | None = None,
                  **record_fields) -> dict:
        """Record a run; with a ``plan`` the run commands the rig, else the operator does. ``supervisors``:
        the run's own, by actuator (None: the session's active ones). The manual voltage goes to the
        floor: nothing typed before the run carries into it."""
        layout = self.description.layout
        active = self.outputs.supervisors
        if supervisors is None and active:
            record_fields.setdefault("thermal_model", {"actuators": {k: v.describe() for k, v in active.items()}})
        record_fields.setdefault("estimator", self.estimator.describe())
        record_fields.setdefault("columns", layout.columns())     # storage keeps the one-coil contract's as None
        units = units or layout.units()
        dropped_V = 0.0

        def create() -> dict:
            rig = {**self.rig_info(), "loop_rate_hz": self.rate_hz}      # the period a fit on this run steps at
            return self.storage.create_run(kind, params, rig, session_id=self.id, rig_id=self.rig_id,
                                           units=units or dict(UNITS), **record_fields)

        def activate(record: dict) -> ActiveRun:
            nonlocal dropped_V
            dropped_V = max(self.outputs.drop().values(), default=0.0)
            self.interlock.operator_acts()
            return ActiveRun(record["id"], kind, params, plan=plan, supervisors=supervisors,
                             markers=Markers.for_layout(layout),
                             angle=ANGLE_COLUMN[params.get("theta_source") or "camera"])

        record = self.runs.start(create, activate)
        return record | {"notice": start_notice(kind, dropped_V, plan is not None)}

    def emergency_stop(self, reason: str = "emergency stop", timeout_s: float = 0.9) -> dict:
        """Output to the floor and the run aborted. Returns once the loop has commanded the floor
        (``safe``) or declared the rig lost, or after ``timeout_s`` (``safe`` false)."""
        deadline = time.monotonic() + timeout_s
        self.outputs.drop()
        run = self.runs.active
        if run is not None:
            run.end.request(RunStatus.ABORTED, reason)
        self.interlock.request_stop()
        safe = self.interlock.wait_stop(deadline - time.monotonic())
        if run is not None:
            run.ended.wait(timeout=max(0.0, deadline - time.monotonic()))
        return {"aborted_run_id": run.id if run else None, "reason": reason, "safe": safe,
                "rig_lost": self.rig_lost}

    # --- the loop -----------------------------------------------------------------------------
    def _loop(self) -> None:
        clock = self.rig.clock
        # on a virtual clock time can wait for the database, so a loop faster than storage never drops a
        # sample (nor keeps the GIL from the recorder and the server); on real time the loop never waits
        virtual = getattr(clock, "virtual", False)
        t_start = clock.now()
        self._t_session0 = t_start
        k = 0
        cpu_wall = (time.thread_time(), time.monotonic())
        while not self._stop.is_set():
            t_k = t_start + k * self.period
            clock.sleep_until(t_k)
            now = clock.now()
            if now - t_k > 2 * self.period:   # fell behind: skip, do not burst (_tick judges the gap)
                missed = int((now - t_k) / self.period)
                self.overruns += missed
                k += missed
            run = self.runs.active
            try:
                self._tick(run)
            except Exception as exc:          # whatever broke, the tick ends safe and the run aborted
                self.loop_errors += 1
                log.exception("control tick failed")
                self._make_safe(run, f"control tick failed: {type(exc).__name__}: {exc}")
            self.watchdog.beat()
            if virtual:
                if self.ticks % 8 == 0:       # a loop running flat out still lets the recorder and the server
                    time.sleep(0)             # in (a real sleep of ~0.1 ms; a bare yield keeps the GIL)
                self.recorder.hold_back(timeout_s=0.2)     # < the watchdog
            self.ticks += 1
            self._wall_ticks.append(time.monotonic())
            if self.ticks % 50 == 0:
                cpu, wall = time.thread_time(), time.monotonic()
                if wall > cpu_wall[1]:
                    self.cpu_fraction = (cpu - cpu_wall[0]) / (wall - cpu_wall[1])
                cpu_wall = (cpu, wall)
            k += 1
        try:
            self.rig.apply(0.0)                # the loop's last act: output off
        except Exception:
            log.exception("could not switch the output off")

    def _abort(self, run: ActiveRun | None, reason: str) -> None:
        """A fault: the run aborts (if it has not already been told to end) and manual output drops."""
        self.outputs.drop()
        self.interlock.report(reason)
        if run is not None:
            run.end.request(RunStatus.ABORTED, reason)

    def _make_safe(self, run: ActiveRun | None, reason: str, lost: Exception | None = None) -> None:
        """The output to the floor, or the rig declared lost (``lost``: the rig already failed this tick);
        then the run ends and the stop is acknowledged."""
        self._abort(run, reason)
        try:
            self.rig.apply(self.control.floor_V)
        except Exception as exc:
            self._lose_rig(exc)
        if lost is not None:
            self._lose_rig(lost)
        self._end_run_if_requested(run)
        self.interlock.acknowledge_stop()

    def _lose_rig(self, exc: Exception) -> None:
        self.interlock.lose(exc)
        self._last_command_t = None           # no command reached it: the gap is the loss, not an overrun

    def _watchdog_fired(self, stalled_s: float) -> None:
        """Called on the watchdog's thread while the loop is stuck: report, abort the run, floor the
        output (the supply's transport serialises this call with any the loop is inside)."""
        reason = f"watchdog: control loop stalled for {stalled_s:.2f} s (limit {self.watchdog.limit_s} s)"
        self._abort(self.runs.active, reason)
        try:
            self.rig.apply(self.control.floor_V)
        except Exception as exc:
            self._lose_rig(exc)

    def _tick(self, run: ActiveRun | None) -> None:
        try:
            reading = self.rig.read()
        except RigError as exc:
            self._make_safe(run, f"rig: {exc}", lost=exc)
            return
        if self.interlock.reconnected():       # back after a loss: off until the operator acts
            self.outputs.drop()
        acquired = time.time()
        t_rig = reading.t_s
        gap = None if self._last_command_t is None else t_rig - self._last_command_t
        overrun = (f"tick overran: {gap:.3f} s since the last command (limit {self.overrun_limit_s:.3f} s)"
                   if gap is not None and gap > self.overrun_limit_s else None)
        estop = self.interlock.stop_requested
        if run is not None and run.t0 is None and not run.end:
            run.t0 = t_rig
            self.broadcaster.event("run_started", run_id=run.id, kind=run.kind, params=run.params)
            self.runs.annotate(run, {"t": 0.0, "kind": "run_start", "text": f"{run.kind} run started"})
        # the run this tick records (started, not ending), and the tick's time on its clock
        rec = run if run is not None and run.t0 is not None and not run.end else None
        t_run = t_rig - rec.t0 if rec is not None and rec.t0 is not None else None
        hold = estop or overrun is not None
        plan = rec.plan if rec is not None else None
        angle = rec.angle if rec is not None and plan is not None else "theta"
        out = self.outputs
        reflexes = out.reflexes
        t_mark = t_run if t_run is not None else t_rig - (self._t_session0 or 0.0)
        cut = out.reflex_cut(reflexes, t_mark)
        supervisors = (rec.supervisors if rec is not None and rec.supervisors is not None
                       else {k: v.supervisor for k, v in out.supervisors.items()})
        tick = self.control.tick(reading, t_run_s=t_run, plan=plan, manual_V=out.manual_V, supervisors=supervisors,
                                 estimator=self.estimator, hold=hold, off=self.interlock.output_off, angle=angle,
                                 cut=cut)
        self.limited = tick.limited
        sample, u = tick.sample, tick.u
        if tick.tripped:                             # over-temperature: 0 V from this tick, and off it stays
            self.interlock.trip(tick.fault or "over-temperature")
        if tick.limiting != self.limiting:           # a marker for the page and the run's annotations
            self.limiting = tick.limiting
            self.broadcaster.event("supervisor", limiting=tick.limiting, run_id=rec.id if rec is not None else None)
        fault = tick.fault or overrun
        if fault is not None or estop:
            out.drop()
        try:
            self.rig.apply(u)
            self._last_command_t = t_rig
        except RigError as exc:
            self._make_safe(run, f"rig: {exc}", lost=exc)
            return
        applied = time.time()
        self.interlock.report(fault)
        retired = out.take_retired() if out.has_retired else []
        if reflexes:
            self._reflex_bookkeeping(list(reflexes.items()), rec, applied - acquired)
        for limb, arm in retired:                 # whatever the loop did not report above: on its run now
            for rid in arm.unreported_runs():
                target = run if run is not None and run.id == rid else self.runs.closing(rid)
                if target is not None:
                    for firing in arm.take_for_run(rid):
                        self._record_firing(target, limb, firing)

        t_session = round(t_rig - (self._t_session0 or 0.0), 9)
        recording = rec is not None and t_run is not None
        idx = None
        if recording:
            assert rec is not None and t_run is not None
            t = rec.last_t = round(t_run, 9)
            idx, rec.idx = rec.idx, rec.idx + 1
        else:
            t = t_session
        sample["t"] = t
        self._hand_out(TickDocument(sample, t, rec if recording else None, idx, t_session, acquired, tick.limiting,
                                    fault))
        if recording and rec is not None and rec.plan is not None and t_run is not None:
            if t_run - rec.last_progress_t >= 1.0:
                rec.last_progress_t = t_run
                self.broadcaster.event("progress", run_id=rec.id, **rec.plan.progress(t_run))
            if rec.plan.done(t_run):
                rec.end.request(RunStatus.COMPLETED, "plan finished")
        if fault is not None and run is not None:
            run.end.request(RunStatus.ABORTED, fault)      # after recording the tick that faulted
        self.last_sample = sample
        self._end_run_if_requested(run)
        self.interlock.acknowledge_stop()

    # --- the tick's document, to each subscriber --------------------------------------------------
    def _hand_out(self, doc: TickDocument) -> None:
        for own in self._own:
            own(doc)
        for subscriber in self._subscribers:
            try:
                subscriber(doc)
            except Exception:
                self.subscriber_errors += 1
                log.exception("tick subscriber %r failed", subscriber)

    def _record(self, doc: TickDocument) -> None:
        if doc.run is not None and doc.idx is not None:
            self.recorder.submit(doc.run.id, doc.idx, doc.sample)

    def _mark(self, doc: TickDocument) -> None:
        if doc.run is not None:
            for marker in doc.run.markers.observe(doc.t, doc.sample, limiting=doc.limiting, fault=doc.fault):
                self.runs.annotate(doc.run, marker)

    def _publish(self, doc: TickDocument) -> None:
        self.broadcaster.publish(doc.run.id if doc.run is not None else None, doc.sample, doc.acquired_unix)

    def _remember(self, doc: TickDocument) -> None:
        self.recent.append(doc.t_session, doc.run.id if doc.run is not None else None, doc.sample)

    def _reflex_bookkeeping(self, reflexes: list[tuple[str, ReflexArm]], run: ActiveRun | None, cut_s: float) -> None:
        """A firing on this tick gets its cut latency (reading to the floored command's return) and an
        event; a firing whose fall has been measured gets its annotation on the run it happened in."""
        for limb, arm in reflexes:
            last = arm.firings[-1] if arm.firings else None
            if last is not None and last.cut_latency_s is None:
                last.cut_latency_s, last.run_id = cut_s, run.id if run else None
                self.broadcaster.event("reflex", limb=limb, fired=True, t=last.t_s, F_hat_N=last.F_hat_N,
                                       limit_N=arm.reflex.limit_N, run_id=run.id if run else None)
            if run is not None:
                arm.overlap(run.id)             # a cut from before the run started is the run's too
                for firing in arm.take_completed(run.id):
                    self._record_firing(run, limb, firing)

    def _record_firing(self, run: ActiveRun, limb: str, firing) -> None:
        """A firing's annotation on its run, and its line in the run's summary."""
        several = len(self.description.layout.limbs) > 1      # markers name the limb where there are several
        self.runs.annotate(run, run.record_firing(limb, firing, f"{limb}: " if several else ""))

    def _end_run_if_requested(self, run: ActiveRun | None) -> None:
        self.runs.end_if_requested(run, on_end=self.outputs.drop, flush=self._flush_firings)

    def _flush_firings(self, run: ActiveRun) -> None:
        """Firings still being measured when ``run`` ends go on it as far as they got."""
        for limb, arm in [*self.outputs.reflexes.items(), *self.outputs.take_retired()]:
            for firing in arm.take_for_run(run.id):
                self._record_firing(run, limb, firing)
