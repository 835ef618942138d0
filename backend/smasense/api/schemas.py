"""Request and response models (the REST contract of DESIGN.md)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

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
    rig_id: str | None = None


class SimScenario(Strict):
    plate_mm: float | None = Field(None, ge=1.0, le=100.0, description="plate distance from the tip's neutral position, mm; null removes it")
    T_amb_C: float | None = Field(None, ge=-10.0, le=60.0)
    noise: bool | None = None


class SimPush(Strict):
    """A finger push: a force pulse (``force_N``) or a compliant pad pressed in (``mode: "pad"``)."""

    mode: Literal["pulse", "pad"] = "pulse"
    force_N: float | None = Field(None, gt=0.0, le=2.0, description="peak tip force of a pulse, N")
    duration_s: float = Field(..., gt=0.05, le=30.0)
    depth_mm: float | None = Field(None, gt=0.0, le=60.0, description="pad: how far it presses in, mm")
    stiffness_N_per_mm: float = Field(0.8, gt=0.0, le=5.0, description="pad stiffness, N/mm (0.5-1 is a fingertip)")

    @model_validator(mode="after")
    def _what_the_mode_needs(self) -> "SimPush":
        if self.mode == "pulse" and self.force_N is None:
            raise ValueError("a pulse push needs force_N")
        if self.mode == "pad" and self.depth_mm is None:
            raise ValueError("a pad push needs depth_mm")
        return self


class SimFaults(Strict):
    """Injected faults of the simulated rig; omitted fields keep their state."""

    tc_open: bool | None = None
    tc_dropout_prob: float | None = Field(None, ge=0.0, le=1.0)
    camera_lost: bool | None = None
    psu_disconnected: bool | None = None
    current_stuck_A: float | None = Field(None, ge=0.0, le=5.0, description="null un-sticks it")
    tc_nan: bool | None = Field(None, description="the thermocouple reports NaN")
    read_delay_s: float | None = Field(None, ge=0.0, le=5.0, description="each read takes this long in rig time")
    read_hang_s: float | None = Field(None, ge=0.0, le=5.0, description="each read blocks this long in wall time")


class Health(BaseModel):
    status: Literal["ok"]
    session_id: str
    rig: str
    db: str
    version: str


class ThermalFitRequest(Strict):
    run_ids: list[Annotated[int, Field(ge=1, le=2**62)]] = Field(..., min_length=1, max_length=1000)
    input: Literal["V", "P"] = Field("V", description="u: the voltage (the paper's) or the electrical power V i")
