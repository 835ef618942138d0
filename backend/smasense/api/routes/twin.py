"""The twin identified on stored runs of the two-limb rig (docs/twin.md): the same fit as ``smasense twin fit``."""

from fastapi import APIRouter
from pydantic import Field

from smasense.api.deps import StorageDep, Writer
from smasense.api.schemas import RunIds, Strict
from smasense.twin import files, identify, recording

router = APIRouter(prefix="/api/twin", tags=["twin"])


class TwinFitRequest(Strict):
    run_ids: RunIds = Field(..., description="runs of the two-limb rig with PWM duty commands (ezloophw imports)")
    starts: int = Field(4, ge=1, le=16, description="least-squares starts, run in parallel")
    max_evaluations: int = Field(60, ge=1, le=500, description="function evaluations per start")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="draws the starts after the first")


@router.post("/fit", dependencies=Writer)
def fit(body: TwinFitRequest, storage: StorageDep) -> dict:
    """Fit the twin's free parameters to the runs; the reply holds each value, its uncertainty, the residuals
    per run, the runs' hashes, and the twin's TOML (what ``--sim-params`` reads). Takes as long as the fit:
    about a minute and a half for four 200-s recordings and four starts on 2 cores."""
    recs = [recording.from_run(storage, rid) for rid in body.run_ids]
    result = identify.fit(recs, n_starts=body.starts, max_nfev=body.max_evaluations, seed=body.seed)
    return {"values": result.values, "std": result.std, "at_bound": result.at_bound, "residuals": result.rms,
            "runs": [{"run_id": rid, **f} for rid, f in zip(body.run_ids, result.files)],
            "evaluations": result.nfev, "starts": result.starts, "toml": files.dumps(result)}
