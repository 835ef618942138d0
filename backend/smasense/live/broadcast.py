"""Live fan-out of samples and events to WebSocket viewers.

The control loop calls :meth:`Broadcaster.publish` and :meth:`Broadcaster.event` from its own
thread; both are O(1) appends that never block. A flusher task on the server's event loop turns
what accumulated into at most ``max_hz`` messages a second per viewer. Each viewer owns a bounded
queue: when it is full the viewer's oldest message is dropped and counted, so a stalled viewer
costs the server a fixed amount of memory and the loop nothing.

Each message is encoded to JSON once, whatever the number of viewers: viewers that keep the same
rows share the encoded body, and only the per-viewer ``seq`` is put in front of it. Non-finite
values (NaN, inf) go out as ``null`` and are counted; they never cost a viewer its connection.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import logging
import math
from collections import deque
from typing import Any, Protocol

from smasense.columns import Sample

log = logging.getLogger(__name__)


def finite_rows(rows: list[Sample]) -> tuple[list[Sample], int]:
    """``rows`` with every non-finite float replaced by None, and how many were replaced."""
    bad = 0
    out = rows
    for k, row in enumerate(rows):
        fixed = None
        for key, value in row.items():
            if type(value) is float and not math.isfinite(value):
                if fixed is None:
                    fixed = dict(row)
                fixed[key] = None
                bad += 1
        if fixed is not None:
            if out is rows:
                out = list(rows)
            out[k] = fixed
    return out, bad


def encode(message: dict) -> str:
    return json.dumps(message, allow_nan=False, separators=(",", ":"), default=_jsonable)


def finite(value: Any) -> tuple[Any, int]:
    """``value`` (an event's data: dicts, lists, numbers) with non-finite floats as None; and their count."""
    if isinstance(value, float):
        return (value, 0) if math.isfinite(value) else (None, 1)
    if isinstance(value, dict):
        out, bad = {}, 0
        for k, v in value.items():
            out[k], n = finite(v)
            bad += n
        return out, bad
    if isinstance(value, (list, tuple)):
        items = [finite(v) for v in value]
        return [v for v, _ in items], sum(n for _, n in items)
    return value, 0


def _jsonable(value: Any):
    if hasattr(value, "item"):                # numpy scalars
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (set, tuple)):
        return list(value)
    return str(value)


class Viewer:
    """One connected client: its queue of encoded frames, its sequence counter and its subscription."""

    _ids = itertools.count(1)

    def __init__(self, max_messages: int) -> None:
        self.id = next(self._ids)
        self.queue: deque[tuple[int, str]] = deque()     # (rows in it, encoded frame)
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
        """Queue a message given as a dict (encoded here; the broadcaster shares encodings instead)."""
        if message.get("type") == "samples":
            rows, _ = finite_rows(message.get("rows", []))
            self.offer_samples(
                len(rows), encode({k: v for k, v in message.items() if k != "type"} | {"rows": rows})[1:]
            )
        else:
            self.offer_text(encode(finite(message)[0]))

    def offer_samples(self, n_rows: int, body_tail: str) -> None:
        """Queue a samples frame: ``body_tail`` is its JSON body without the opening brace."""
        self.seq += 1
        self._push(n_rows, f'{{"type":"samples","seq":{self.seq},{body_tail}')

    def offer_text(self, frame: str) -> None:
        self._push(0, frame)

    def _push(self, n_rows: int, frame: str) -> None:
        if len(self.queue) >= self.max_messages:
            old_rows, _ = self.queue.popleft()
            self.dropped_messages += 1
            self._unreported += 1
            self.dropped_rows += old_rows
        self.queue.append((n_rows, frame))
        self.wakeup.set()

    def take(self) -> list[str]:
        """Frames to send now; a drop notice first if any were lost since the last take."""
        out = []
        if self._unreported:
            out.append(encode({"type": "event", "event": "dropped", "messages": self._unreported,
                               "total_messages": self.dropped_messages, "total_rows": self.dropped_rows}))
            self._unreported = 0
        out.extend(frame for _, frame in self.queue)
        self.queue.clear()
        self.wakeup.clear()
        return out


class Sink(Protocol):
    """Another consumer of every flush (the Foxglove server): all rows and events, finite, unthinned."""

    def samples(self, run_id: int | None, rows: list[Sample], acquired_unix: list[float | None]) -> None: ...

    def event(self, message: dict) -> None: ...


class Broadcaster:
    def __init__(self, *, max_hz: float = 30.0, viewer_queue: int = 64, buffer_rows: int = 100_000) -> None:
        self.max_hz = max_hz
        self.viewer_queue = viewer_queue
        self._pending: deque[tuple[str, Any, Any]] = deque(maxlen=buffer_rows)
        self.viewers: dict[int, Viewer] = {}
        self._task: asyncio.Task | None = None
        self.messages = 0            # messages made from what the loop published
        self.encodings = 0           # JSON encodings done for them (one per message and distinct row subset)
        self.nonfinite_values = 0    # NaN/inf values sent as null
        self.flush_errors = 0
        self.sinks: list[Sink] = []
        self.sink_errors = 0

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

    def counters(self) -> dict:
        return {
            "messages": self.messages,
            "encodings": self.encodings,
            "nonfinite_values": self.nonfinite_values,
            "flush_errors": self.flush_errors,
            "sink_errors": self.sink_errors,
            "pending": len(self._pending),
            "viewers": len(self.viewers),
        }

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
        viewers = list(self.viewers.values())
        for message in messages:
            self.messages += 1
            if message["type"] != "samples":
                message, bad = finite(message)
                self.nonfinite_values += bad
                frame = encode(message)
                self.encodings += 1
                for viewer in viewers:
                    viewer.offer_text(frame)
                self._to_sinks("event", message)
                continue
            rows, bad = finite_rows(message["rows"])
            self.nonfinite_values += bad
            walls = message["acquired_unix"]
            bodies: dict[tuple, tuple[int, str]] = {}     # (kept rows, timing) -> encoded body
            for viewer in viewers:
                keep = viewer.thin(rows)
                if keep is not None and not keep:
                    continue
                key = (None if keep is None or len(keep) == len(rows) else tuple(keep), viewer.timing)
                body = bodies.get(key)
                if body is None:
                    kept = rows if keep is None else [rows[k] for k in keep]
                    out = {"run_id": message["run_id"], "rows": kept}
                    if viewer.timing:
                        out["acquired_unix"] = walls if keep is None else [walls[k] for k in keep]
                    body = bodies[key] = (len(kept), encode(out)[1:])
                    self.encodings += 1
                viewer.offer_samples(*body)
            self._to_sinks("samples", message["run_id"], rows, walls)
        return len(messages)

    def _to_sinks(self, method: str, *args) -> None:
        """A sink that raises is logged and counted, and the viewers and other sinks still get the flush:
        an optional output must not take the dashboard's stream down with it."""
        for sink in self.sinks:
            try:
                getattr(sink, method)(*args)
            except Exception:
                self.sink_errors += 1
                log.exception("stream sink %r failed", sink)

    async def _flush_forever(self) -> None:
        period = 1.0 / self.max_hz
        while True:
            try:
                self.flush_once()
            except Exception:
                self.flush_errors += 1
                log.exception("broadcast flush failed")
            await asyncio.sleep(period)
