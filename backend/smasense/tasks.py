"""Where independent tasks run: in order here, on a pool of this machine's processes, or on a Dask cluster.

Every fan-out of the package goes through :class:`Tasks`: a reproduction's benches and its stages' runs,
the twin's least-squares starts. Nothing here schedules anything: the pool is :mod:`concurrent.futures`'
and the cluster is Dask's (``pip install 'smasense[cluster]'``), reached through the
:class:`concurrent.futures.Executor` that ``distributed.Client.get_executor`` gives. The same tasks on the
same seeds give the same results wherever they run (docs/architecture.md, "Tasks").

A task is a module-level function and a picklable job: pool workers are spawned, not forked (a server's
threads are not copied into them), and a cluster's workers import the function by name.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from typing import Any, Callable, Iterable, TypeVar

from smasense.lifetime import exit_with_parent

J = TypeVar("J")
R = TypeVar("R")


class SchedulerError(RuntimeError):
    """A ``--scheduler`` that cannot be used: Dask distributed not installed, or no scheduler there."""


def cores() -> int:
    """The processes a local pool takes by default: the machine's cores."""
    return os.cpu_count() or 1


class Tasks:
    """Runs ``fn`` over jobs, results in the jobs' order.

    ``scheduler``: a Dask scheduler's address (``tcp://HOST:8786``), as ``distributed.Client`` takes it;
    None runs on ``workers`` local processes (one: in this process, in order). The pool or the client is
    made on the first map that needs it and kept until :meth:`close` (or the ``with`` block's end), so a
    run of many stages pays for its workers' start once."""

    def __init__(self, workers: int = 1, scheduler: str | None = None, connect_timeout_s: float = 10.0) -> None:
        if workers < 1:
            raise ValueError(f"workers must be at least 1, not {workers}")
        if not connect_timeout_s > 0:
            raise ValueError(f"the scheduler's connect timeout must be > 0 s, not {connect_timeout_s}")
        self.workers = workers
        self.scheduler = scheduler
        self.connect_timeout_s = connect_timeout_s     # how long a scheduler may take to answer
        self._executor: Executor | None = None
        self._client: Any = None

    @property
    def parallel(self) -> bool:
        return self.scheduler is not None or self.workers > 1

    def where(self) -> str:
        """Where the tasks run, for a report."""
        if self.scheduler is not None:
            return f"the Dask cluster at {self.scheduler}"
        return "this process" if self.workers == 1 else f"{self.workers} local processes"

    def map(self, fn: Callable[[J], R], jobs: Iterable[J], on_done: Callable[[int], None] | None = None) -> list[R]:
        """``fn`` over ``jobs``, the results in the jobs' order; ``on_done(i)`` as job ``i`` finishes (in the
        order they finish). A task's exception is raised here, once the others have finished or been cancelled."""
        jobs = list(jobs)
        if not self.parallel or (self.scheduler is None and len(jobs) <= 1):
            results = []
            for i, j in enumerate(jobs):
                results.append(fn(j))
                if on_done is not None:
                    on_done(i)
            return results
        futures = [self._get().submit(fn, j) for j in jobs]
        index = {f: i for i, f in enumerate(futures)}
        try:
            for f in as_completed(futures):
                f.result()                          # the first failure, without waiting for the rest
                if on_done is not None:
                    on_done(index[f])
        finally:
            for f in futures:
                f.cancel()
        return [f.result() for f in futures]

    def _get(self) -> Executor:
        if self._executor is None:
            if self.scheduler is not None:
                self._client, self._executor = connect(self.scheduler, self.connect_timeout_s)
            else:
                self._executor = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                                     initializer=exit_with_parent, initargs=(os.getpid(),))
        return self._executor

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
        elif self._executor is not None:
            self._executor.shutdown()
        self._executor = self._client = None

    def __enter__(self) -> "Tasks":
        if self.scheduler is not None:        # a scheduler that does not answer fails here, before any work
            self._get()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def connect(scheduler: str, timeout_s: float = 10.0) -> tuple[Any, Executor]:
    """A Dask client on ``scheduler`` and its executor (``pure=False``: a task seeded the same twice is
    two tasks, not one cached result). SchedulerError when Dask is missing or the scheduler does not answer as
    one within ``timeout_s``, the whole handshake included: a listener that accepts and never speaks hung
    ``Client`` past its own timeout, and an HTTP service at the address (the dashboard's port, 8787, is an easy
    typo for the scheduler's 8786) had it read "HTTP/1.1" as a frame's length and ask for 3 EiB."""
    try:
        from distributed import Client
    except ImportError as exc:
        raise SchedulerError("--scheduler needs Dask distributed: pip install 'smasense[cluster]'") from exc
    outcome: dict[str, Any] = {}

    def attempt() -> None:
        try:
            outcome["client"] = Client(scheduler, timeout=timeout_s)
        except BaseException as exc:         # whatever the peer made of the handshake, reported as one line
            outcome["error"] = exc

    thread = threading.Thread(target=attempt, name="smasense-scheduler-connect", daemon=True)
    thread.start()
    thread.join(timeout_s + 2.0)            # Client's own timeout, and a little for it to give up by itself
    if thread.is_alive():
        raise SchedulerError(f"{scheduler} accepted the connection but did not answer as a Dask scheduler within "
                             f"{timeout_s:g} s (the scheduler's port is 8786 by default; 8787 is its dashboard)")
    error = outcome.get("error")
    if error is not None:
        what = "what answered there does not speak Dask's protocol (a web server?)" \
            if isinstance(error, (MemoryError, ValueError, TypeError)) else str(error)
        raise SchedulerError(f"no Dask scheduler answered at {scheduler}: {what}") from None
    client = outcome["client"]
    return client, client.get_executor(pure=False)
