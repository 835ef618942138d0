"""The live stream in the Foxglove app: ``smasense serve --foxglove-port N``.

A sink of the :class:`~smasense.live.broadcast.Broadcaster`: on each flush it gets the rows and
events the loop published and logs them with ``foxglove-sdk`` to the SDK's own WebSocket server
(the Foxglove protocol, subprotocol ``foxglove.sdk.v1``), on its own port:

- ``/smasense/samples``: one JSON message per sample, on the JSON schema ``smasense.Sample`` (the
  rig layout's columns, as in the stream's ``hello`` and the MCAP export, plus ``run_id``);
- ``/smasense/events``: the stream's events (``run_started``, ``run_ended``, ``fault``, markers, ...),
  as ``{"event": name, ...}``.

A message's log time is the sample's acquisition time (Unix ns) when the rig stamped it, else the
time it was logged. The SDK queues at most ``message_backlog_size`` messages per client and drops
the oldest beyond that, so a slow Foxglove client costs bounded memory and the loop nothing.

The SDK's server has **no authentication**: anyone who can reach the port sees the rig. It binds to
loopback unless told otherwise, and ``Settings`` refuses another address without
``foxglove_allow_remote`` (``--foxglove-allow-remote``).
"""

from __future__ import annotations

import json
import logging
import time

from smasense.columns import EVENTS_TOPIC, SAMPLE_SCHEMA, SAMPLES_TOPIC, Sample, sample_json_schema

log = logging.getLogger(__name__)

BACKLOG_MESSAGES = 4096          # per Foxglove client: 3.4 min of samples at 20 Hz


class FoxgloveLive:
    """The Foxglove WebSocket server and its two channels; ``samples``/``event`` are the sink's calls."""

    def __init__(self, host: str, port: int, columns: tuple[str, ...], units: dict[str, str], *,
                 name: str = "smasense", session_id: str | None = None) -> None:
        import foxglove

        self.columns = columns
        self._context = foxglove.Context()     # its own: two servers in one process do not share channels
        schema = sample_json_schema(columns, units)
        schema["properties"]["run_id"] = {"type": ["integer", "null"], "description": "the run recording it"}
        self._samples = foxglove.Channel(
            SAMPLES_TOPIC,
            context=self._context,
            message_encoding="json",
            schema=foxglove.Schema(name=SAMPLE_SCHEMA, encoding="jsonschema", data=json.dumps(schema).encode()),
        )
        self._events = foxglove.Channel(
            EVENTS_TOPIC,
            context=self._context,
            message_encoding="json",
            schema=foxglove.Schema(
                name="smasense.StreamEvent",
                encoding="jsonschema",
                data=json.dumps(
                    {
                        "title": "smasense.StreamEvent",
                        "type": "object",
                        "properties": {"event": {"type": "string"}},
                        "required": ["event"],
                    }
                ).encode(),
            ),
        )
        self._server = foxglove.start_server(name=name, host=host, port=port, context=self._context,
                                             session_id=session_id, message_backlog_size=BACKLOG_MESSAGES)
        self.host, self.port = host, self._server.port
        self.logged = 0

    def samples(self, run_id: int | None, rows: list[Sample], acquired_unix: list[float | None]) -> None:
        """Rows already made finite by the broadcaster (None for a missing value)."""
        if not self._samples.has_sinks():          # nobody subscribed: skip the encoding
            return
        cols = self.columns
        now = time.time_ns()
        for row, wall in zip(rows, acquired_unix):
            body = {c: row.get(c) for c in cols}
            body["run_id"] = run_id
            self._samples.log(json.dumps(body, allow_nan=False, separators=(",", ":")).encode(),
                              log_time=int(wall * 1e9) if wall else now)
            self.logged += 1

    def event(self, message: dict) -> None:
        if not self._events.has_sinks():
            return
        body = {k: v for k, v in message.items() if k != "type"}
        self._events.log(json.dumps(body, allow_nan=False, default=str).encode(), log_time=time.time_ns())

    def stop(self) -> None:
        self._server.stop()
