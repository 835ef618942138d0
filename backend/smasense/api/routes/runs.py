"""Run routes: start, list, inspect, stop, export samples."""

from typing import Literal

from fastapi import APIRouter, Query, Response, status
from fastapi.responses import StreamingResponse

from ...columns import COLUMNS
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
def samples(run_id: Id, storage: StorageDep, format: Literal["csv", "parquet", "json"] = "csv"):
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


@router.get("/{run_id}/hysteresis")
def hysteresis(run_id: Id, storage: StorageDep, x: Literal["T", "R"] = "T", y: Literal["theta", "F_sma", "F_ext"] = "theta",
               model_id: int | None = Query(None, ge=1, le=2**62)) -> dict:
    """The run's y against x split into heating and cooling branches (by dT/dt), and, with a model,
    its prediction error on each branch: what a temperature-only estimator gets wrong."""
    import numpy as np

    from ...estimation.document import model_from_document
    from ...estimation.hysteresis import branch_gap, branches
    from ...experiments import ParamError

    rows = storage.samples(run_id) if storage.get_run(run_id) else []
    col = lambda c: np.array([np.nan if r[c] is None else r[c] for r in rows], dtype=float)
    t, X, Y, T = col("t"), col(x), col(y), col("T")
    if not np.isfinite(X).any() or not np.isfinite(Y).any():
        raise ParamError(x if not np.isfinite(X).any() else y, f"run {run_id} has no {x}/{y} data")
    br = branches(t, T)
    ok = np.isfinite(X) & np.isfinite(Y)
    stride = max(1, int(ok.sum()) // 4000)
    pick = np.flatnonzero(ok)[::stride]
    lo, hi = np.nanpercentile(Y, 5), np.nanpercentile(Y, 95)
    out = {"run_id": run_id, "x": x, "y": y, "points": {"x": X[pick].tolist(), "y": Y[pick].tolist(),
                                                        "branch": br[pick].tolist(), "t": t[pick].tolist()},
           "gap": branch_gap(X, Y, br, np.linspace(lo, hi, 8), tol=max((hi - lo) / 16, 1e-9))}
    if model_id is not None:
        doc = storage.get_model(model_id)["document"]
        if doc["target"] != y:
            raise ParamError("model_id", f"model {model_id} predicts {doc['target']}, not {y}")
        cols = {c: col(c) for c in doc["inputs"]}
        A = np.column_stack([cols[c] for c in doc["inputs"]])
        good = np.all(np.isfinite(A), axis=1) & np.isfinite(Y)
        pred = np.full(len(Y), np.nan)
        pred[good] = model_from_document(doc).predict(A[good])
        err = pred - Y
        out["model"] = {"id": model_id, "inputs": doc["inputs"], "predicted": pred[pick].tolist(),
                        "mean_error_heating": float(np.nanmean(err[good & (br > 0)])) if (good & (br > 0)).any() else None,
                        "mean_error_cooling": float(np.nanmean(err[good & (br < 0)])) if (good & (br < 0)).any() else None,
                        "mae": float(np.nanmean(np.abs(err[good])))}
    return out
