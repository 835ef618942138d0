"""The session's interlock: what may reach the rig's output, its states written once.

The output is in one :class:`OutputState`, and moves only by the table below (an illegal move
raises :class:`~smasense.lifecycle.IllegalTransition`, as run states do):

- ``live``: commands pass (still under the supervisor, the current floor and the rig's range);
- ``faulted``: a fault holds the output at the current floor and aborts the run. It clears on the
  first tick that finds none, so a sensor that stays broken keeps it faulted;
- ``lost``: the rig cannot be reached (a read or a command raised RigError); nothing is commanded;
- ``off``: 0 V until the operator acts (a manual voltage or a run start): after the rig answers
  again following a loss, and after a hard trip (a thermocouple over its trip temperature, whatever
  was commanded). A fault seen while off is reported but the output stays at 0 V, below the floor.

Beside the state: an emergency stop is a request that the loop acknowledges once it has commanded
the floor (or found the rig lost), and the watchdog, on its own thread, floors the output when the
loop has not ticked for ``watchdog_s``. The watchdog's one driver call (``rig.apply(floor)``) can
meet the loop inside another driver call: every exchange with an instrument holds its transport's
lock (``rig/hardware/transports.py``; the simulated rig holds one lock), so the two never interleave
on a link, and a loop hung on the thermocouple or the camera does not stop the supply being floored.
"""

from __future__ import annotations

import logging
import threading

from smasense.lifecycle import States
from smasense.live.broadcast import Broadcaster

log = logging.getLogger(__name__)


class OutputState(States):
    LIVE = "live"
    FAULTED = "faulted"
    LOST = "lost"
    OFF = "off"

    @classmethod
    def transitions(cls) -> dict:
        return _OUTPUT_TRANSITIONS


_OUTPUT_TRANSITIONS = {
    OutputState.LIVE: frozenset({OutputState.FAULTED, OutputState.LOST, OutputState.OFF}),
    OutputState.FAULTED: frozenset({OutputState.LIVE, OutputState.LOST, OutputState.OFF}),
    OutputState.LOST: frozenset({OutputState.OFF}),
    OutputState.OFF: frozenset({OutputState.LIVE, OutputState.FAULTED, OutputState.LOST}),
}


class Interlock:
    """The output's state, the fault being reported, the emergency stop's handshake and the count of
    faults; thread-safe (the loop, the watchdog and requests all call it)."""

    def __init__(self, broadcaster: Broadcaster) -> None:
        self.broadcaster = broadcaster
        self.state = OutputState.LIVE
        self.fault: str | None = None      # the fault being reported, if any
        self.faults_seen = 0               # faults raised since start-up (each distinct reason once per episode)
        self._lock = threading.Lock()
        self._estop = threading.Event()
        self._estop_done = threading.Event()

    # --- the state ------------------------------------------------------------------------------
    def _move(self, to: OutputState) -> None:
        if to is not self.state:
            self.state = self.state.check(to)

    @property
    def rig_lost(self) -> bool:
        return self.state is OutputState.LOST

    @property
    def output_off(self) -> bool:
        return self.state is OutputState.OFF

    def report(self, reason: str | None) -> None:
        """The fault a tick (or the watchdog) found, or None: events for viewers on every change."""
        with self._lock:
            if reason == self.fault:
                return
            self.fault = reason
            if reason:
                self.faults_seen += 1
                if self.state is OutputState.LIVE:
                    self._move(OutputState.FAULTED)
            elif self.state is OutputState.FAULTED:
                self._move(OutputState.LIVE)
        if reason:
            log.warning("fault: %s", reason)
            self.broadcaster.event("fault", reason=reason)
        else:
            self.broadcaster.event("fault_cleared")

    def lose(self, exc: Exception) -> bool:
        """The rig cannot be reached; True the first time (it is logged once)."""
        with self._lock:
            first = self.state is not OutputState.LOST
            self._move(OutputState.LOST)
        if first:
            log.error("could not make the output safe (%s): rig declared lost", exc)
        return first

    def reconnected(self) -> bool:
        """A read succeeded: if the rig was lost, its output is now off until the operator acts."""
        with self._lock:
            if self.state is not OutputState.LOST:
                return False
            self._move(OutputState.OFF)
        self.broadcaster.event("rig_reconnected", output="off")
        return True

    def trip(self, reason: str) -> bool:
        """A hard trip: the output is off (0 V) and stays off until the operator acts; True the first
        time (one ``tripped`` event per trip, not one a tick)."""
        with self._lock:
            if self.state in (OutputState.OFF, OutputState.LOST):
                return False
            self._move(OutputState.OFF)
        log.error("hard trip, output off until the operator acts: %s", reason)
        self.broadcaster.event("tripped", reason=reason, output="off")
        return True

    def operator_acts(self) -> None:
        """A manual command or a run start ends ``off``."""
        with self._lock:
            if self.state is OutputState.OFF:
                self._move(OutputState.LIVE if self.fault is None else OutputState.FAULTED)

    # --- the emergency stop's handshake ---------------------------------------------------------
    def request_stop(self) -> None:
        self._estop_done.clear()
        self._estop.set()

    @property
    def stop_requested(self) -> bool:
        return self._estop.is_set()

    def acknowledge_stop(self) -> None:
        """The loop has commanded the floor, or found the rig lost."""
        if self._estop.is_set():
            self._estop.clear()
            self._estop_done.set()

    def wait_stop(self, timeout_s: float) -> bool:
        return self._estop_done.wait(timeout=max(0.0, timeout_s))
