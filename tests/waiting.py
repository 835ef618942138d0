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


def wait_run(client, run_id: int, timeout_s: float = 60.0) -> dict:
    """Wait for a run to end (any status past pending/running); returns the run."""
    def ended():
        run = client.get(f"/api/runs/{run_id}").json()
        return run if run["status"] not in ("pending", "running") else None
    return wait_for(ended, f"run {run_id} to end", timeout_s, poll_s=0.2)


def wait_samples(client, n: int, timeout_s: float = 30.0) -> dict:
    """Wait until the server's current run holds at least ``n`` samples; returns the rig state."""
    def enough():
        state = client.get("/api/rig").json()
        return state if (state["run"] or {}).get("n_samples", 0) >= n else None
    return wait_for(enough, f"{n} samples of the run", timeout_s, poll_s=0.05)


def wait_ticks(client, n: int, timeout_s: float = 20.0) -> dict:
    """Wait until the loop has ticked ``n`` more times; returns the rig state."""
    start = client.get("/api/rig").json()["ticks"]
    def ticked():
        state = client.get("/api/rig").json()
        return state if state["ticks"] >= start + n else None
    return wait_for(ticked, f"{n} ticks", timeout_s, poll_s=0.05)


def job_result(client, reply, timeout_s: float = 300.0) -> dict:
    """The job a ``202`` reply started, once it has ended (``GET /api/jobs/{id}?wait_s=``); returns the job."""
    assert reply.status_code == 202, reply.text
    job_id = reply.json()["id"]

    def ended():
        job = client.get(f"/api/jobs/{job_id}", params={"wait_s": 5}).json()
        return job if job["status"] not in ("queued", "running") else None
    return wait_for(ended, f"job {job_id} to end", timeout_s, poll_s=0.0)
