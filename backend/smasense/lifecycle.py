"""Run kinds; run, campaign and job states, and the transitions between them, written down once.

Every status change goes through :func:`RunStatus.check` / :func:`CampaignStatus.check`; an illegal
one raises :class:`IllegalTransition` instead of silently overwriting a final state. A run's end is
requested through :class:`EndRequest`: the first request wins (a stop and a plan that completes in
the same tick cannot both write ``run.end``).
"""

from __future__ import annotations

import threading
from enum import Enum, StrEnum
from typing import Self


class RunKind(StrEnum):
    BABBLING = "babbling"                          # PI on seeded random setpoints under the supervisor
    THERMAL_CALIBRATION = "thermal_calibration"    # open-loop voltage steps: data for the thermal model
    MANUAL = "manual"                              # the operator commands the output
    CONTACT_TEST = "contact_test"                  # manual, for pushes and presses against the limb
    IMPORTED = "imported"                          # a recorded dataset, never run here


class IllegalTransition(RuntimeError):
    """A state change the transition table does not allow."""


class States(str, Enum):
    """A state enum whose ``transitions()`` table says where each state may go (final: nowhere)."""

    @classmethod
    def transitions(cls) -> dict:          # overridden by a class attribute built after the class
        raise NotImplementedError

    @property
    def final(self) -> bool:
        return not self.transitions().get(self)

    def check(self, to: "States | str") -> Self:
        """``to`` as a member, if the table allows ``self -> to``; else IllegalTransition."""
        target = type(self)(to)
        if target not in self.transitions().get(self, ()):
            raise IllegalTransition(f"{type(self).__name__} {self.value} -> {target.value} is not allowed")
        return target

    def __str__(self) -> str:
        return self.value


class RunStatus(States):
    PENDING = "pending"
    RUNNING = "running"
    COMPLETED = "completed"        # the plan finished
    STOPPED = "stopped"            # by the user, a campaign, or a clean server shutdown (SIGTERM)
    ABORTED = "aborted"            # a fault, a hard trip, the watchdog or an emergency stop
    INTERRUPTED = "interrupted"    # the server died with the run active (found at the next start)
    FAILED = "failed"              # the software could not carry the run on

    @classmethod
    def transitions(cls) -> dict:
        return _RUN_TRANSITIONS


_RUN_ENDS = frozenset({RunStatus.COMPLETED, RunStatus.STOPPED, RunStatus.ABORTED, RunStatus.INTERRUPTED,
                       RunStatus.FAILED})
_RUN_TRANSITIONS = {
    RunStatus.PENDING: frozenset({RunStatus.RUNNING}) | _RUN_ENDS,
    RunStatus.RUNNING: _RUN_ENDS,
}
RUN_ACTIVE = (RunStatus.PENDING, RunStatus.RUNNING)
RUN_INITIAL = (RunStatus.PENDING, RunStatus.RUNNING, RunStatus.COMPLETED)   # COMPLETED: imported datasets


class CampaignStatus(States):
    RUNNING = "running"
    WAITING_OPERATOR = "waiting_operator"   # hardware: move the plate, then confirm
    COMPLETED = "completed"
    STOPPED = "stopped"
    FAILED = "failed"

    @classmethod
    def transitions(cls) -> dict:
        return _CAMPAIGN_TRANSITIONS


_CAMPAIGN_ENDS = frozenset({CampaignStatus.COMPLETED, CampaignStatus.STOPPED, CampaignStatus.FAILED})
_CAMPAIGN_TRANSITIONS = {
    CampaignStatus.RUNNING: frozenset({CampaignStatus.WAITING_OPERATOR}) | _CAMPAIGN_ENDS,
    CampaignStatus.WAITING_OPERATOR: frozenset({CampaignStatus.RUNNING, CampaignStatus.STOPPED, CampaignStatus.FAILED}),
}


class JobStatus(States):
    """A long analysis run on the server's job thread (:mod:`smasense.live.jobs`)."""

    QUEUED = "queued"
    RUNNING = "running"
    COMPLETED = "completed"
    FAILED = "failed"              # its input could not be analysed (the error says why), or the software failed
    CANCELLED = "cancelled"        # by the user, or the server's shutdown

    @classmethod
    def transitions(cls) -> dict:
        return _JOB_TRANSITIONS


_JOB_ENDS = frozenset({JobStatus.COMPLETED, JobStatus.FAILED, JobStatus.CANCELLED})
_JOB_TRANSITIONS = {
    JobStatus.QUEUED: frozenset({JobStatus.RUNNING, JobStatus.CANCELLED}),
    JobStatus.RUNNING: _JOB_ENDS,
}


class EndRequest:
    """How a run is to end: set once, by whoever asks first (the loop, a request, the watchdog)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._value: tuple[RunStatus, str] | None = None

    def request(self, status: RunStatus | str, reason: str) -> bool:
        """Ask for the run to end; ``False`` if an earlier request already decided it."""
        status = RunStatus.RUNNING.check(status)
        with self._lock:
            if self._value is not None:
                return False
            self._value = (status, reason)
            return True

    @property
    def value(self) -> tuple[RunStatus, str] | None:
        return self._value

    def __bool__(self) -> bool:
        return self._value is not None
