"""Long analyses as jobs the page can follow (docs/contracts.md, "Jobs").

A comparison of the estimator families, the T_max sweep or the twin's fit takes from seconds to minutes.
Its request checks what it was given at once (a bad body is a 4xx, as ever) and hands the work to
:class:`Jobs`, which runs one job at a time on its own thread (while there are jobs), in the order they
came, and answers ``202`` with the job: its status (:class:`~smasense.lifecycle.JobStatus`), its progress (steps done of
the total, and what it is doing), then its result or its error. A cancel is honoured at the work's next
step (a fold's fit, a least-squares start): the work calls :meth:`Job.step`, which raises
:class:`Cancelled` once asked. Jobs live in memory for the server's life, the newest ``keep`` kept.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict, deque
from dataclasses import dataclass, field
from typing import Any, Callable

from smasense.errors import JobNotFound, ParamError
from smasense.lifecycle import JobStatus

log = logging.getLogger(__name__)


class Cancelled(Exception):
    """The job was cancelled: raised from :meth:`Job.step` into the work, which stops there."""


@dataclass
class Job:
    id: int
    kind: str                               # "families", "operating_limit", "twin_fit"
    what: str                               # a line for a reader: what it analyses
    status: JobStatus = JobStatus.QUEUED
    created_s: float = field(default_factory=time.time)
    started_s: float | None = None
    ended_s: float | None = None
    done: int = 0                           # steps done
    total: int | None = None                # steps in all, when known
    stage: str = ""                         # what it is doing now
    result: Any = None
    error: str | None = None
    error_field: str | None = None          # the request's field the error is about, as a 422 names it
    cancel_requested: bool = False
    _cancel: threading.Event = field(default_factory=threading.Event, repr=False)

    def step(self, stage: str | None = None, total: int | None = None) -> None:
        """The work is at its next step (``stage`` says which); raises :class:`Cancelled` once asked."""
        if self._cancel.is_set():
            raise Cancelled()
        if total is not None:
            self.total = total
        if stage is not None:
            self.stage = stage
        self.done += 1

    def begin(self, stage: str, total: int | None = None) -> None:
        """The work's steps are counted from here: ``total`` of them, none done yet."""
        if self._cancel.is_set():
            raise Cancelled()
        self.stage, self.total, self.done = stage, total, 0

    def public(self, result: bool = True) -> dict:
        ran = None if self.started_s is None else (self.ended_s or time.time()) - self.started_s
        out = {"id": self.id, "kind": self.kind, "what": self.what, "status": self.status.value,
               "progress": {"done": self.done, "total": self.total, "stage": self.stage},
               "cancel_requested": self.cancel_requested, "created_s": self.created_s, "elapsed_s": ran,
               "error": self.error, "field": self.error_field}
        if result:
            out["result"] = self.result
        return out


Work = Callable[[Job], Any]


class Jobs:
    """The server's job thread and its jobs, newest ``keep`` kept."""

    def __init__(self, keep: int = 20) -> None:
        self.keep = keep
        self._jobs: OrderedDict[int, Job] = OrderedDict()
        self._queue: deque[tuple[Job, Work]] = deque()
        self._lock = threading.Condition()
        self._next = 1
        self._closed = False
        self._thread: threading.Thread | None = None

    def submit(self, kind: str, what: str, work: Work) -> Job:
        """Queue ``work(job)``; its return value is the job's result."""
        with self._lock:
            if self._closed:
                raise RuntimeError("the server is shutting down")
            job = Job(self._next, kind, what)
            self._next += 1
            self._jobs[job.id] = job
            self._queue.append((job, work))
            self._forget()
            if self._thread is None:
                self._thread = threading.Thread(target=self._serve, name="smasense-jobs", daemon=True)
                self._thread.start()
            self._lock.notify_all()
        return job

    def get(self, job_id: int) -> Job:
        try:
            return self._jobs[job_id]
        except KeyError:
            raise JobNotFound(f"no job {job_id} on this server (the newest {self.keep} are kept)") from None

    def list(self) -> list[Job]:
        return list(reversed(self._jobs.values()))

    def cancel(self, job_id: int) -> Job:
        """Ask a job to stop: a queued one is cancelled at once, a running one at its next step; a finished
        one is left as it is."""
        job = self.get(job_id)
        with self._lock:
            if job.status.final:
                return job
            job.cancel_requested = True
            job._cancel.set()
            if job.status is JobStatus.QUEUED:
                self._queue = deque((j, w) for j, w in self._queue if j is not job)
                self._end(job, JobStatus.CANCELLED)
        return job

    def wait(self, job_id: int, timeout_s: float) -> Job:
        """The job once it has ended, or as it is after ``timeout_s``."""
        job = self.get(job_id)
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while not job.status.final and (left := deadline - time.monotonic()) > 0:
                self._lock.wait(left)
        return job

    def close(self, timeout_s: float = 30.0) -> None:
        """Cancel every job and join the thread (the server's shutdown)."""
        with self._lock:
            self._closed = True
            for job in self._jobs.values():
                if not job.status.final:
                    job.cancel_requested = True
                    job._cancel.set()
            for job, _ in self._queue:
                self._end(job, JobStatus.CANCELLED)
            self._queue.clear()
            self._lock.notify_all()
            thread = self._thread
        if thread is not None:
            thread.join(timeout_s)

    def _forget(self) -> None:
        finished = [j for j in self._jobs.values() if j.status.final]
        for job in finished[:max(0, len(self._jobs) - self.keep)]:
            del self._jobs[job.id]

    def _end(self, job: Job, status: JobStatus) -> None:
        job.status = job.status.check(status)
        job.ended_s = time.time()
        self._lock.notify_all()

    def _serve(self) -> None:
        while True:
            with self._lock:
                if not self._queue:             # idle: the thread ends, the next submit starts another
                    self._thread = None
                    return
                job, work = self._queue.popleft()
                job.status = job.status.check(JobStatus.RUNNING)
                job.started_s = time.time()
            status, result, error, fld = JobStatus.COMPLETED, None, None, None
            try:
                result = work(job)
            except Cancelled:
                status = JobStatus.CANCELLED
            except ParamError as exc:
                status, error, fld = JobStatus.FAILED, str(exc), exc.field
            except Exception as exc:        # a job's failure is its own, not the server's
                log.exception("job %d (%s) failed", job.id, job.kind)
                status, error = JobStatus.FAILED, f"{type(exc).__name__}: {exc}"
            with self._lock:
                job.result, job.error, job.error_field = result, error, fld
                self._end(job, status)
