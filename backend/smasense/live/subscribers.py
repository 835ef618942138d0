"""What each tick hands out: one :class:`TickDocument` per tick, to the session's subscribers in the order they
joined, as Bluesky's RunEngine hands its documents to its subscribers.

The session's own come first, each a plain function of the document: the recorder (the run's samples to the
database), the run's markers (setpoint, supervisor and contact changes as annotations), the broadcaster (the
page's stream, and through its sinks the Foxglove view) and the ring of recent samples (``GET
/api/stream/history``). What they raise is the tick's failure, made safe as any other. A sink of one's own (a
logger, a second database, a lab's message bus) joins with :meth:`smasense.live.session.Session.subscribe`,
without an edit to the session: it is called on the loop's thread after the session's own, must return at once
(it hands its work to a queue or thread of its own), and what it raises is logged and counted in the session's
``tick_errors``, never stopping the loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from smasense.columns import Sample

if TYPE_CHECKING:
    from smasense.live.runs import ActiveRun


@dataclass(frozen=True, slots=True)
class TickDocument:
    """One tick as its subscribers receive it."""

    sample: Sample               # its ``t`` is :attr:`t`
    t: float                     # the tick's time on the recording run's clock, else on the session's (s)
    run: ActiveRun | None        # the run that records this tick (None: none does)
    idx: int | None              # the sample's index in that run
    t_session: float             # the tick's time on the session's clock (s)
    acquired_unix: float         # the reading's wall time
    limiting: bool               # a supervisor lowered this tick's command
    fault: str | None            # the tick's fault, if any


Subscriber = Callable[[TickDocument], None]
