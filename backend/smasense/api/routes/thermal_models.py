"""Thermal models: fit ``T[k+1] = a1 T[k] + a2 u[k] + a3`` (and, asked, the two-node model of the wire and
the junction) on chosen runs; list; inspect; make one the loop's supervisor, guarding the reading or the wire."""

from fastapi import APIRouter, Query, status

from smasense.api.deps import Id, SessionDep, StorageDep, Writer
from smasense.api.schemas import SupervisorActivate, ThermalFitRequest
from smasense.experiments.supervision import (
    activate_supervisor,
    deactivate_supervisor,
    fit_thermal_from_runs,
)

router = APIRouter(prefix="/api/thermal-models", tags=["thermal models"])


@router.post("", status_code=status.HTTP_201_CREATED, dependencies=Writer)
def fit(body: ThermalFitRequest, storage: StorageDep) -> dict:
    return fit_thermal_from_runs(storage, body.run_ids, body.input, actuator=body.actuator, structure=body.structure,
                                 junction_share=body.junction_share)


@router.get("")
def list_models(storage: StorageDep) -> list[dict]:
    return storage.list_thermal_models()


@router.post("/deactivate", dependencies=Writer)
def deactivate(session: SessionDep, actuator: str | None = Query(None, max_length=32, description=(
        "a rig with several actuators: release this one's supervisor only (default: every one)"))) -> dict:
    """Release the loop's supervisor: manual output is bounded by the hard trip alone again."""
    return deactivate_supervisor(session, actuator)


@router.get("/{model_id}")
def get_model(model_id: Id, storage: StorageDep) -> dict:
    return storage.get_thermal_model(model_id)


@router.post("/{model_id}/activate", dependencies=Writer)
def activate(model_id: Id, body: SupervisorActivate, session: SessionDep) -> dict:
    """Make this model the loop's supervisor, ``u = min(u_nom, gamma u*)``, for manual output and any
    run that names no model of its own. ``guard`` says what it bounds: the thermocouple's reading (the
    paper's law) or the wire's estimate (a two-node model's)."""
    return activate_supervisor(session, model_id, body.T_max, body.gamma, body.lead_s, actuator=body.actuator,
                               guard=body.guard)
