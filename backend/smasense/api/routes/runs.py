"""Run routes: start, list, inspect, stop, export samples."""

from typing import Literal

from fastapi import APIRouter, Query, Response, status
from fastapi.responses import StreamingResponse

from ...columns import COLUMNS
from ...experiments import start_experiment
from ...storage.export import csv_lines, parquet_bytes
from ..deps import SessionDep, StorageDep, Writer
from ..schemas import RunCreate, RunPublic

router = APIRouter(prefix="/api/runs", tags=["runs"])


@router.post("", response_model=RunPublic, status_code=status.HTTP_201_CREATED, dependencies=Writer)
def start_run(body: RunCreate, session: SessionDep) -> dict:
    return start_experiment(session, body.kind, body.params)


@router.get("", response_model=list[RunPublic])
def list_runs(storage: StorageDep, limit: int = Query(200, ge=1, le=5000), offset: int = Query(0, ge=0)) -> list[dict]:
    return storage.list_runs(limit=limit, offset=offset)


@router.get("/{run_id}", response_model=RunPublic)
def get_run(run_id: int, storage: StorageDep) -> dict:
    return storage.get_run(run_id)


@router.post("/{run_id}/stop", response_model=RunPublic, dependencies=Writer)
def stop_run(run_id: int, session: SessionDep) -> dict:
    return session.stop_run(run_id)


@router.get("/{run_id}/samples")
def samples(run_id: int, storage: StorageDep, format: Literal["csv", "parquet", "json"] = "csv"):
    run = storage.get_run(run_id)
    name = f"smasense-run-{run_id}"
    if format == "csv":
        return StreamingResponse(csv_lines(storage.iter_samples(run_id)), media_type="text/csv",
                                 headers={"Content-Disposition": f'attachment; filename="{name}.csv"'})
    if format == "parquet":
        body = parquet_bytes(storage.iter_samples(run_id), metadata={"run_id": run_id, "kind": run["kind"]})
        return Response(body, media_type="application/vnd.apache.parquet",
                        headers={"Content-Disposition": f'attachment; filename="{name}.parquet"'})
    return {"run_id": run_id, "columns": list(COLUMNS), "units": run["units"], "rows": storage.samples(run_id)}
