"""The session owns one rig: the fixed-rate control loop, safety, and the run lifecycle.

The loop runs on its own thread. It never waits on the web server or the database: samples leave
through the recorder's queue (batched writes) and the broadcaster (per-viewer, drop-oldest).
Requests from the API only set fields the loop reads at its next tick.
"""

from __future__ import annotations

import logging
import math
import threading
import time
import uuid
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from .columns import COLUMNS, UNITS, Sample
from .control.step import ControlStep
from .control.supervisor import Supervisor
from .control.trip import HardTrip
from .estimation.live import LiveEstimator
from .rig.base import Rig, RigError
from .storage import Storage
from .storage.recorder import Recorder
from .streaming import Broadcaster

log = logging.getLogger(__name__)

MANUAL_KINDS = ("manual", "contact_test")   # runs during which the operator commands the output


class RunConflict(RuntimeError):
    """Another run is active (HTTP 409)."""


class ControlConflict(RuntimeError):
    """A run commands the rig; manual output is refused (HTTP 409)."""


class CommandRejected(ValueError):
    """A command outside the rig's limits (HTTP 422)."""


@dataclass
class ActiveRun:
    id: int
    kind: str
    params: dict
    t0: float | None = None            # rig time of the run's first tick
    idx: int = 0
    end: tuple[str, str] | None = None  # (status, reason) requested
    ended: threading.Event = field(default_factory=threading.Event)
    plan: Any = None                    # a control.plans plan; None: the operator's manual voltage
    supervisor: Supervisor | None = None
    last_progress_t: float = -1e9


class Session:
    def __init__(self, rig: Rig, storage: Storage, broadcaster: Broadcaster, *, rate_hz: float = 20.0,
                 trip: HardTrip | None = None, current_floor_A: float = 0.2, rig_id: str = "default") -> None:
        self.id = uuid.uuid4().hex[:12]
        self.rig_id = rig_id
        self.rig = rig
        self.storage = storage
        self.broadcaster = broadcaster
        self.recorder = Recorder(storage)
        self.rate_hz = rate_hz
        self.period = 1.0 / rate_hz
        self.description = rig.describe()
        self.step = ControlStep(self.description, trip or HardTrip(), current_floor_A)
        self.manual_V = 0.0
        self.estimator = LiveEstimator.from_active(storage.active_models())
        self.fault: str | None = None
        self.last_sample: Sample | None = None
        self.ticks = 0
        self.overruns = 0
        self.loop_errors = 0                        # ticks that raised (the loop went on)
        self._run: ActiveRun | None = None
        self._closing: dict[int, ActiveRun] = {}    # ended runs whose record is still being finalised
        self._lock = threading.Lock()
        self._estop = threading.Event()
        self._estop_done = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t_session0: float | None = None
        self._wall_ticks: deque[float] = deque(maxlen=200)
        self._cpu0 = (0.0, 0.0)
        self.cpu_fraction = 0.0

    # --- lifecycle ----------------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="smasense-loop", daemon=True)
        self._thread.start()

    def close(self) -> None:
        run = self._run
        if run is not None:
            run.end = ("interrupted", "server shut down during the run")
        self._stop.set()
        if self._thread:
            self._thread.join(timeout=5)
        if run is not None and not run.ended.is_set():
            self._finish(run, *run.end)
        self.recorder.close()
        try:
            self.rig.apply(0.0)
        except Exception:
            pass
        self.rig.close()

    # --- requests (any thread) ----------------------------------------------------------------
    def command_voltage(self, voltage_V: float) -> float:
        d = self.description
        if not math.isfinite(voltage_V) or not d.V_min_V <= voltage_V <= d.V_max_V:
            raise CommandRejected(f"voltage must be within the rig's limits {d.V_min_V}..{d.V_max_V} V")
        run = self._run
        if run is not None and run.kind not in MANUAL_KINDS:
            raise ControlConflict(f"run {run.id} ({run.kind}) commands the rig; stop it first")
        self.manual_V = float(voltage_V)
        return self.manual_V

    def emergency_stop(self, reason: str = "emergency stop") -> dict:
        self.manual_V = 0.0
        run = self._run
        if run is not None:
            run.end = ("aborted", reason)
        self._estop_done.clear()
        self._estop.set()
        self._estop_done.wait(timeout=max(1.0, 5 * self.period))
        if run is not None:
            run.ended.wait(timeout=10)
        return {"aborted_run_id": run.id if run else None, "reason": reason}

    def start_run(self, kind: str, params: dict, *, plan: Any = None, supervisor: Supervisor | None = None,
                  units: dict | None = None, **record_fields) -> dict:
        """Record a run; with a ``plan`` the run commands the rig, else the operator does."""
        with self._lock:
            if self._run is not None:
                raise RunConflict(f"run {self._run.id} is {self._run.kind} and still running")
            record_fields.setdefault("estimator", self.estimator.describe())
            record = self.storage.create_run(kind, params, self.rig_info(), session_id=self.id, rig_id=self.rig_id,
                                             units=units or dict(UNITS), **record_fields)
            self._run = ActiveRun(record["id"], kind, params, plan=plan, supervisor=supervisor)
            return record

    def stop_run(self, run_id: int, *, status: str = "stopped", reason: str = "stopped by user") -> dict:
        run = self._run
        if run is None or run.id != run_id:
            return self.storage.get_run(run_id)   # raises RunNotFound; a finished run is returned as is
        run.end = (status, reason)
        if not run.ended.wait(timeout=max(10.0, 20 * self.period)):
            log.warning("run %d did not end within the timeout", run_id)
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
        return self.loop_errors + self.step.estimator_errors

    @property
    def active_run(self) -> ActiveRun | None:
        return self._run

    def rig_info(self) -> dict:
        d = self.description
        return {"kind": d.kind, "name": d.name, "V_min_V": d.V_min_V, "V_max_V": d.V_max_V,
                "has_force_plate": d.has_force_plate, **d.details}

    def state(self) -> dict:
        run = self._run
        return {
            "session_id": self.id, "rig_id": self.rig_id, "rig": self.rig_info(), "rate_hz": self.rate_hz,
            "achieved_rate_hz": self.achieved_rate_hz(), "cpu_fraction": self.cpu_fraction,
            "ticks": self.ticks, "overruns": self.overruns, "tick_errors": self.tick_errors,
            "manual_V": self.manual_V, "fault": self.fault, "estimator": self.estimator.describe(),
            "run": self._run_state(run),
            "last_sample": self.last_sample, "columns": list(COLUMNS), "units": UNITS,
            "recorder": {"written": self.recorder.written, "dropped": self.recorder.dropped,
                         "errors": self.recorder.errors},
        }

    def _run_state(self, run: ActiveRun | None) -> dict | None:
        if run is None:
            return None
        out = {"id": run.id, "kind": run.kind, "n_samples": run.idx}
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
        t_start = clock.now()
        self._t_session0 = t_start
        k = 0
        cpu_wall = (time.thread_time(), time.monotonic())
        while not self._stop.is_set():
            t_k = t_start + k * self.period
            clock.sleep_until(t_k)
            now = clock.now()
            if now - t_k > 2 * self.period:   # hardware fell behind: skip, do not burst
                missed = int((now - t_k) / self.period)
                self.overruns += missed
                k += missed
            try:
                self._tick()
            except Exception:
                self.loop_errors += 1
                log.exception("control tick failed")
            self.ticks += 1
            self._wall_ticks.append(time.monotonic())
            if self.ticks % 50 == 0:
                cpu, wall = time.thread_time(), time.monotonic()
                if wall > cpu_wall[1]:
                    self.cpu_fraction = (cpu - cpu_wall[0]) / (wall - cpu_wall[1])
                cpu_wall = (cpu, wall)
            k += 1
        self._floor_output()

    def _floor_output(self) -> None:
        try:
            self.rig.apply(self.step.floor_V)
        except Exception:
            log.exception("could not set the output to the floor")

    def _set_fault(self, reason: str | None) -> None:
        if reason != self.fault:
            self.fault = reason
            if reason:
                log.warning("fault: %s", reason)
                self.broadcaster.event("fault", reason=reason)
            else:
                self.broadcaster.event("fault_cleared")

    def _tick(self) -> None:
        run = self._run
        try:
            reading = self.rig.read()
            acquired = time.time()
        except RigError as exc:
            self._set_fault(f"rig: {exc}")
            if run is not None and run.end is None:
                run.end = ("aborted", f"rig fault: {exc}")
            self._end_run_if_requested(run)
            self._estop_ack()
            return
        t_rig = reading.t_s
        estop = self._estop.is_set()
        if run is not None and run.t0 is None and run.end is None:
            run.t0 = t_rig
            self.broadcaster.event("run_started", run_id=run.id, kind=run.kind, params=run.params)
        recording = run is not None and run.t0 is not None and run.end is None
        t_run = t_rig - run.t0 if recording else None
        sample, u, trip = self.step.tick(reading, t_run_s=t_run, plan=run.plan if recording else None,
                                         manual_V=self.manual_V, supervisor=run.supervisor if recording else None,
                                         estimator=self.estimator, hold=estop)
        if trip is not None or estop:
            self.manual_V = 0.0
        self._set_fault(trip)
        try:
            self.rig.apply(u)
        except (RigError, ValueError) as exc:
            self._set_fault(f"rig: {exc}")

        if recording:
            sample["t"] = round(t_run, 9)
            self.recorder.submit(run.id, run.idx, sample)
            run.idx += 1
            self.broadcaster.publish(run.id, sample, acquired)
            if run.plan is not None:
                if t_run - run.last_progress_t >= 1.0:
                    run.last_progress_t = t_run
                    self.broadcaster.event("progress", run_id=run.id, **run.plan.progress(t_run))
                if run.plan.done(t_run) and run.end is None:
                    run.end = ("completed", "plan finished")
        else:
            sample["t"] = round(t_rig - (self._t_session0 or 0.0), 9)
            self.broadcaster.publish(None, sample, acquired)
        if trip is not None and run is not None and run.end is None:
            run.end = ("aborted", f"hard trip: {trip}")    # after recording the tick that tripped
        self.last_sample = sample
        self._end_run_if_requested(run)
        self._estop_ack()

    def _estop_ack(self) -> None:
        if self._estop.is_set():
            self._estop.clear()
            self._estop_done.set()

    def _end_run_if_requested(self, run: ActiveRun | None) -> None:
        if run is None or run.end is None:
            return
        with self._lock:
            self._closing[run.id] = run
            self._run = None
        status, reason = run.end
        self.broadcaster.event("run_ended", run_id=run.id, status=status, reason=reason, n_samples=run.idx)
        self.recorder.call(lambda: self._finish(run, status, reason))

    def _finish(self, run: ActiveRun, status: str, reason: str) -> None:
        try:
            self.storage.finish_run(run.id, status, reason)
        except Exception:
            log.exception("could not close run %d", run.id)
        finally:
            run.ended.set()
            self._closing.pop(run.id, None)
