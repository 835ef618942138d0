"""Run routes: start, list, inspect, stop, export samples."""

from datetime import datetime, timezone
from typing import Annotated, Literal

from fastapi import APIRouter, Query, Response, status
from fastapi.responses import StreamingResponse

from smasense import limits
from smasense.api.deps import Id, SessionDep, StorageDep, Writer
from smasense.api.schemas import (
    AnnotationCreate,
    RunCreate,
    RunKind,
    RunPublic,
    RunStatus,
)
from smasense.datasets.exports import annotations_csv, sample_export
from smasense.errors import ParamError
from smasense.experiments.requests import start_experiment

router = APIRouter(prefix="/api/runs", tags=["runs"])


@router.post("", response_model=RunPublic, status_code=status.HTTP_201_CREATED, dependencies=Writer)
def start_run(body: RunCreate, session: SessionDep) -> dict:
    return start_experiment(session, body.kind, body.params)


@router.get("", response_model=list[RunPublic])
def list_runs(
    storage: StorageDep,
    session: SessionDep,
    limit: int = Query(200, ge=1, le=5000),
    offset: int = Query(0, ge=0, le=2**62),
    rig_id: str | None = Query(None, max_length=64, description="only this rig's runs"),
    kind: Annotated[RunKind | None, Query(description="only runs of this kind")] = None,
    status: Annotated[RunStatus | None, Query(description="only runs in this state")] = None,
    since: Annotated[datetime | None, Query(description="created at or after (ISO 8601; no zone: UTC)")] = None,
    until: Annotated[datetime | None, Query(description="created before (ISO 8601; no zone: UTC)")] = None,
) -> list[dict]:
    return [session.runs.listed(r) for r in storage.list_runs(limit=limit, offset=offset, rig_id=rig_id,
                                                       kind=kind.value if kind else None,
                                                       status=status.value if status else None,
                                                       since=_naive_utc(since), until=_naive_utc(until))]


def _naive_utc(t: datetime | None) -> datetime | None:
    """The database keeps naive UTC times."""
    if t is None or t.tzinfo is None:
        return t
    try:
        return t.astimezone(timezone.utc).replace(tzinfo=None)
    except OverflowError:
        raise ParamError("since/until", f"{t.isoformat()} is outside the representable range") from None


@router.get("/{run_id}", response_model=RunPublic)
def get_run(run_id: Id, storage: StorageDep, session: SessionDep) -> dict:
    return session.runs.live(storage.get_run(run_id))


@router.post("/{run_id}/stop", response_model=RunPublic, dependencies=Writer)
def stop_run(run_id: Id, session: SessionDep) -> dict:
    return session.runs.stop(run_id)


@router.get("/{run_id}/samples")
def samples(
    run_id: Id,
    storage: StorageDep,
    format: Literal["csv", "parquet", "json", "mcap", "mat"] = "csv",
    t0: float | None = Query(None, ge=-limits.MAX_ABS_T_S, le=limits.MAX_ABS_T_S, description="from this run time, s"),
    t1: float | None = Query(None, ge=-limits.MAX_ABS_T_S, le=limits.MAX_ABS_T_S, description="to this run time, s"),
    max_points: int | None = Query(
        None, ge=2, le=limits.MAX_POINTS, description="min/max per time bucket down to this many rows: peaks survive"
    ),
):
    """The run's samples: CSV (the contract's headers), Parquet, JSON, MCAP (Foxglove, PlotJuggler) or a
    MATLAB v5 file; docs/exports.md describes each. With t0/t1/max_points, that window, decimated."""
    out = sample_export(storage, run_id, format, t0=t0, t1=t1, max_points=max_points)
    if isinstance(out, dict):
        return out
    return StreamingResponse(out.chunks, media_type=out.media,
                             headers={"Content-Disposition": f'attachment; filename="{out.filename}"'})


@router.get("/{run_id}/annotations")
def annotations(run_id: Id, storage: StorageDep, format: Literal["json", "csv"] = "json"):
    """The run's operator notes and automatic markers (run start/end, setpoints, supervisor limiting,
    contact onset and release, faults), in time order."""
    items = storage.list_annotations(run_id)
    if format == "csv":
        return Response(
            annotations_csv(items),
            media_type="text/csv",
            headers={"Content-Disposition": f'attachment; filename="smasense-run-{run_id}-annotations.csv"'},
        )
    return items


@router.post("/{run_id}/annotations", status_code=status.HTTP_201_CREATED, dependencies=Writer)
def annotate(run_id: Id, body: AnnotationCreate, storage: StorageDep) -> dict:
    """An operator's note at a time or over a range of the run."""
    return storage.add_annotations(run_id, [{"t": body.t, "t_end": body.t_end, "kind": "note", "text": body.text}])[0]


@router.get("/{run_id}/hysteresis")
def hysteresis(
    run_id: Id,
    storage: StorageDep,
    x: Literal["T", "R"] = "T",
    y: Literal["theta", "F_sma", "F_ext"] = "theta",
    model_id: int | None = Query(None, ge=1, le=2**62),
) -> dict:
    """The run's y against x split into heating and cooling branches (by dT/dt), and, with a model,
    its prediction error on each branch: what a temperature-only estimator gets wrong."""
    from smasense.estimation.analyses import hysteresis_view

    return hysteresis_view(storage, run_id, x=x, y=y, model_id=model_id)
