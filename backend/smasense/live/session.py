"""The session owns one rig: the fixed-rate control loop, safety, and the run lifecycle.

The loop runs on its own thread. It never waits on the web server or the database: samples leave
through the recorder's queue (batched writes) and the broadcaster (per-viewer, drop-oldest).
Requests from the API only set fields the loop reads at its next tick.

Safety (docs/reliability.md): whatever fails in a tick, the tick ends with the output at the floor
(or the rig declared lost) and the run aborted with the reason; a watchdog thread puts the output at
the floor if the loop itself stalls; the active thermal supervisor bounds every volt.
"""

from __future__ import annotations

import logging
import math
import threading
import time
import uuid
from collections import deque
from dataclasses import dataclass, field

from smasense.columns import CONTACT_LEVELS, UNITS, Sample
from smasense.control.plans import Plan, Summarised
from smasense.control.reflex import Reflex, ReflexArm
from smasense.control.supervisor import Supervisor
from smasense.control.tick import ControlTick
from smasense.control.tracking import ANGLE_COLUMN
from smasense.control.trip import HardTrip
from smasense.control.watchdog import Watchdog
from smasense.errors import CommandRejected, ControlConflict, RunConflict
from smasense.estimation.live import live_estimator
from smasense.lifecycle import EndRequest, RunStatus
from smasense.live.broadcast import Broadcaster
from smasense.live.interlock import Interlock
from smasense.live.markers import LimbMarkers, Markers
from smasense.live.ring import SampleRing
from smasense.rig.base import Rig, RigError
from smasense.safety import nominal_problem
from smasense.storage import Storage
from smasense.storage.recorder import Recorder

log = logging.getLogger(__name__)

MANUAL_KINDS = ("manual", "contact_test")   # runs during which the operator commands the output
MAX_SUMMARY_FIRINGS = 500                   # reflex firings listed in a run's summary (all are annotated)


@dataclass
class ActiveRun:
    id: int
    kind: str
    params: dict
    t0: float | None = None            # rig time of the run's first tick
    idx: int = 0
    end: EndRequest = field(default_factory=EndRequest)   # how it is to end: the first request wins
    ended: threading.Event = field(default_factory=threading.Event)
    plan: Plan | None = None            # None: the operator's manual voltage
    supervisors: dict[str, Supervisor] | None = None   # the run's own, by actuator; None: the session's active ones
    last_progress_t: float = -1e9
    last_t: float = 0.0                 # run time of its last recorded sample
    markers: Markers | LimbMarkers = field(default_factory=Markers)
    angle: str = "theta"                # the column its controller reads (theta_source: camera, bend, estimate)
    reflex_firings: list[dict] = field(default_factory=list)   # measured firings of the contact reflex
    reflex_count: int = 0


@dataclass
class ActiveSupervisor:
    """The loop's supervisor outside runs that bring their own: a thermal model, T_max and gamma."""

    supervisor: Supervisor
    thermal_model_id: int

    def describe(self) -> dict:
        return {"thermal_model_id": self.thermal_model_id, **self.supervisor.describe()}


def start_notice(kind: str, dropped_V: float, planned: bool) -> str | None:
    """What a run start did to the output, said where it happens (the response of the start)."""
    was = f"the manual voltage ({dropped_V:.2f} V) was reset to the current floor: " if dropped_V > 0 else ""
    if planned:
        return f"{was}the run's plan commands the output" if was else None
    return (f"{was or 'the output starts at the current floor: '}nothing set before a run carries into it; set the "
            f"voltage now (POST /api/rig/output) to record it in this {kind} run")


class Session:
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
        self.multi = not layout.single              # several actuators: responses name each one
        self.actuators = [a.name for a in layout.actuators]
        # one tick for any layout: every check per actuator, a fault on one floors all (control.tick)
        self.control = ControlTick(self.description, trip or HardTrip(), current_floor_A)
        self.manual_V: dict[str, float] = self._no_output()       # the operator's command, per actuator
        self.estimator = live_estimator(storage, layout)
        self.reflexes: dict[str, ReflexArm] = {}    # armed contact reflexes by limb (POST /api/reflex)
        self._retired: list[tuple[str, ReflexArm]] = []   # disarmed or replaced: their firings still to report
        self.supervisors: dict[str, ActiveSupervisor] = {}       # each actuator's active supervisor
        self.limiting = False                       # the last tick's command was lowered by a supervisor
        self._limited: tuple[str, ...] = ()         # the actuators whose supervisor lowered it
        self.interlock = Interlock(broadcaster)     # fault, rig lost, output off, the emergency stop
        self.last_sample: Sample | None = None
        self.ticks = 0
        self.overruns = 0
        self.loop_errors = 0                        # ticks that raised (made safe, run aborted)
        # the gap between two commands beyond which the held output is a fault (a tick overran)
        self.overrun_limit_s = max(overrun_limit_s, 3 * self.period)
        self._last_command_t: float | None = None
        self._run: ActiveRun | None = None
        self._closing: dict[int, ActiveRun] = {}    # ended runs whose record is still being finalised
        self._lock = threading.Lock()               # guards _run/_starting/_closing; never held over I/O
        self._starting = False                      # a run's record is being written
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t_session0: float | None = None
        self._wall_ticks: deque[float] = deque(maxlen=200)
        self.cpu_fraction = 0.0
        self.watchdog = Watchdog(watchdog_s, self._watchdog_fired)
        self.recent = SampleRing(
            max(2, min(int(recent_s * rate_hz), 5_000_000)), layout.columns()
        )  # GET /api/stream/history

    # --- lifecycle ----------------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="smasense-loop", daemon=True)
        self._thread.start()
        self.watchdog.start()

    def close(self, reason: str = "server shut down") -> None:
        """Stop cleanly: the run ends ``stopped``, every sample is written, the output is off."""
        run = self._run
        if run is not None:
            run.end.request(RunStatus.STOPPED, reason)
        self._stop.set()
        self.watchdog.stop()
        if self._thread:
            self._thread.join(timeout=2)
        if run is not None and not run.ended.is_set() and run.id not in self._closing:
            self._end_run_if_requested(run)      # the loop stopped first: finish it behind its samples
        self.recorder.close()
        try:
            self.rig.apply(0.0)
        except Exception:
            log.exception("could not switch the output off at shutdown")
        self.rig.close()

    # --- the interlock's state, read where the session was read before ----------------------------
    @property
    def fault(self) -> str | None:
        return self.interlock.fault

    @property
    def rig_lost(self) -> bool:
        return self.interlock.rig_lost

    @property
    def output_off(self) -> bool:
        return self.interlock.output_off

    # --- requests (any thread) ----------------------------------------------------------------
    def _no_output(self) -> dict[str, float]:
        return dict.fromkeys(self.actuators, 0.0)

    @property
    def trip_C(self) -> float:
        """The hard trip's temperature (every actuator's), degC."""
        return self.control.trip.trip_C

    @property
    def supervisor(self) -> ActiveSupervisor | None:
        """A rig of one actuator: its active supervisor (several: see ``supervisors``)."""
        return None if self.multi else self.supervisors.get(self.actuators[0])

    def squeeze(self, per_actuator: dict[str, float]) -> float | dict[str, float]:
        """A value per actuator as responses give it: the number itself on a rig of one actuator."""
        return per_actuator[self.actuators[0]] if not self.multi else per_actuator

    def command_voltage(self, voltage_V: float | dict[str, float]) -> float | dict[str, float]:
        """The operator's output: one voltage (one actuator), or a voltage per named actuator (the
        others keep their command). Checked whole before anything changes; returns the command in
        force, squeezed (:meth:`squeeze`)."""
        d = self.description
        if isinstance(voltage_V, dict):
            if not voltage_V:
                raise CommandRejected(f"name at least one actuator and its voltage ({self.actuators})")
            if not self.multi and set(voltage_V) - {self.actuators[0]}:
                raise CommandRejected(f"this rig has one actuator ({self.actuators[0]}): give one voltage")
            wanted = voltage_V
        elif self.multi:
            raise CommandRejected(f"this rig has {len(self.actuators)} actuators: give a voltage per name, "
                                  f"{{\"voltage\": {{\"{self.actuators[0]}\": 1.5}}}} ({self.actuators})")
        else:
            wanted = {self.actuators[0]: voltage_V}
        for name, v in wanted.items():
            if name not in self.actuators:
                raise CommandRejected(f"no actuator {name!r}; this rig has {self.actuators}")
            if not isinstance(v, (int, float)) or not math.isfinite(v) or not d.V_min_V <= v <= d.V_max_V:
                raise CommandRejected(f"{name}: voltage must be within the rig's limits {d.V_min_V}..{d.V_max_V} V")
        run = self._run
        if run is not None and run.kind not in MANUAL_KINDS:
            raise ControlConflict(f"run {run.id} ({run.kind}) commands the rig; stop it first")
        self.manual_V = {**self.manual_V, **{k: float(v) for k, v in wanted.items()}}
        self.interlock.operator_acts()
        return self.squeeze(self.manual_V)

    def set_supervisor(self, active: ActiveSupervisor | None, actuator: str | None = None) -> None:
        """Make ``active`` the loop's supervisor (None releases it) of ``actuator`` (on a rig of one
        actuator, that one by default); takes effect at the next tick."""
        if actuator is None:
            if self.multi:
                raise CommandRejected(f"this rig has {len(self.actuators)} actuators: name the one to supervise")
            actuator = self.actuators[0]
        if actuator not in self.actuators:
            raise CommandRejected(f"no actuator {actuator!r}; this rig has {self.actuators}")
        if active is None:
            self.supervisors = {k: v for k, v in self.supervisors.items() if k != actuator}
        else:
            self.supervisors = {**self.supervisors, actuator: active}

    def check_estimator_change(self, kind: str) -> None:
        """Refuse (ControlConflict) to activate a model of ``kind`` that would change what the active run's
        controller reads: a pose model while the run steers on ``theta_hat`` (the run records the pose
        model it started with, and a swap would make that record false)."""
        run = self._run
        if kind == "pose" and run is not None and run.angle == "theta_hat":
            raise ControlConflict(f"run {run.id} ({run.kind}) is controlled on theta_hat from the active pose model; "
                                  "stop it before activating another pose model")

    def arm_reflex(self, reflex: Reflex) -> dict:
        """Arm (or re-arm with a new limit) the contact reflex of ``reflex.limb``; from the next tick."""
        layout = self.description.layout
        if reflex.limb not in [limb.name for limb in layout.limbs]:
            raise CommandRejected(f"no limb {reflex.limb!r}; this rig has {[limb.name for limb in layout.limbs]}")
        arm = ReflexArm(reflex, {b: layout.column(b, reflex.limb) for b in ("F_hat", "F_ext")})
        with self._lock:
            old = self.reflexes.get(reflex.limb)
            if old is not None:
                self._retired = [*self._retired, (reflex.limb, old)]
            self.reflexes = {**self.reflexes, reflex.limb: arm}
        return self.reflex_state()

    def release_reflex(self, limb: str | None = None) -> dict:
        """Disarm one limb's reflex (None: every limb's); a cut limb is heated again from the next tick.
        Its firings, an open one included, are still annotated on their runs by the loop."""
        with self._lock:
            gone = [(k, v) for k, v in self.reflexes.items() if limb is None or k == limb]
            self._retired = [*self._retired, *gone]
            self.reflexes = {k: v for k, v in self.reflexes.items() if (k, v) not in gone}
        return self.reflex_state()

    def _take_retired(self) -> list[tuple[str, ReflexArm]]:
        """The loop's hand-over of disarmed reflexes: each closed (its open firing ended) once."""
        with self._lock:
            retired, self._retired = self._retired, []
        for _, arm in retired:
            arm.close()
        return retired

    def reflex_state(self) -> dict:
        return {"armed": {limb: arm.public() for limb, arm in self.reflexes.items()},
                "limbs": [limb.name for limb in self.description.layout.limbs]}

    def _reflex_cut(self, reflexes: dict[str, ReflexArm], t_s: float):
        """The tick's ``cut`` callable: each armed limb's decision on this tick's sample."""
        if not reflexes:
            return None
        return lambda sample: tuple(limb for limb, arm in reflexes.items() if arm.cut(t_s, sample))

    def emergency_stop(self, reason: str = "emergency stop", timeout_s: float = 0.9) -> dict:
        """Output to the floor and the run aborted. Returns once the loop has commanded the floor
        (``safe``) or declared the rig lost, or after ``timeout_s`` (``safe`` false)."""
        deadline = time.monotonic() + timeout_s
        self.manual_V = self._no_output()
        run = self._run
        if run is not None:
            run.end.request(RunStatus.ABORTED, reason)
        self.interlock.request_stop()
        safe = self.interlock.wait_stop(deadline - time.monotonic())
        if run is not None:
            run.ended.wait(timeout=max(0.0, deadline - time.monotonic()))
        return {"aborted_run_id": run.id if run else None, "reason": reason, "safe": safe,
                "rig_lost": self.rig_lost}

    def start_run(self, kind: str, params: dict, *, plan: Plan | None = None,
                  supervisors: dict[str, Supervisor] | None = None, units: dict | None = None,
                  **record_fields) -> dict:
        """Record a run; with a ``plan`` the run commands the rig, else the operator does. ``supervisors``:
        the run's own, by actuator (None: the session's active ones). The manual voltage goes to the
        floor: nothing typed before the run carries into it.

        The record is written with no lock held (the loop takes the same lock to end a run); a second
        start meanwhile is refused as a conflict."""
        with self._lock:
            if self._run is not None:
                raise RunConflict(f"run {self._run.id} is {self._run.kind} and still running")
            if self._starting:
                raise RunConflict("another run is being started")
            self._starting = True
        try:
            record_fields.setdefault("estimator", self.estimator.describe())
            if supervisors is None and self.supervisors:
                active = {k: v.describe() for k, v in self.supervisors.items()}
                record_fields.setdefault(
                    "thermal_model", {"actuators": active} if self.multi else active[self.actuators[0]]
                )
            if self.multi:
                layout = self.description.layout
                record_fields.setdefault("columns", layout.columns())
                units = units or layout.units()
            record = self.storage.create_run(kind, params, self.rig_info(), session_id=self.id, rig_id=self.rig_id,
                                             units=units or dict(UNITS), **record_fields)
            with self._lock:
                dropped, self.manual_V = self.manual_V, self._no_output()
                dropped_V = max(dropped.values(), default=0.0)
                self.interlock.operator_acts()
                self._run = ActiveRun(record["id"], kind, params, plan=plan, supervisors=supervisors,
                                      markers=Markers.for_layout(self.description.layout),
                                      angle=ANGLE_COLUMN[params.get("theta_source") or "camera"])
            return record | {"notice": start_notice(kind, dropped_V, plan is not None)}
        finally:
            with self._lock:
                self._starting = False

    def live(self, record: dict) -> dict:
        """A stored run record with, while the loop records it, its live sample count and elapsed run
        time (the database's count is written when the run ends)."""
        run = self._run
        if run is None or run.id != record["id"]:
            return record
        return record | {"n_samples": run.idx, "elapsed_s": run.last_t if run.t0 is not None else 0.0}

    def stop_run(self, run_id: int, *, status: RunStatus = RunStatus.STOPPED, reason: str = "stopped by user",
                 timeout_s: float = 0.9) -> dict:
        """Ask the loop to end the run; returns its record once it has ended, or after ``timeout_s``."""
        run = self._run
        if run is None or run.id != run_id:
            run = self._closing.get(run_id)
            if run is None:
                return self.storage.get_run(run_id)   # raises RunNotFound; a finished run is returned as is
        run.end.request(status, reason)
        if not run.ended.wait(timeout=timeout_s):
            log.warning("run %d not yet closed after %.1f s; it closes in the background", run_id, timeout_s)
        return self.storage.get_run(run_id)

    def wait_run_closed(self, run_id: int, timeout_s: float | None = None) -> bool:
        """Block until run ``run_id`` has ended and its record is final (samples written, status set)."""
        run = self._run
        if run is None or run.id != run_id:
            run = self._closing.get(run_id)
        return True if run is None else run.ended.wait(timeout_s)

    @property
    def tick_errors(self) -> int:
        """Ticks that raised, plus ticks whose live estimate failed."""
        return self.loop_errors + self.control.estimator_errors

    @property
    def active_run(self) -> ActiveRun | None:
        return self._run

    def rig_info(self) -> dict:
        d = self.description
        return {"kind": d.kind, "name": d.name, "V_min_V": d.V_min_V, "V_max_V": d.V_max_V,
                "has_force_plate": d.has_force_plate, "has_bend": d.has_bend, "layout": d.layout.public(), **d.details}

    def state(self) -> dict:
        run = self._run
        sup = self.supervisor
        return {
            "session_id": self.id,
            "rig_id": self.rig_id,
            "rig": self.rig_info(),
            "layout": self.description.layout.public(),
            "rate_hz": self.rate_hz,
            "achieved_rate_hz": self.achieved_rate_hz(),
            "cpu_fraction": self.cpu_fraction,
            "ticks": self.ticks,
            "overruns": self.overruns,
            "tick_errors": self.tick_errors,
            "manual_V": self.squeeze(self.manual_V),
            "fault": self.interlock.fault,
            "estimator": self.estimator.describe(),
            "supervisor": {
                "active": sup.describe() if sup else None,
                "limiting": self.limiting,
                "run": self._describe_run_supervisor(run),
            },
            "safety": {
                "output": self.interlock.state.value,
                "rig_lost": self.interlock.rig_lost,
                "output_off": self.interlock.output_off,
                "faults": self.interlock.faults_seen,
                "blind_ticks": self.control.blind_ticks,
                "watchdog_trips": self.watchdog.trips,
                "watchdog_s": self.watchdog.limit_s,
                "overrun_limit_s": self.overrun_limit_s,
            },
            "run": self._run_state(run),
            "reflex": self.reflex_state(),
            "last_sample": self.last_sample,
            "columns": list(self.description.layout.columns()),
            "units": self.description.layout.units(),
            "contact_levels": list(CONTACT_LEVELS),
            "recorder": {
                "written": self.recorder.written,
                "dropped": self.recorder.dropped,
                "errors": self.recorder.errors,
                "backlog": self.recorder.backlog,
                "max_backlog": self.recorder.max_backlog,
                "storage_waits": self.recorder.waits,
            },
        }

    def _describe_run_supervisor(self, run: ActiveRun | None):
        if run is None or not run.supervisors or self.multi:
            return None                  # several: one per actuator, GET /api/rig gives them under "actuators"
        return run.supervisors[self.actuators[0]].describe()

    def actuator_states(self) -> list[dict]:
        """Each actuator's supervisor and safety (GET /api/rig on a rig with several actuators)."""
        run = self._run
        run_sup = run.supervisors if run is not None and run.supervisors else {}
        limited = set(self._limited)
        out = []
        for a in self.description.layout.actuators:
            step = self.control.steps[a.name]
            active = self.supervisors.get(a.name)
            out.append({"name": a.name, "limb": a.limb, "side": a.side,
                        "manual_V": self.manual_V.get(a.name, 0.0),
                        "supervisor": {"active": active.describe() if active else None,
                                       "run": run_sup[a.name].describe() if run_sup.get(a.name) else None,
                                       "limiting": a.name in limited},
                        "T": step.last_T[0] if step.last_T else None, "R": step.last_R, "floor_V": step.floor_V,
                        "blind_ticks": step.blind_ticks})
        return out

    def _run_state(self, run: ActiveRun | None) -> dict | None:
        if run is None:
            return None
        out = {
            "id": run.id,
            "kind": run.kind,
            "n_samples": run.idx,
            "theta_source": run.params.get("theta_source") or "camera",
        }
        if run.plan is not None and run.t0 is not None and self.last_sample is not None:
            out["progress"] = run.plan.progress(self.last_sample.get("t") or 0.0)
        return out

    def achieved_rate_hz(self) -> float | None:
        ticks = self._wall_ticks
        if len(ticks) < 2 or ticks[-1] == ticks[0]:
            return None
        return (len(ticks) - 1) / (ticks[-1] - ticks[0])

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
            run = self._run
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
        self.manual_V = self._no_output()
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
        self._abort(self._run, reason)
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
            self.manual_V = self._no_output()
        acquired = time.time()
        t_rig = reading.t_s
        gap = None if self._last_command_t is None else t_rig - self._last_command_t
        overrun = (f"tick overran: {gap:.3f} s since the last command (limit {self.overrun_limit_s:.3f} s)"
                   if gap is not None and gap > self.overrun_limit_s else None)
        estop = self.interlock.stop_requested
        if run is not None and run.t0 is None and not run.end:
            run.t0 = t_rig
            self.broadcaster.event("run_started", run_id=run.id, kind=run.kind, params=run.params)
            self._annotate(run, {"t": 0.0, "kind": "run_start", "text": f"{run.kind} run started"})
        # the run this tick records (started, not ending), and the tick's time on its clock
        rec = run if run is not None and run.t0 is not None and not run.end else None
        t_run = t_rig - rec.t0 if rec is not None and rec.t0 is not None else None
        hold = estop or overrun is not None
        plan = rec.plan if rec is not None else None
        angle = rec.angle if rec is not None and plan is not None else "theta"
        reflexes = self.reflexes
        t_mark = t_run if t_run is not None else t_rig - (self._t_session0 or 0.0)
        cut = self._reflex_cut(reflexes, t_mark)
        supervisors = (rec.supervisors if rec is not None and rec.supervisors is not None
                       else {k: v.supervisor for k, v in self.supervisors.items()})
        tick = self.control.tick(reading, t_run_s=t_run, plan=plan, manual_V=self.manual_V, supervisors=supervisors,
                                 estimator=self.estimator, hold=hold, off=self.interlock.output_off, angle=angle,
                                 cut=cut)
        self._limited = tick.limited
        sample, u = tick.sample, tick.u
        if tick.tripped:                             # over-temperature: 0 V from this tick, and off it stays
            self.interlock.trip(tick.fault or "over-temperature")
        if tick.limiting != self.limiting:           # a marker for the page (and issue 12's annotations)
            self.limiting = tick.limiting
            self.broadcaster.event("supervisor", limiting=tick.limiting, run_id=rec.id if rec is not None else None)
        fault = tick.fault or overrun
        if fault is not None or estop:
            self.manual_V = self._no_output()
        try:
            self.rig.apply(u)
            self._last_command_t = t_rig
        except RigError as exc:
            self._make_safe(run, f"rig: {exc}", lost=exc)
            return
        applied = time.time()
        self.interlock.report(fault)
        retired = self._take_retired() if self._retired else []
        if reflexes:
            self._reflex_bookkeeping(list(reflexes.items()), rec, applied - acquired)
        for limb, arm in retired:                 # whatever the loop did not report above: on its run now
            for rid in {f.run_id for f in arm.firings if not f.reported and f.run_id is not None}:
                target = run if run is not None and run.id == rid else self._closing.get(rid)
                if target is not None:
                    for firing in arm.take_for_run(rid):
                        self._record_firing(target, limb, firing)

        if rec is not None and t_run is not None:
            t = sample["t"] = round(t_run, 9)
            self.recorder.submit(rec.id, rec.idx, sample)
            rec.idx += 1
            rec.last_t = t
            for marker in rec.markers.observe(t, sample, limiting=tick.limiting, fault=fault):
                self._annotate(rec, marker)
            self.broadcaster.publish(rec.id, sample, acquired)
            if rec.plan is not None:
                if t_run - rec.last_progress_t >= 1.0:
                    rec.last_progress_t = t_run
                    self.broadcaster.event("progress", run_id=rec.id, **rec.plan.progress(t_run))
                if rec.plan.done(t_run):
                    rec.end.request(RunStatus.COMPLETED, "plan finished")
        else:
            sample["t"] = round(t_rig - (self._t_session0 or 0.0), 9)
            self.broadcaster.publish(None, sample, acquired)
        self.recent.append(round(t_rig - (self._t_session0 or 0.0), 9), rec.id if rec is not None else None, sample)
        if fault is not None and run is not None:
            run.end.request(RunStatus.ABORTED, fault)      # after recording the tick that faulted
        self.last_sample = sample
        self._end_run_if_requested(run)
        self.interlock.acknowledge_stop()

    def _reflex_bookkeeping(self, reflexes: list[tuple[str, ReflexArm]], run: ActiveRun | None, cut_s: float) -> None:
        """A firing on this tick gets its cut latency (reading to the floored command's return) and an
        event; a firing whose fall has been measured gets its annotation on the run it happened in."""
        for limb, arm in reflexes:
            last = arm.firings[-1] if arm.firings else None
            if last is not None and last.cut_latency_s is None:
                last.cut_latency_s, last.run_id = cut_s, run.id if run else None
                self.broadcaster.event("reflex", limb=limb, fired=True, t=last.t_s, F_hat_N=last.F_hat_N,
                                       limit_N=arm.reflex.limit_N, run_id=run.id if run else None)
            for firing in arm.take_completed():
                if run is not None and firing.run_id == run.id:
                    self._record_firing(run, limb, firing)

    def _record_firing(self, run: ActiveRun, limb: str, firing) -> None:
        """A firing's annotation on its run, and its line in the run's summary (the first
        ``MAX_SUMMARY_FIRINGS``; the rest are counted)."""
        self._annotate(run, {"t": firing.t_s, "t_end": firing.released_t_s, "kind": "reflex",
                             "text": firing.text(f"{limb}: " if self.multi else "")})
        run.reflex_count += 1
        if len(run.reflex_firings) < MAX_SUMMARY_FIRINGS:
            run.reflex_firings.append({"limb": limb, **firing.public()})

    def _end_run_if_requested(self, run: ActiveRun | None) -> None:
        asked = run.end.value if run is not None else None
        if run is None or asked is None or run.id in self._closing:
            return
        with self._lock:
            self._closing[run.id] = run
            if self._run is run:
                self._run = None
            self.manual_V = self._no_output()
        status, reason = asked
        for limb, arm in [*self.reflexes.items(), *self._take_retired()]:   # firings still being measured:
            for firing in arm.take_for_run(run.id):                          # as far as they got
                self._record_firing(run, limb, firing)
        self.broadcaster.event("run_ended", run_id=run.id, status=status.value, reason=reason, n_samples=run.idx)
        if run.t0 is not None:
            self._annotate(run, {"t": run.last_t, "kind": "run_end", "text": f"{status.value}: {reason}"})
        self.recorder.call(lambda: self._finish(run, status, reason))

    def _annotate(self, run: ActiveRun, marker: dict) -> None:
        """An automatic marker: to viewers now, to the database behind the run's samples."""
        self.broadcaster.event("annotation", run_id=run.id, **marker)
        self.recorder.call(lambda: self.storage.add_annotations(run.id, [marker]))

    def _finish(self, run: ActiveRun, status: RunStatus, reason: str) -> None:
        summary: dict = {}
        if isinstance(run.plan, Summarised):
            summary.update(run.plan.summary())
        if run.reflex_firings:
            summary["reflex_firings"] = run.reflex_firings
            summary["reflex_firings_total"] = run.reflex_count
        try:
            self.storage.finish_run(run.id, status, reason, summary=summary or None)
        except Exception:
            log.exception("could not close run %d", run.id)
        finally:
            run.ended.set()
            self._closing.pop(run.id, None)
