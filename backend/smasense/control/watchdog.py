"""A watchdog on a thread of its own: if the control loop stops beating, something else acts.

The loop calls :meth:`Watchdog.beat` after every tick. When no beat has come for ``limit_s``
seconds, ``on_stall(stalled_s)`` runs once on the watchdog's thread (the session puts the output at
the floor and aborts the run); it re-arms at the next beat. Seconds of ``now``: wall time by default,
the time in which the wire heats. A simulated rig on unpaced time (batch speed) heats only as the
loop advances its clock, so there the session watches that clock: a loop waiting for the database,
or descheduled on a busy machine, has let no heat into any wire.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Callable

log = logging.getLogger(__name__)


class Watchdog:
    def __init__(self, limit_s: float, on_stall: Callable[[float], None],
                 now: Callable[[], float] = time.monotonic) -> None:
        if not limit_s > 0:
            raise ValueError("the watchdog limit must be > 0 s")
        self.limit_s = limit_s
        self.on_stall = on_stall
        self.now = now
        self.trips = 0
        self._last_beat = now()
        self._fired = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def beat(self) -> None:
        self._last_beat = self.now()
        self._fired = False

    def start(self) -> None:
        self.beat()
        self._thread = threading.Thread(target=self._watch, name="smasense-watchdog", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread:
            self._thread.join(timeout=2)

    def _watch(self) -> None:
        while not self._stop.wait(min(0.05, self.limit_s / 4)):
            stalled = self.now() - self._last_beat
            if stalled > self.limit_s and not self._fired:
                self._fired = True
                self.trips += 1
                log.error("watchdog: no control tick for %.2f s", stalled)
                try:
                    self.on_stall(stalled)
                except Exception:
                    log.exception("watchdog action failed")
