"""Thermal models: fit ``T[k+1] = a1 T[k] + a2 u[k] + a3`` on chosen runs; list; inspect."""

from fastapi import APIRouter, status

from ...experiments import fit_thermal_from_runs
from ..deps import Id, StorageDep, Writer
from ..schemas import ThermalFitRequest

router = APIRouter(prefix="/api/thermal-models", tags=["thermal models"])


@router.post("", status_code=status.HTTP_201_CREATED, dependencies=Writer)
def fit(body: ThermalFitRequest, storage: StorageDep) -> dict:
    return fit_thermal_from_runs(storage, body.run_ids)


@router.get("")
def list_models(storage: StorageDep) -> list[dict]:
    return storage.list_thermal_models()


@router.get("/{model_id}")
def get_model(model_id: Id, storage: StorageDep) -> dict:
    return storage.get_thermal_model(model_id)
