"""The run lifecycle of a session: a run's record written before the loop records it, its end asked for by
anyone and carried out by the loop, its record finished behind its samples.

Requests come from any thread; the loop reads :attr:`Runs.active` at each tick and ends a run with
:meth:`Runs.end_if_requested`. The lock guards only which run is active (and which are closing); it
is never held over I/O.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field
from typing import Callable

from smasense import limits
from smasense.control.plans import Plan, Summarised
from smasense.control.supervisor import Supervisor
from smasense.errors import RunConflict
from smasense.lifecycle import EndRequest, RunStatus
from smasense.live.broadcast import Broadcaster
from smasense.live.markers import LimbMarkers, Markers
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

    def record_firing(self, limb: str, firing, label: str) -> dict:
        """A reflex firing's line in the run's summary (the first ``MAX_SUMMARY_FIRINGS``; the rest are
        counted); returns its annotation (``label`` prefixes its text)."""
        self.reflex_count += 1
        if len(self.reflex_firings) < MAX_SUMMARY_FIRINGS:
            self.reflex_firings.append({"limb": limb, **firing.public()})
        return {"t": firing.t_s, "t_end": firing.released_t_s, "kind": "reflex", "text": firing.text(label)}


def start_notice(kind: str, dropped_V: float, planned: bool) -> str | None:
    """What a run start did to the output, said where it happens (the response of the start)."""
    was = f"the manual voltage ({dropped_V:.2f} V) was reset to the current floor: " if dropped_V > 0 else ""
    if planned:
        return f"{was}the run's plan commands the output" if was else None
    return (f"{was or 'the output starts at the current floor: '}nothing set before a run carries into it; set the "
            f"voltage now (POST /api/rig/output) to record it in this {kind} run")


class Runs:
    """Which run is active, which are closing, and how each is started, stopped and finished."""

    def __init__(self, storage: Storage, recorder: Recorder, broadcaster: Broadcaster) -> None:
        self.storage, self.recorder, self.broadcaster = storage, recorder, broadcaster
        self.lock = threading.Lock()               # guards active/_starting/_closing; never held over I/O
        self._active: ActiveRun | None = None
        self._closing: dict[int, ActiveRun] = {}    # ended runs whose record is still being finalised
        self._starting = False                      # a run's record is being written

    @property
    def active(self) -> ActiveRun | None:
        return self._active

    def find(self, run_id: int) -> ActiveRun | None:
        """Run ``run_id`` while the session holds it (active, or ended and its record not yet final)."""
        run = self._active
        return run if run is not None and run.id == run_id else self._closing.get(run_id)

    def start(self, create: Callable[[], dict], activate: Callable[[dict], ActiveRun]) -> dict:
        """Write a run's record (``create``, with no lock held: the loop takes the same lock to end a run),
        then make ``activate(record)``'s run the active one, under the lock. A second start meanwhile is
        refused as a conflict, as is a start while a run is active."""
        with self.lock:
            if self._active is not None:
                raise RunConflict(f"run {self._active.id} is {self._active.kind} and still running")
            if self._starting:
                raise RunConflict("another run is being started")
            self._starting = True
        try:
            record = create()
            with self.lock:
                self._active = activate(record)
            return record
        finally:
            with self.lock:
                self._starting = False

    def live(self, record: dict) -> dict:
        """A stored run record with, while the loop records it, its live sample count and elapsed run
        time (the database's count is written when the run ends)."""
        run = self._active
        if run is None or run.id != record["id"]:
            return record
        return record | {"n_samples": run.idx, "elapsed_s": run.last_t if run.t0 is not None else 0.0}

    def listed(self, record: dict) -> dict:
        """A run as a listing shows it: :meth:`live`, its text parameters (an operator's note) cut to
        ``limits.MAX_LISTED_TEXT`` characters (the run itself gives them whole)."""
        record = self.live(record)
        params = record.get("params") or {}
        cut = limits.MAX_LISTED_TEXT
        if any(isinstance(v, str) and len(v) > cut for v in params.values()):
            record = record | {"params": {k: f"{v[:cut]}... ({len(v)} characters: GET /api/runs/{record['id']})"
                                          if isinstance(v, str) and len(v) > cut else v for k, v in params.items()}}
        return record

    def stop(self, run_id: int, *, status: RunStatus = RunStatus.STOPPED, reason: str = "stopped by user",
             timeout_s: float = 0.9) -> dict:
        """Ask the loop to end the run; returns its record once it has ended, or after ``timeout_s`` its
        record as it stands (status still running, the samples recorded so far) while the recorder finishes it
        behind its samples: ``run_ended`` on the stream, or the record read again, says when it has."""
        run = self.find(run_id)
        if run is None:
            return self.storage.get_run(run_id)   # raises RunNotFound; a finished run is returned as is
        run.end.request(status, reason)
        if run.ended.wait(timeout=timeout_s):
            return self.storage.get_run(run_id)
        log.warning("run %d not yet closed after %.1f s; it closes in the background", run_id, timeout_s)
        return self.storage.get_run(run_id) | {"n_samples": run.idx}

    def wait_closed(self, run_id: int, timeout_s: float | None = None) -> bool:
        """Block until run ``run_id`` has ended and its record is final (samples written, status set)."""
        run = self.find(run_id)
        return True if run is None else run.ended.wait(timeout_s)

    def annotate(self, run: ActiveRun, marker: dict) -> None:
        """An automatic marker: to viewers now, to the database behind the run's samples."""
        self.broadcaster.event("annotation", run_id=run.id, **marker)
        self.recorder.call(lambda: self.storage.add_annotations(run.id, [marker]))

    def end_if_requested(self, run: ActiveRun | None, on_end: Callable[[], object],
                         flush: Callable[[ActiveRun], None]) -> None:
        """End ``run`` if its end was asked for: it stops being active (``on_end`` runs under the lock: the
        manual voltage drops with it), ``flush`` puts on it what it still has to say (reflex firings being
        measured), viewers are told, and its record is finished behind its samples."""
        asked = run.end.value if run is not None else None
        if run is None or asked is None or run.id in self._closing:
            return
        with self.lock:
            self._closing[run.id] = run
            if self._active is run:
                self._active = None
            on_end()
        flush(run)
        status, reason = asked
        self.broadcaster.event("run_ended", run_id=run.id, status=status.value, reason=reason, n_samples=run.idx)
        if run.t0 is not None:
            self.annotate(run, {"t": run.last_t, "kind": "run_end", "text": f"{status.value}: {reason}"})
        self.recorder.call(lambda: self._finish(run, status, reason))

    def closing(self, run_id: int) -> ActiveRun | None:
        return self._closing.get(run_id)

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
