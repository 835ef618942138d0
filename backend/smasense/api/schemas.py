"""Request and response models (the REST contract of DESIGN.md)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

RunKind = Literal["babbling", "thermal_calibration", "manual", "contact_test", "imported"]
RunStatus = Literal["pending", "running", "completed", "stopped", "aborted", "interrupted", "failed"]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class OutputCommand(Strict):
    voltage: float = Field(..., description="commanded voltage, V", allow_inf_nan=False)


class RunCreate(Strict):
    kind: RunKind
    params: dict[str, Any] = Field(default_factory=dict)


class RunPublic(BaseModel):
    id: int
    kind: str
    status: RunStatus
    created_at: str | None
    started_at: str | None
    ended_at: str | None
    params: dict[str, Any]
    rig: dict[str, Any]
    thermal_model: dict[str, Any] | None = None
    estimator: dict[str, Any] | None = None
    units: dict[str, str] | None = None
    n_samples: int
    end_reason: str | None = None


class SimScenario(Strict):
    plate_mm: float | None = Field(None, ge=1.0, le=100.0, description="plate distance from the tip's neutral position, mm; null removes it")
    T_amb_C: float | None = Field(None, ge=-10.0, le=60.0)
    noise: bool | None = None


class SimPush(Strict):
    force_N: float = Field(..., gt=0.0, le=2.0)
    duration_s: float = Field(..., gt=0.05, le=30.0)


class Health(BaseModel):
    status: Literal["ok"]
    session_id: str
    rig: str
    db: str
    version: str
