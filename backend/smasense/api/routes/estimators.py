"""Estimator routes: fit, list, inspect, activate, calibrate thresholds, download; the T_max sweep."""

from typing import Literal

from fastapi import APIRouter, Query, Request, Response, status

from smasense import limits
from smasense.api.deps import Id, SessionDep, StorageDep, Writer
from smasense.api.schemas import (
    FamilyComparison,
    JobPublic,
    ModelCreate,
    OperatingLimitRequest,
    ThresholdRequest,
)
from smasense.estimation.live_estimator import check_live, live_estimator
from smasense.estimation.registry import Registry

router = APIRouter(tags=["models"])


def _registry(request: Request) -> Registry:
    return Registry(request.app.state.storage)


@router.post("/api/models", status_code=status.HTTP_201_CREATED, dependencies=Writer)
def fit(body: ModelCreate, request: Request) -> dict:
    return _registry(request).fit(kind=body.kind, run_ids=body.run_ids, inputs=body.inputs, degree=body.degree,
                                  folds=body.folds, shuffle=body.shuffle, T_max=body.T_max, regimes=body.regimes,
                                  cold=body.cold, target=body.target, family=body.family,
                                  play_options=body.history.model_dump(exclude_none=True) if body.history else None)


@router.get("/api/models")
def list_models(storage: StorageDep) -> list[dict]:
    return storage.list_models()


@router.get("/api/models/{model_id}")
def get_model(model_id: Id, request: Request) -> dict:
    return _registry(request).get(model_id)


@router.post("/api/models/{model_id}/activate", dependencies=Writer)
def activate(model_id: Id, storage: StorageDep, session: SessionDep) -> dict:
    model = storage.get_model(model_id)
    check_live(model["document"], session.description.layout.columns())
    session.check_estimator_change(model["kind"])          # 409 while a run steers on the active pose model
    record = storage.activate_model(model_id)
    session.estimator = live_estimator(storage, session.description.layout)
    return record


@router.post("/api/models/{model_id}/threshold", dependencies=Writer)
def threshold(model_id: Id, body: ThresholdRequest, request: Request, storage: StorageDep, session: SessionDep) -> dict:
    out = _registry(request).calibrate_threshold(
        model_id, objective=body.objective, contact_floor_N=body.contact_floor_N, high_force_N=body.high_force_N,
        run_ids=body.run_ids, release={"hysteresis": body.hysteresis, "release_fraction": body.release_fraction})
    if out["active"]:
        session.estimator = live_estimator(storage, session.description.layout)
    return out


@router.get("/api/models/{model_id}/download")
def download(model_id: Id, request: Request, format: Literal["json", "c", "py"] = "json") -> Response:
    text, media, name = _registry(request).export(model_id, format)
    return Response(text, media_type=media, headers={"Content-Disposition": f'attachment; filename="{name}"'})


@router.post("/api/analysis/operating-limit", status_code=status.HTTP_202_ACCEPTED, response_model=JobPublic,
             dependencies=Writer)
def operating_limit_sweep(body: OperatingLimitRequest, storage: StorageDep, request: Request) -> dict:
    """The paper's T_max sweep, checked now and run as a job (``GET /api/jobs/{id}``: its result)."""
    from smasense.estimation.analyses import sweep_work

    work = sweep_work(storage, body.run_ids, T_max_from=body.T_max_from, T_max_to=body.T_max_to, step=body.step,
                      degree=body.degree, folds=body.folds, shuffle=body.shuffle, tolerance=body.tolerance,
                      family=body.family, actuator=body.actuator)
    what = f"T_max {body.T_max_from:g}-{body.T_max_to:g} degC on runs {body.run_ids} ({body.family})"
    return request.app.state.jobs.submit("operating_limit", what, work).public()


@router.post("/api/analysis/families", status_code=status.HTTP_202_ACCEPTED, response_model=JobPublic,
             dependencies=Writer)
def families(body: FamilyComparison, storage: StorageDep, request: Request) -> dict:
    """Every family on the same rows and folds, checked now and run as a job (``GET /api/jobs/{id}``): its
    result gives the CV error per fold and per hysteresis branch, fit time, out-of-fold predictions over time.
    Nothing is stored."""
    from smasense.estimation.analyses import families_work

    work = families_work(storage, body.run_ids, kind=body.kind, inputs=body.inputs, target=body.target,
                         degree=body.degree, folds=body.folds, shuffle=body.shuffle, families=body.families,
                         play_options=body.history.model_dump(exclude_none=True) if body.history else None,
                         max_samples=body.max_samples)
    what = f"{', '.join(body.families)} for {body.kind} on runs {body.run_ids}"
    return request.app.state.jobs.submit("families", what, work).public()


@router.get("/api/models/{model_id}/surface")
def surface(model_id: Id, storage: StorageDep,
            n: int = Query(40, ge=5, le=limits.MAX_SURFACE_POINTS, description="grid points per axis")) -> dict:
    """Predictions over a grid of the first two inputs (others at their training centre), with the
    regime that applies at each point: the page's fitted-surface view."""
    from smasense.estimation.analyses import surface_view

    return surface_view(storage, model_id, n=n)
