"""Waiting on an event with a bound, not sleeping in its place: the one helper the integration tests share."""

from __future__ import annotations

import time


def wait_for(predicate, what: str, timeout_s: float = 20.0, poll_s: float = 0.02):
    """Poll ``predicate`` until it returns something truthy (returned), or fail naming ``what``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(poll_s)
