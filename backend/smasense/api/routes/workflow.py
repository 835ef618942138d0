"""The paper's pipeline, step by step: what this database has done and how to start the next step."""

from fastapi import APIRouter, Request

from smasense.api.deps import SessionDep, StorageDep
from smasense.experiments.workflow import workflow

router = APIRouter(tags=["workflow"])


@router.get("/api/workflow")
def get_workflow(storage: StorageDep, session: SessionDep, request: Request) -> dict:
    """Eight steps in order (thermal calibration, thermal model, supervisor, babbling, plate campaign,
    contact model, threshold, live detection), each with ``done``, its newest results, ``blocked``
    (why it cannot start yet), ``running``, and ``requests``: the REST calls that start it, with
    defaults. ``next`` names the first step not done."""
    return workflow(storage, session, request.app.state.campaigns)
