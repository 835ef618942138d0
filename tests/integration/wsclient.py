"""A small synchronous stream reader for the integration tests."""

from __future__ import annotations

import json
import time

from websockets.sync.client import connect


def read_stream(url: str, seconds: float, *, subscribe: dict | None = None, until=None, connected=None,
                headers: dict | None = None) -> tuple[dict, list[dict]]:
    """Hello and every message received for ``seconds`` (or until ``until(messages)`` is true).
    ``connected`` (a threading.Event) is set once the hello has arrived."""
    messages: list[dict] = []
    with connect(url, open_timeout=10, additional_headers=headers) as ws:
        hello = json.loads(ws.recv(timeout=10))
        if connected is not None:
            connected.set()
        if subscribe:
            ws.send(json.dumps(subscribe))
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            try:
                messages.append(json.loads(ws.recv(timeout=max(0.01, deadline - time.monotonic()))))
            except TimeoutError:
                break
            if until and until(messages):
                break
    return hello, messages


def rows(messages: list[dict], run_id=...) -> list[dict]:
    return [
        r for m in messages if m["type"] == "samples" and (run_id is ... or m["run_id"] == run_id) for r in m["rows"]
    ]
