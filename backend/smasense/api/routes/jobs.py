"""Jobs: the long analyses a request hands to the server's job thread (docs/contracts.md, "Jobs")."""

from fastapi import APIRouter, Query, Request

from smasense.api.deps import Id, Writer
from smasense.api.schemas import JobPublic
from smasense.live.jobs import Jobs

router = APIRouter(prefix="/api/jobs", tags=["jobs"])


def jobs_of(request: Request) -> Jobs:
    return request.app.state.jobs


@router.get("", response_model=list[JobPublic])
def list_jobs(request: Request) -> list[dict]:
    """This server's jobs, newest first, without their results."""
    return [j.public(result=False) for j in jobs_of(request).list()]


@router.get("/{job_id}", response_model=JobPublic)
def get_job(job_id: Id, request: Request,
            wait_s: float = Query(0.0, ge=0.0, le=30.0, description="wait up to this long for the job to end")) -> dict:
    """The job: its status and progress, then its result (or its error)."""
    jobs = jobs_of(request)
    return (jobs.wait(job_id, wait_s) if wait_s > 0 else jobs.get(job_id)).public()


@router.post("/{job_id}/cancel", response_model=JobPublic, dependencies=Writer)
def cancel(job_id: Id, request: Request) -> dict:
    """Stop the job: a queued one at once, a running one at its next step; a finished one is left as it is."""
    return jobs_of(request).cancel(job_id).public(result=False)
