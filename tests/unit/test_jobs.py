"""Long analyses as jobs: in order, one at a time, cancelled at their next step, failures kept (live/jobs.py)."""

from __future__ import annotations

import threading

import pytest

from smasense.errors import JobNotFound, ParamError
from smasense.live.jobs import Jobs


def test_a_job_runs_reports_its_steps_and_keeps_its_result():
    jobs = Jobs()

    def work(job):
        job.begin("counting", total=3)
        for k in range(3):
            job.step(f"step {k + 1}")
        return {"answer": 42}

    job = jobs.wait(jobs.submit("families", "a test", work).id, 10)
    assert job.public()["status"] == "completed" and job.result == {"answer": 42}
    assert job.public()["progress"] == {"done": 3, "total": 3, "stage": "step 3"}
    assert "result" not in job.public(result=False) and job.public()["elapsed_s"] >= 0
    jobs.close()


def test_a_running_job_stops_at_its_next_step_and_a_queued_one_never_starts():
    jobs = Jobs()
    started, release = threading.Event(), threading.Event()
    steps = []

    def slow(job):
        job.begin("waiting", total=2)
        started.set()
        release.wait(10)
        steps.append("after the wait")
        job.step("the step a cancel stops")
        steps.append("never")

    running = jobs.submit("twin_fit", "slow", slow)
    queued = jobs.submit("families", "behind it", lambda job: steps.append("queued ran"))
    assert started.wait(10)
    assert jobs.cancel(queued.id).status.value == "cancelled", "a queued job is cancelled at once"
    assert jobs.cancel(running.id).cancel_requested and running.status.value == "running"
    release.set()
    assert jobs.wait(running.id, 10).status.value == "cancelled"
    assert steps == ["after the wait"], "the work stopped at its next step; the queued job never ran"
    assert jobs.cancel(running.id).status.value == "cancelled", "cancelling a finished job changes nothing"
    jobs.close()


def test_a_failed_job_says_why_and_names_the_field():
    jobs = Jobs()

    def bad(job):
        raise ParamError("run_ids", "run 3 has no F_ext")

    def broken(job):
        raise ZeroDivisionError("division by zero")

    a, b = jobs.submit("families", "bad", bad), jobs.submit("families", "broken", broken)
    assert jobs.wait(a.id, 10).public()["error"] == "run_ids: run 3 has no F_ext" and a.public()["field"] == "run_ids"
    assert jobs.wait(b.id, 10).status.value == "failed" and "ZeroDivisionError" in b.error
    with pytest.raises(JobNotFound):
        jobs.get(99)
    jobs.close()


def test_only_the_newest_finished_jobs_are_kept_and_a_closed_server_takes_none():
    jobs = Jobs(keep=2)
    ids = [jobs.wait(jobs.submit("families", str(k), lambda job: k).id, 10).id for k in range(4)]
    assert [j.id for j in jobs.list()] == ids[:1:-1]
    jobs.close()
    with pytest.raises(RuntimeError, match="shutting down"):
        jobs.submit("families", "late", lambda job: None)
