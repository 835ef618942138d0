"""Live fan-out of samples and events to WebSocket viewers.

The control loop calls :meth:`Broadcaster.publish` and :meth:`Broadcaster.event` from its own
thread; both are O(1) appends that never block. A flusher task on the server's event loop turns
what accumulated into at most ``max_hz`` messages a second per viewer. Each viewer owns a bounded
queue: when it is full the viewer's oldest message is dropped and counted, so a stalled viewer
costs the server a fixed amount of memory and the loop nothing.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import threading
from collections import deque
from typing import Any

from .columns import Sample

log = logging.getLogger(__name__)


class Viewer:
    """One connected client: its queue, its sequence counter and its subscription."""

    _ids = itertools.count(1)

    def __init__(self, max_messages: int) -> None:
        self.id = next(self._ids)
        self.queue: deque[dict] = deque()
        self.max_messages = max_messages
        self.seq = 0
        self.dropped_messages = 0
        self.dropped_rows = 0
        self._unreported = 0
        self.max_hz: float | None = None
        self.timing = False                 # include acquisition wall times (benchmarks, latency checks)
        self._next_row_t: float | None = None
        self.wakeup = asyncio.Event()

    def thin(self, rows: list[Sample]) -> list[int] | None:
        """Indices of rows at most ``max_hz`` apart in sample time; ``None`` keeps them all."""
        if not self.max_hz:
            return None
        period = 1.0 / self.max_hz
        kept = []
        for k, row in enumerate(rows):
            t = row.get("t") or 0.0
            if self._next_row_t is None or t >= self._next_row_t or t < self._next_row_t - 10 * period:
                kept.append(k)
                self._next_row_t = t + period * 0.999
        return kept

    def offer(self, message: dict) -> None:
        if message.get("type") == "samples":
            self.seq += 1
            message = {**message, "seq": self.seq}
        if len(self.queue) >= self.max_messages:
            old = self.queue.popleft()
            self.dropped_messages += 1
            self._unreported += 1
            self.dropped_rows += len(old.get("rows", ()))
        self.queue.append(message)
        self.wakeup.set()

    def take(self) -> list[dict]:
        """Messages to send now; a drop notice first if any were lost since the last take."""
        out = []
        if self._unreported:
            out.append({"type": "event", "event": "dropped", "messages": self._unreported,
                        "total_messages": self.dropped_messages, "total_rows": self.dropped_rows})
            self._unreported = 0
        out.extend(self.queue)
        self.queue.clear()
        self.wakeup.clear()
        return out


class Broadcaster:
    def __init__(self, *, max_hz: float = 30.0, viewer_queue: int = 64, buffer_rows: int = 100_000) -> None:
        self.max_hz = max_hz
        self.viewer_queue = viewer_queue
        self._pending: deque[tuple[str, Any, Any]] = deque(maxlen=buffer_rows)
        self._lock = threading.Lock()
        self.viewers: dict[int, Viewer] = {}
        self._task: asyncio.Task | None = None

    # --- called from any thread ---------------------------------------------------------------
    def publish(self, run_id: int | None, sample: Sample, acquired_unix: float | None = None) -> None:
        self._pending.append(("row", run_id, (sample, acquired_unix)))

    def event(self, name: str, **data: Any) -> None:
        self._pending.append(("event", name, data))

    # --- event-loop side ----------------------------------------------------------------------
    def add_viewer(self) -> Viewer:
        viewer = Viewer(self.viewer_queue)
        self.viewers[viewer.id] = viewer
        return viewer

    def remove_viewer(self, viewer: Viewer) -> None:
        self.viewers.pop(viewer.id, None)

    def stats(self) -> list[dict]:
        return [{"id": v.id, "queued": len(v.queue), "max_messages": v.max_messages, "seq": v.seq,
                 "dropped_messages": v.dropped_messages, "dropped_rows": v.dropped_rows, "max_hz": v.max_hz}
                for v in list(self.viewers.values())]

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._flush_forever(), name="smasense-broadcast")

    async def stop(self) -> None:
        if self._task:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
            self._task = None

    def _drain(self) -> list[dict]:
        """Pending items as messages: consecutive rows of one run form one ``samples`` message."""
        messages: list[dict] = []
        rows: list[Sample] = []
        walls: list[float | None] = []
        run: Any = object()

        def close_batch() -> None:
            nonlocal rows, walls
            if rows:
                messages.append({"type": "samples", "run_id": run, "rows": rows, "acquired_unix": walls})
                rows, walls = [], []

        while True:
            try:
                kind, a, b = self._pending.popleft()
            except IndexError:
                break
            if kind == "row":
                if a != run:
                    close_batch()
                run = a
                rows.append(b[0])
                walls.append(b[1])
            else:
                close_batch()
                messages.append({"type": "event", "event": a, **b})
        close_batch()
        return messages

    def flush_once(self) -> int:
        messages = self._drain()
        for viewer in list(self.viewers.values()):
            for message in messages:
                if message["type"] == "samples":
                    keep = viewer.thin(message["rows"])
                    if keep is not None and not keep:
                        continue
                    rows, walls = message["rows"], message["acquired_unix"]
                    if keep is not None:
                        rows, walls = [rows[k] for k in keep], [walls[k] for k in keep]
                    message = {"type": "samples", "run_id": message["run_id"], "rows": rows}
                    if viewer.timing:
                        message["acquired_unix"] = walls
                viewer.offer(message)
        return len(messages)

    async def _flush_forever(self) -> None:
        period = 1.0 / self.max_hz
        while True:
            try:
                self.flush_once()
            except Exception:
                log.exception("broadcast flush failed")
            await asyncio.sleep(period)
