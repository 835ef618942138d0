"""The twin identified on stored runs of the two-limb rig (docs/twin.md): the same fit as ``smasense twin fit``,
as a job (a minute and more)."""

from fastapi import APIRouter, Request, status

from smasense.api.deps import StorageDep, Writer
from smasense.api.schemas import JobPublic, TwinFitRequest
from smasense.twin import identify, recording
from smasense.twin.files import fit_reply

router = APIRouter(prefix="/api/twin", tags=["twin"])


@router.post("/fit", status_code=status.HTTP_202_ACCEPTED, response_model=JobPublic, dependencies=Writer)
def fit(body: TwinFitRequest, storage: StorageDep, request: Request) -> dict:
    """Fit the twin's free parameters to the runs, as a job (``GET /api/jobs/{id}``). Its result holds each
    value, its uncertainty, the residuals per run, the runs' hashes, and the twin's TOML (what
    ``--sim-params`` reads). About a minute and a half for four 200-s recordings and four starts on 2 cores;
    a cancel stops it once the running starts end."""
    recs = [recording.from_run(storage, rid) for rid in body.run_ids]      # each run checked now: 404, 422

    def work(job) -> dict:
        job.begin(f"least squares from {body.starts} starts", total=body.starts)
        result = identify.fit(recs, n_starts=body.starts, max_nfev=body.max_evaluations, seed=body.seed,
                              on_start_done=lambda i: job.step(f"start {i + 1} of {body.starts} ended"))
        return fit_reply(result, body.run_ids)

    what = f"the twin on runs {body.run_ids}, {body.starts} starts"
    return request.app.state.jobs.submit("twin_fit", what, work).public()
