"""Run routes: start, list, inspect, stop, export samples."""

from typing import Literal

from fastapi import APIRouter, Query, Response, status
from fastapi.responses import StreamingResponse

from ...columns import COLUMNS
from ...decimate import minmax, to_rows, window
from ...experiments import start_experiment
from ...storage.export import csv_lines, parquet_bytes
from ..deps import Id, SessionDep, StorageDep, Writer
from ..schemas import RunCreate, RunPublic

router = APIRouter(prefix="/api/runs", tags=["runs"])


@router.post("", response_model=RunPublic, status_code=status.HTTP_201_CREATED, dependencies=Writer)
def start_run(body: RunCreate, session: SessionDep) -> dict:
    return start_experiment(session, body.kind, body.params)


@router.get("", response_model=list[RunPublic])
def list_runs(storage: StorageDep, limit: int = Query(200, ge=1, le=5000), offset: int = Query(0, ge=0, le=2**62),
              rig_id: str | None = Query(None, max_length=64, description="only this rig's runs")) -> list[dict]:
    return storage.list_runs(limit=limit, offset=offset, rig_id=rig_id)


@router.get("/{run_id}", response_model=RunPublic)
def get_run(run_id: Id, storage: StorageDep) -> dict:
    return storage.get_run(run_id)


@router.post("/{run_id}/stop", response_model=RunPublic, dependencies=Writer)
def stop_run(run_id: Id, session: SessionDep) -> dict:
    return session.stop_run(run_id)


@router.get("/{run_id}/samples")
def samples(run_id: Id, storage: StorageDep, format: Literal["csv", "parquet", "json"] = "csv",
            t0: float | None = Query(None, ge=-1e9, le=1e9, description="from this run time, s"),
            t1: float | None = Query(None, ge=-1e9, le=1e9, description="to this run time, s"),
            max_points: int | None = Query(None, ge=2, le=1_000_000,
                                           description="min/max per time bucket down to this many rows: peaks survive")):
    run = storage.get_run(run_id)
    name = f"smasense-run-{run_id}"
    if t0 is not None or t1 is not None or max_points is not None:
        rows = _decimated(storage, run_id, t0, t1, max_points)
        return _export(rows, run, format, name + (f"-{max_points}pts" if max_points else ""))
    if format == "csv":
        return StreamingResponse(csv_lines(storage.iter_samples(run_id)), media_type="text/csv",
                                 headers={"Content-Disposition": f'attachment; filename="{name}.csv"'})
    if format == "parquet":
        body = parquet_bytes(storage.iter_samples(run_id), metadata={"run_id": run_id, "kind": run["kind"]})
        return Response(body, media_type="application/vnd.apache.parquet",
                        headers={"Content-Disposition": f'attachment; filename="{name}.parquet"'})
    return {"run_id": run_id, "columns": list(COLUMNS), "units": run["units"], "rows": storage.samples(run_id)}


def _decimated(storage, run_id: int, t0: float | None, t1: float | None, max_points: int | None) -> list[dict]:
    arrays = window(storage.sample_arrays(run_id), t0, t1)
    if max_points is not None:
        arrays = minmax(arrays, max_points)
    return to_rows(arrays, COLUMNS)


def _export(rows: list[dict], run: dict, format: str, name: str):
    if format == "csv":
        return Response("".join(csv_lines(rows)), media_type="text/csv",
                        headers={"Content-Disposition": f'attachment; filename="{name}.csv"'})
    if format == "parquet":
        return Response(parquet_bytes(rows, metadata={"run_id": run["id"], "kind": run["kind"]}),
                        media_type="application/vnd.apache.parquet",
                        headers={"Content-Disposition": f'attachment; filename="{name}.parquet"'})
    return {"run_id": run["id"], "columns": list(COLUMNS), "units": run["units"], "rows": rows}


@router.get("/{run_id}/hysteresis")
def hysteresis(run_id: Id, storage: StorageDep, x: Literal["T", "R"] = "T", y: Literal["theta", "F_sma", "F_ext"] = "theta",
               model_id: int | None = Query(None, ge=1, le=2**62)) -> dict:
    """The run's y against x split into heating and cooling branches (by dT/dt), and, with a model,
    its prediction error on each branch: what a temperature-only estimator gets wrong."""
    from ...models import hysteresis_view

    return hysteresis_view(storage, run_id, x=x, y=y, model_id=model_id)
