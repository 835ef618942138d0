"""Estimator routes: fit, list, inspect, activate, calibrate thresholds, download; the T_max sweep."""

from typing import Annotated, Literal

from fastapi import APIRouter, Request, Response, status
from pydantic import BaseModel, ConfigDict, Field

from ...estimation.live import LiveEstimator
from ...models import Registry
from ..deps import Id, SessionDep, StorageDep, Writer

router = APIRouter(tags=["models"])


class HistoryOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")
    driver: Literal["T", "R"] | None = Field(None, description="the input driving the play operators; default T, else R")
    radii: list[Annotated[float, Field(gt=0.0, le=1000.0)]] | None = Field(
        None, min_length=1, max_length=8, description="play radii in the driver's unit (degC or ohm)")


class ModelCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["no_contact", "contact_force"]
    run_ids: list[Annotated[int, Field(ge=1, le=2**62)]] = Field(..., min_length=1)
    inputs: list[str] = Field(["T", "R", "theta"], description="columns the polynomial reads")
    degree: int = Field(3, description="polynomial degree m")
    folds: int = Field(3, description="contiguous cross-validation folds")
    shuffle: bool = False
    T_max: float | None = None
    regimes: Literal["auto", "none", "split"] = "auto"
    cold: dict[str, dict[str, float]] | None = Field(None, description="cold-regime bounds; default T < 100, R > 1.7")
    target: Literal["F_sma", "F_ext", "theta"] | None = Field(None, description="default: F_sma (no_contact), F_ext "
                                                               "(contact_force); theta makes a no_contact pose model")
    family: Literal["poly", "history", "gbm", "mlp"] = Field(
        "poly", description="poly: the paper's polynomial; history: polynomial over the inputs and play-operator "
        "features; gbm: gradient-boosted trees and mlp: a small neural network, both on those same features")
    history: HistoryOptions | None = Field(None, description="the play operators (history, gbm, mlp); default: "
                                           "driven by T (else R) with radii 2.5 and 7.5 degC (0.01 and 0.03 ohm)")


class ThresholdRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    objective: Literal["f1", "precision"] = "f1"
    contact_floor_N: float = Field(0.02, gt=0.0, le=5.0, description="ground truth: contact when F_ext is above this")
    high_force_N: float | Literal["auto"] | None = Field(
        "auto", description="ground truth of 'high' contact, N; 'auto': the 80th percentile of F_ext in contact; null: two levels")
    run_ids: list[Annotated[int, Field(ge=1, le=2**62)]] | None = Field(
        None, description="default: the training runs, with out-of-fold predictions")
    hysteresis: float = Field(1.0, gt=0.0, le=1.0, description="leave a level below this x its threshold")
    release_fraction: float | None = Field(None, gt=0.0, lt=1.0,
                                           description="leave contact once a falling F_hat is this fraction below its peak")


def _registry(request: Request) -> Registry:
    return Registry(request.app.state.storage)


@router.post("/api/models", status_code=status.HTTP_201_CREATED, dependencies=Writer)
def fit(body: ModelCreate, request: Request) -> dict:
    return _registry(request).fit(kind=body.kind, run_ids=body.run_ids, inputs=body.inputs, degree=body.degree,
                                  folds=body.folds, shuffle=body.shuffle, T_max=body.T_max, regimes=body.regimes,
                                  cold=body.cold, target=body.target, family=body.family,
                                  history=body.history.model_dump(exclude_none=True) if body.history else None)


@router.get("/api/models")
def list_models(storage: StorageDep) -> list[dict]:
    return storage.list_models()


@router.get("/api/models/{model_id}")
def get_model(model_id: Id, request: Request) -> dict:
    return _registry(request).get(model_id)


@router.post("/api/models/{model_id}/activate", dependencies=Writer)
def activate(model_id: Id, storage: StorageDep, session: SessionDep) -> dict:
    record = storage.activate_model(model_id)
    session.estimator = LiveEstimator.from_active(storage.active_models())
    return record


@router.post("/api/models/{model_id}/threshold", dependencies=Writer)
def threshold(model_id: Id, body: ThresholdRequest, request: Request, storage: StorageDep, session: SessionDep) -> dict:
    out = _registry(request).calibrate_threshold(model_id, objective=body.objective, contact_floor_N=body.contact_floor_N,
                                                 high_force_N=body.high_force_N, run_ids=body.run_ids)
    doc = storage.get_model(model_id)["document"]
    doc["classifier"]["release"] = {"hysteresis": body.hysteresis, "release_fraction": body.release_fraction}
    storage.update_model_document(model_id, doc)
    out["classifier"] = doc["classifier"]
    if out["active"]:
        session.estimator = LiveEstimator.from_active(storage.active_models())
    return out


@router.get("/api/models/{model_id}/download")
def download(model_id: Id, request: Request, format: Literal["json", "c", "py"] = "json") -> Response:
    text, media, name = _registry(request).export(model_id, format)
    return Response(text, media_type=media, headers={"Content-Disposition": f'attachment; filename="{name}"'})


class OperatingLimitRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    run_ids: list[Annotated[int, Field(ge=1, le=2**62)]] = Field(..., min_length=1)
    T_max_from: float = 60.0
    T_max_to: float = 130.0
    step: float = 5.0
    degree: int = Field(3, ge=1, le=6)
    folds: int = Field(3, ge=2, le=20)
    shuffle: bool = False
    tolerance: float = Field(0.25, ge=0.0, le=10.0, description="how much worse {R, theta} may be than {T, theta}")
    family: Literal["poly", "history", "gbm", "mlp"] = Field("poly", description="the estimator family swept "
                                                             "(history features driven by T for {T, theta}, by R for {R, theta})")


@router.post("/api/analysis/operating-limit", dependencies=Writer)
def operating_limit_sweep(body: OperatingLimitRequest, storage: StorageDep) -> dict:
    from ...models import operating_limit

    return operating_limit(storage, body.run_ids, T_max_from=body.T_max_from, T_max_to=body.T_max_to, step=body.step,
                           degree=body.degree, folds=body.folds, shuffle=body.shuffle, tolerance=body.tolerance,
                           family=body.family)


class FamilyComparison(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["no_contact", "contact_force"]
    run_ids: list[Annotated[int, Field(ge=1, le=2**62)]] = Field(..., min_length=1, max_length=1000)
    inputs: list[str] = Field(["T", "R", "theta"], description="columns every family reads")
    target: Literal["F_sma", "F_ext", "theta"] | None = Field(None, description="default: the kind's force")
    degree: int = Field(3, ge=1, le=8, description="polynomial degree m (poly, history)")
    folds: int = Field(3, ge=2, le=20, description="the same contiguous (or shuffled) folds for every family")
    shuffle: bool = False
    families: list[Literal["poly", "history", "gbm", "mlp"]] = Field(["poly", "history", "gbm", "mlp"], min_length=1)
    history: HistoryOptions | None = None
    max_samples: int = Field(24000, ge=100, le=500000, description="every k-th row beyond this (the same rows for all)")


@router.post("/api/analysis/families", dependencies=Writer)
def families(body: FamilyComparison, storage: StorageDep) -> dict:
    """Every family on the same rows and folds: CV error per fold and per hysteresis branch, fit time,
    out-of-fold predictions over time. Nothing is stored."""
    from ...models import compare_families

    return compare_families(storage, body.run_ids, kind=body.kind, inputs=body.inputs, target=body.target,
                            degree=body.degree, folds=body.folds, shuffle=body.shuffle, families=body.families,
                            history=body.history.model_dump(exclude_none=True) if body.history else None,
                            max_samples=body.max_samples)


@router.get("/api/models/{model_id}/surface")
def surface(model_id: Id, storage: StorageDep, n: int = 40) -> dict:
    """Predictions over a grid of the first two inputs (others at their training centre), with the
    regime that applies at each point: the page's fitted-surface view."""
    from ...models import surface_view

    return surface_view(storage, model_id, n=n)
