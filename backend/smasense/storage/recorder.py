"""The recorder: batched sample inserts on a thread of its own, so the loop never waits on the database."""

from __future__ import annotations

import logging
import queue
import threading
import time

from smasense.columns import Sample
from smasense.storage.db import Storage

log = logging.getLogger(__name__)


class Recorder:
    """Takes ``(run_id, idx, sample)`` from the loop without blocking; writes them in batches.

    ``batch_rows`` or ``max_delay_s``, whichever comes first, triggers a write. ``flush()`` waits
    until everything submitted so far is in the database.
    """

    def __init__(self, storage: Storage, *, batch_rows: int = 500, max_delay_s: float = 0.25,
                 max_queue: int = 500_000) -> None:
        self.storage = storage
        self.batch_rows = batch_rows
        self.max_delay_s = max_delay_s
        self._q: queue.Queue = queue.Queue(maxsize=max_queue)
        self.dropped = 0
        self.written = 0
        self.errors = 0
        self.max_backlog = 0          # the most samples ever waiting to be written
        self.waits = 0                # times a caller on virtual time was held back (hold_back)
        self._thread = threading.Thread(target=self._run, name="smasense-recorder", daemon=True)
        self._stop = threading.Event()
        self._thread.start()

    def submit(self, run_id: int, idx: int, sample: Sample) -> bool:
        try:
            self._q.put_nowait((run_id, idx, sample))
            self.max_backlog = max(self.max_backlog, self._q.qsize())
            return True
        except queue.Full:
            self.dropped += 1
            if self.dropped == 1 or self.dropped % 1000 == 0:
                log.error("recorder queue full: %d samples not recorded", self.dropped)
            return False

    @property
    def backlog(self) -> int:
        """Items (mostly samples) submitted and not yet written."""
        return self._q.qsize()

    def hold_back(self, timeout_s: float) -> bool:
        """For a producer on virtual time: when more than four batches wait, wait (counted) until
        fewer than one batch does, or ``timeout_s``. True if it waited."""
        if self._q.qsize() <= 4 * self.batch_rows:
            return False
        self.waits += 1
        deadline = time.monotonic() + timeout_s
        while self._q.qsize() >= self.batch_rows and time.monotonic() < deadline:
            time.sleep(0.001)
        return True

    def flush(self, timeout_s: float = 10.0) -> bool:
        done = threading.Event()
        try:
            self._q.put(done, timeout=timeout_s)
        except queue.Full:
            return False
        return done.wait(timeout_s)

    def call(self, fn) -> None:
        """Run ``fn()`` on the recorder thread once every sample submitted before it is written."""
        self._q.put(fn)

    def close(self) -> None:
        self.flush()
        self._stop.set()
        self._thread.join(timeout=5)

    RETRIES_S = (0.1, 0.5, 2.0, 5.0)   # a locked or briefly unavailable database gets a few chances

    def _write(self, batch: list) -> None:
        if not batch:
            return
        for attempt, pause in enumerate((*self.RETRIES_S, None)):
            try:
                self.written += self.storage.insert_samples(batch)
                break
            except Exception:  # keep the batch and try again; say so loudly
                self.errors += 1
                if pause is None:
                    self.dropped += len(batch)
                    log.exception("writing %d samples failed %d times: they are lost", len(batch), attempt + 1)
                    break
                log.warning(
                    "writing %d samples failed (attempt %d), retrying in %.1f s", len(batch), attempt + 1, pause
                )
                time.sleep(pause)
        batch.clear()

    def _run(self) -> None:
        batch: list = []
        deadline = None
        while not (self._stop.is_set() and self._q.empty()):
            timeout = 0.1 if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                item = self._q.get(timeout=timeout)
            except queue.Empty:
                self._write(batch)
                deadline = None
                continue
            if isinstance(item, threading.Event):
                self._write(batch)
                deadline = None
                item.set()
                continue
            if callable(item):
                self._write(batch)
                deadline = None
                try:
                    item()
                except Exception:
                    log.exception("recorder callback failed")
                continue
            batch.append(item)
            if deadline is None:
                deadline = time.monotonic() + self.max_delay_s
            if len(batch) >= self.batch_rows or time.monotonic() >= deadline:
                self._write(batch)
                deadline = None
        self._write(batch)
