"""Request and response models, all of them in one place (the REST contract of docs/contracts.md).

Enumerations are the services' own (run kinds and states from ``lifecycle``, estimator families from
``estimation.document``), never a second list of the same words.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    StringConstraints,
    ValidationInfo,
    field_validator,
    model_validator,
)

from smasense import limits
from smasense.control import grid
from smasense.estimation.document import Family
from smasense.lifecycle import JobStatus, RunKind, RunStatus


class Strict(BaseModel):
    """A request body: unknown fields, NaN and infinities are refused, and values of the wrong JSON type (``true``
    or ``"3.2"`` for a voltage: strict types, no coercion) too (422 naming the field)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


def _distinct(values: list) -> list:
    seen = set()
    for v in values:
        if v in seen:
            raise ValueError(f"{v} is given more than once (each may appear once)")
        seen.add(v)
    return values


RunId = limits.RecordId
RunIds = Annotated[list[RunId], Field(min_length=1, max_length=limits.MAX_RUN_IDS,
                                      description=f"runs to read, each once (at most {limits.MAX_RUN_IDS})"),
                   AfterValidator(_distinct)]
# a model reads T, R or an angle (the camera's theta, the pose model's theta_hat, the bend sensor's bend), bare
# on a one-coil rig or named for a coil or limb: "T.limb0_fwd"
Input = Annotated[str, StringConstraints(pattern=r"^(T|R|theta|theta_hat|bend)(\.[A-Za-z][A-Za-z0-9_]{0,31})?$")]
Inputs = Annotated[list[Input], Field(min_length=1, max_length=limits.MAX_INPUTS), AfterValidator(_distinct)]
Target = Annotated[str, StringConstraints(pattern=r"^(F_sma|F_ext|theta)(\.[A-Za-z][A-Za-z0-9_]{0,31})?$")]
Degree = Annotated[int, Field(ge=1, le=limits.MAX_DEGREE, description="polynomial degree m")]
Folds = Annotated[int, Field(ge=2, le=limits.MAX_FOLDS, description="cross-validation folds")]
TMax = Annotated[float, Field(ge=limits.T_MAX_RANGE_C[0], le=limits.T_MAX_RANGE_C[1], description="degC")]


Name = Annotated[str, StringConstraints(pattern=r"^[A-Za-z][A-Za-z0-9_]{0,31}$")]
# the enumerations a request names by their string (strict mode would ask for the Python enum itself)
RunKindName = Annotated[RunKind, Field(strict=False)]
FamilyName = Annotated[Family, Field(strict=False)]
FiniteV = Annotated[float, Field(allow_inf_nan=False)]


class OutputCommand(Strict):
    voltage: FiniteV | dict[Name, FiniteV] | None = Field(None, description="commanded voltage, V; on a rig with "
                                                          "several actuators a voltage per named actuator (the "
                                                          "others keep theirs)")
    duty: FiniteV | dict[Name, FiniteV] | None = Field(None, description="on a board rig: PWM duty, 0..1 (per "
                                                       "named actuator on several), the voltage of the same power")

    @model_validator(mode="after")
    def _one(self) -> "OutputCommand":
        if (self.voltage is None) == (self.duty is None):
            raise ValueError("give a voltage or a duty, one of them")
        return self


class RunCreate(Strict):
    kind: RunKindName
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
    n_samples: int = Field(..., description="samples recorded; live while the run runs")
    elapsed_s: float | None = Field(None, description="while it runs: run time of its last sample, s (simulated "
                                    "or real, as the rig's clock)")
    end_reason: str | None = None
    rig_id: str | None = None
    notice: str | None = Field(None, description="on a start: what the start did to the output (the manual "
                               "voltage goes to the floor)")
    supervisor_notice: str | None = Field(None, description="on a babbling start: how its supervisor guards less "
                                          "than the active one (another model, a higher T_max, the reading for the "
                                          "wire); null when it guards as much")
    columns: list[str] | None = Field(None, description="its sample columns: the one-coil contract's, or its rig "
                                      "layout's (<column>.<name>)")
    summary: dict[str, Any] | None = Field(None, description="what the run measured of itself when it ended: "
                                           "tracking error against the camera per angle source, the estimate's "
                                           "drift, the reflex's firings")


class SimScenario(Strict):
    plate_mm: float | None = Field(
        None, ge=1.0, le=100.0, description="plate distance from the tip's neutral position, mm; null removes it"
    )
    T_amb_C: float | None = Field(None, ge=-10.0, le=60.0)
    noise: bool | None = None
    limb: Name | None = Field(None, description="the limb the plate faces (a rig with several limbs)")
    side: Literal[1, -1] = Field(1, description="the side the plate is on: +1 blocks positive theta")
    plate_at_mm: float | None = Field(None, gt=0.0, le=500.0, description="where the plate touches the limb, arc "
                                      "length from the base, mm (null: the tip; the one-coil simulator)")


class SimPush(Strict):
    """A finger push: a force pulse (``force_N``) or a compliant pad pressed in (``mode: "pad"``)."""

    mode: Literal["pulse", "pad"] = "pulse"
    force_N: float | None = Field(None, gt=0.0, le=2.0, description="peak tip force of a pulse, N")
    duration_s: float = Field(..., gt=0.05, le=30.0)
    depth_mm: float | None = Field(None, gt=0.0, le=60.0, description="pad: how far it presses in, mm")
    stiffness_N_per_mm: float = Field(0.8, gt=0.0, le=5.0, description="pad stiffness, N/mm (0.5-1 is a fingertip)")
    limb: Name | None = Field(None, description="the limb pushed (a rig with several limbs)")
    side: Literal[1, -1] = Field(1, description="pad: the side it presses from (+1 pushes toward negative theta)")
    at_mm: float | None = Field(None, gt=0.0, le=500.0, description="where it pushes, arc length from the base, mm "
                                "(default the tip; the one-coil simulator)")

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
    actuator: Name | None = Field(None, description="a rig with several actuators: the coil whose thermocouple "
                                  "or current the fault is on")
    limb: Name | None = Field(None, description="a rig with several limbs: the limb whose camera is lost")


class Health(BaseModel):
    status: Literal["ok"]
    session_id: str
    rig: str
    db: str
    version: str
    foxglove_url: str | None = Field(None, description="the Foxglove live view's WebSocket (serve --foxglove-port), "
                                     "for the Foxglove app's 'Open connection'")


class ThermalFitRequest(Strict):
    run_ids: RunIds
    input: Literal["V", "P"] | None = Field(None, description="u: the voltage (the paper's, the affine model's "
                                            "default) or the electrical power V i (the two-node model's default: "
                                            "Joule heat goes as V^2/R)")
    actuator: Name | None = Field(None, description="a run with several actuators: fit on this actuator's T and u")
    structure: Literal["affine", "two_node"] = Field("affine", description="affine: the paper's model of the reading; "
                                                     "two_node: the wire and the thermocouple's junction, with the "
                                                     "wire's observer (T_wire_hat), as well")
    junction_share: float | None = Field(None, gt=0.0, le=1.0, description="two_node: the junction's steady share of "
                                         "the wire's rise, which the thermocouple cannot tell (default 0.33: the "
                                         "smallest of the lab's coils, docs/thermal.md)")


class SupervisorActivate(Strict):
    T_max: TMax = Field(..., description="degC; below the hard trip")
    gamma: float = Field(0.8, gt=0.0, le=1.0)
    lead_s: float | None = Field(None, ge=0.0, le=60.0, description="thermocouple lag compensation, s: the law "
                                 "bounds T + lead_s dT/dt. Default: the rig's thermocouple lag (GET /api/rig, "
                                 "rig.thermocouple_lag_s; 0 with guard wire); 0: the paper's law as written")
    actuator: Name | None = Field(None, description="a rig with several actuators: the one this supervisor guards")
    guard: Literal["thermocouple", "wire"] = Field("thermocouple", description="the temperature the law bounds: the "
                                                   "thermocouple's reading (the paper's) or the wire's estimate "
                                                   "(a two_node model)")


class HistoryOptions(Strict):
    driver: Annotated[str, StringConstraints(pattern=r"^(T|R)(\.[A-Za-z][A-Za-z0-9_]{0,31})?$")] | None = Field(
        None, description="the input driving the play operators; default the first T input, else the first R")
    radii: list[Annotated[float, Field(gt=0.0, le=1000.0)]] | None = Field(
        None, min_length=1, max_length=8, description="play radii in the driver's unit (degC or ohm)")


class ModelCreate(Strict):
    kind: Literal["no_contact", "contact_force", "pose"] = Field(..., description="pose: theta from T and R alone "
                                                                 "(fills theta_hat live once active)")
    run_ids: RunIds
    inputs: Inputs = Field(["T", "R", "theta"], description="columns the model reads")
    degree: Degree = 3
    folds: Folds = Field(3, description="contiguous cross-validation folds (shuffled with shuffle)")
    shuffle: bool = False
    T_max: TMax | None = Field(None, description="degC; train on samples at or below it")
    regimes: Literal["auto", "none", "split"] = "auto"
    cold: dict[Literal["T", "R"], dict[Literal["lt", "gt"], float]] | None = Field(
        None, description="cold-regime bounds; default T < 100, R > 1.7")
    target: Target | None = Field(
        None,
        examples=["F_sma", "F_ext", "theta"],
        description="default: F_sma (no_contact), F_ext "
        "(contact_force), theta (pose); a no_contact fit of "
        "theta is stored as a pose model",
    )
    family: FamilyName = Field(
        Family.POLY, description="poly: the paper's polynomial; history: polynomial over the inputs and play-operator "
        "features; gbm: gradient-boosted trees and mlp: a small neural network, both on those same features")
    history: HistoryOptions | None = Field(None, description="the play operators (history, gbm, mlp); default: "
                                           "driven by T (else R) with radii 2.5 and 7.5 degC (0.01 and 0.03 ohm)")


class ThresholdRequest(Strict):
    objective: Literal["f1", "precision"] = "f1"
    contact_floor_N: float = Field(0.02, gt=0.0, le=5.0, description="ground truth: contact when F_ext is above this")
    high_force_N: Annotated[float, Field(gt=0.0, le=100.0)] | Literal["auto"] | None = Field(
        "auto",
        description="ground truth of 'high' contact, N; 'auto': the 80th percentile of F_ext in contact; null: two levels",  # noqa: E501
    )
    run_ids: RunIds | None = Field(None, description="default: the training runs, with out-of-fold predictions")
    hysteresis: float = Field(1.0, gt=0.0, le=1.0, description="leave a level below this x its threshold")
    release_fraction: float | None = Field(
        None, gt=0.0, lt=1.0, description="leave contact once a falling F_hat is this fraction below its peak"
    )


class OperatingLimitRequest(Strict):
    run_ids: RunIds
    T_max_from: TMax = Field(60.0, description="degC; the sweep's first T_max")
    T_max_to: TMax = Field(130.0, description="degC; the sweep's last T_max")
    step: float = Field(5.0, ge=0.1, le=limits.T_MAX_RANGE_C[1],
                        description=f"degC between swept T_max values (at most {limits.MAX_SWEEP_LEVELS} of them)")
    degree: int = Field(3, ge=1, le=limits.MAX_SWEEP_DEGREE, description="polynomial degree m")
    folds: Folds = 3
    shuffle: bool = False
    tolerance: float = Field(0.25, ge=0.0, le=10.0, description="how much worse {R, theta} may be than {T, theta}")
    family: FamilyName = Field(
        Family.POLY,
        description="the estimator family swept (history features driven by T for {T, theta}, by R for {R, theta})",
    )
    actuator: Name | None = Field(None, description="runs with several actuators: sweep this actuator's T and R "
                                  "(with its limb's theta and F_ext)")


class FamilyComparison(Strict):
    kind: Literal["no_contact", "contact_force"]
    run_ids: RunIds
    inputs: Inputs = Field(["T", "R", "theta"], description="columns every family reads")
    target: Target | None = Field(None, examples=["F_sma", "F_ext", "theta"],
                                  description="default: the kind's force (a limb's: F_ext.limb0)")
    degree: Degree = Field(3, description="polynomial degree m (poly, history)")
    folds: Folds = Field(3, description="the same contiguous (or shuffled) folds for every family")
    shuffle: bool = False
    families: Annotated[list[FamilyName], Field(min_length=1, max_length=limits.MAX_FAMILIES),
                        AfterValidator(_distinct)] = Field(list(Family), description="each at most once")
    history: HistoryOptions | None = None
    max_samples: int = Field(
        24000, ge=100, le=500_000, description="every k-th row beyond this (the same rows for all)"
    )


class AnnotationCreate(Strict):
    t: float = Field(..., ge=0.0, le=1e9, description="on the run's sample clock (its t column), s")
    t_end: float | None = Field(
        None, ge=0.0, le=1e9, description="end of a range on the same clock, s; null for a moment"
    )
    text: str = Field(..., min_length=1, max_length=2000)

    @model_validator(mode="after")
    def _range(self):
        if self.t_end is not None and self.t_end < self.t:
            raise ValueError("t_end must not be before t")
        return self


class CampaignCreate(Strict):
    plate_mm: Annotated[list[Annotated[float, Field(ge=1.0, le=100.0)]], AfterValidator(_distinct)] = Field(
        list(grid.PLATES_MM), min_length=1, max_length=limits.MAX_CAMPAIGN_RUNS, description="mm, each once")
    T_max: Annotated[list[TMax], AfterValidator(_distinct)] = Field(
        list(grid.T_MAX_C), min_length=1, max_length=limits.MAX_CAMPAIGN_RUNS, description="degC, each once")
    params: dict = Field(default_factory=dict, description="babbling parameters shared by every run")
    limb: Name | None = Field(None, description="a rig with several limbs: the limb the plates face and that "
                              "babbles (the others are held at their floor)")
    side: Literal[1, -1] = Field(1, description="the side of the limb the plates are on (+1 blocks positive theta)")
    plate_at_mm: float | None = Field(None, gt=0.0, le=500.0, description="where the plates touch the limb, arc "
                                      "length from its base, mm (default the tip)")

    @field_validator("T_max")
    @classmethod
    def _grid_size(cls, T_max: list[float], info: ValidationInfo) -> list[float]:
        cells = len(info.data.get("plate_mm") or ()) * len(T_max)
        if cells > limits.MAX_CAMPAIGN_RUNS:
            raise ValueError(f"{cells} runs (plates x T_max): at most {limits.MAX_CAMPAIGN_RUNS}")
        return T_max


# --- GET /api/rig ---------------------------------------------------------------------------------
class Closed(BaseModel):
    """A response part whose fields are all listed: a field the server adds without listing it here
    fails the response (and the tests), instead of vanishing from it."""

    model_config = ConfigDict(extra="forbid")


class RigInfo(BaseModel):
    """The rig's description; rig kinds add their own details (seed, plate, channel, camera tags)."""

    model_config = ConfigDict(extra="allow")
    kind: str
    name: str
    V_min_V: float
    V_max_V: float
    has_force_plate: bool
    has_bend: bool = Field(False, description="a bend sensor per limb: the bend columns, theta_source bend")
    A_s_C: float | None = Field(None, description="the alloy's austenite start, degC: the thermocouple's check "
                                "against the resistance")
    thermocouple_lag_s: float | None = Field(None, description="the junction's lag behind the wire, s: the "
                                             "supervisor's default lead_s (0: unknown)")
    layout: dict[str, Any] = Field(..., description="its actuators (name, limb, side) and limbs (name, actuators, "
                                   "angle source)")


class SupervisorInfo(Closed):
    T_max: float = Field(..., description="degC")
    gamma: float
    input: Literal["V", "P"]
    lead_s: float
    guard: Literal["thermocouple", "wire"] = Field(..., description="the temperature the law bounds")
    structure: Literal["affine", "two_node"] = Field(..., description="two_node: the wire is estimated (T_wire_hat)")
    thermal_model_id: int | None = None


class Supervisors(Closed):
    active: SupervisorInfo | None = Field(..., description="the loop's own (manual output, runs naming no model)")
    limiting: bool = Field(..., description="the last tick's command was lowered by a supervisor")
    run: SupervisorInfo | None = Field(..., description="the running run's own")


class Safety(Closed):
    output: Literal["live", "faulted", "lost", "off"] = Field(..., description="the interlock's state")
    rig_lost: bool
    output_off: bool
    faults: int = Field(..., description="faults raised since start-up")
    blind_ticks: int
    watchdog_trips: int
    watchdog_s: float
    overrun_limit_s: float


class RunProgress(BaseModel):
    """The running run: its sample count so far, and its plan's progress (plan-specific fields)."""

    model_config = ConfigDict(extra="forbid")
    id: int
    kind: RunKind
    n_samples: int
    theta_source: Literal["camera", "bend", "estimate"] = Field("camera", description="the angle its controller reads")
    progress: dict[str, float | int | str | dict[str, float | None] | None] | None = Field(None, description=(
        "plan-specific: elapsed_s, total_s, the setpoint (per limb on a rig with several), the step and "
        "its actuator"))


class RecorderInfo(Closed):
    written: int
    dropped: int
    errors: int
    backlog: int
    max_backlog: int
    storage_waits: int


class ViewerInfo(Closed):
    id: int
    queued: int
    max_messages: int
    seq: int
    dropped_messages: int
    dropped_rows: int
    max_hz: float | None


class StreamCounters(Closed):
    messages: int
    encodings: int
    nonfinite_values: int
    flush_errors: int
    sink_errors: int = Field(0, description="failures of another consumer of the stream (the Foxglove server)")
    pending: int
    viewers: int


class Access(Closed):
    writes_need_token: bool
    viewing_needs_token: bool


class ActuatorSupervisor(Closed):
    active: dict[str, Any] | None = Field(..., description="its active supervisor (thermal model, T_max, gamma)")
    run: dict[str, Any] | None = Field(..., description="the running run's supervisor of this actuator")
    limiting: bool = Field(..., description="the last tick's command to it was lowered")


class ActuatorState(Closed):
    name: str
    limb: str
    side: int
    manual_V: float
    supervisor: ActuatorSupervisor
    T: float | None = Field(..., description="its last valid thermocouple reading, degC")
    R: float | None = Field(..., description="its last trusted resistance, ohm")
    floor_V: float = Field(..., description="the voltage that keeps the current floor flowing through it")
    blind_ticks: int


class ReflexRequest(Strict):
    """Arm the contact reflex of one limb: its heating to the floor while ``F_hat`` exceeds ``limit_N``."""

    limit_N: float = Field(..., gt=0.0, le=10.0, description="the estimated external force that cuts the heating, N")
    limb: Name | None = Field(None, description="the limb (default: the rig's only limb)")
    release_fraction: float = Field(0.8, gt=0.0, le=1.0, description="heating resumes once F_hat falls below "
                                    "this fraction of the limit")
    onset_N: float = Field(0.01, gt=0.0, le=1.0, description="the force plate's contact onset, N (for the "
                           "detection latency)")
    hold_s: float = Field(10.0, ge=0.0, le=600.0, description="the least time a cut lasts, s: the estimate may "
                          "fall before the force the wire holds does")
    confirm_s: float = Field(0.0, ge=0.0, le=5.0, description="the estimate must stay over the limit this long, s, "
                             "before the cut (0: the first tick over it cuts)")
    retract: bool = Field(False, description="on a limb with a coil on each side: also drive the coils opposite the "
                          "contact for a bounded pulse, through their own supervisor, to pull the limb off")
    retract_V: float | None = Field(None, gt=0.0, le=100.0, description="the retracting coils' nominal voltage "
                                    "(default: the supply's maximum; the pull of each coil ends once its resistance "
                                    "has fallen retract_R_drop below its start)")
    retract_s: float = Field(2.0, gt=0.0, le=10.0, description="the pulse's length at most, s (it ends with the cut)")
    retract_R_drop: float = Field(0.08, gt=0.0, lt=0.5, description="a pulling coil stops once its resistance is this "
                                  "fraction below its value at the pulse's start: its wire has transformed")


class ReflexState(BaseModel):
    """The armed reflexes by limb, each with its limit, whether it cuts now, and its latest firings
    (times in s; detection latency from the plate's onset, cut latency from the reading to the floored command)."""

    armed: dict[str, dict[str, Any]]
    limbs: list[str]
    warning: str | None = Field(None, description="on arming: a limit below the contact model's calibrated "
                                "threshold, where its estimate's noise alone will fire the reflex")


class CameraSpikes(Closed):
    held: int = Field(..., description="frames that jumped more than 2 deg from the last accepted one, held a tick")
    rejected: int = Field(..., description="held frames the next one did not confirm: dropped as outliers")


class RigState(Closed):
    """``GET /api/rig``: the live session's state and the rig's description."""

    session_id: str
    rig_id: str
    rig: RigInfo
    layout: dict[str, Any] = Field(..., description="the rig's actuators and limbs (as rig.layout)")
    rate_hz: float
    achieved_rate_hz: float | None
    cpu_fraction: float = Field(..., description="the loop thread's CPU time over wall time")
    ticks: int
    overruns: int
    tick_errors: int
    manual_V: dict[str, float] = Field(..., description="the operator's voltage per actuator (one coil: "
                                       "{\"coil\": V})")
    fault: str | None
    estimator: dict[str, Any] | None
    camera: dict[str, CameraSpikes] = Field(..., description="each limb's camera frames held back a tick and "
                                            "dropped as lone outliers (docs/contracts.md)")
    supervisor: Supervisors
    safety: Safety
    run: RunProgress | None
    last_sample: dict[str, float | int | None] | None
    columns: list[str]
    units: dict[str, str]
    contact_levels: list[str]
    recorder: RecorderInfo
    viewers: list[ViewerInfo]
    stream: StreamCounters
    access: Access
    sim: dict[str, Any] | None = Field(
        None, description="the simulator's or the emulator's scenario; absent on hardware"
    )
    io: dict[str, dict[str, float | int | None]] | None = Field(None, description="hardware: time per instrument call")
    board: dict[str, Any] | None = Field(None, description="a board rig (docs/firmware.md): each channel's applied "
                                         "duty, its trips, the sample lines lost and the lines garbled each way")
    actuators: list[ActuatorState] = Field(..., description="each actuator's supervisor, temperature, "
                                           "resistance and floor (one on a one-coil rig)")
    reflex: "ReflexState"


class JobProgress(Closed):
    done: int = Field(..., description="steps done (a fit, a swept level, a least-squares start)")
    total: int | None = Field(..., description="steps in all, once known")
    stage: str = Field(..., description="what the job is doing")


class JobPublic(Closed):
    """A long analysis run on the server's job thread: ``POST`` answers 202 with it; follow it with
    ``GET /api/jobs/{id}`` until its status is final; its ``result`` is what the request used to answer."""

    id: int
    kind: str = Field(..., description="families, operating_limit or twin_fit")
    what: str
    status: JobStatus
    progress: JobProgress
    cancel_requested: bool
    created_s: float = Field(..., description="when it was asked for, Unix time (s)")
    elapsed_s: float | None = Field(..., description="how long it has run (s); null while queued")
    error: str | None = Field(..., description="why it failed")
    field: str | None = Field(..., description="the request's field the error is about, as a 422 names it")
    result: Any = Field(None, description="the analysis, once completed (absent from the list)")


class TwinFitRequest(Strict):
    """Fit the twin's free parameters to stored runs of the two-limb rig (docs/twin.md)."""

    run_ids: RunIds = Field(..., description="runs of the two-limb rig with PWM duty commands (ezloophw imports)")
    starts: int = Field(4, ge=1, le=16, description="least-squares starts, run in parallel")
    max_evaluations: int = Field(60, ge=1, le=500, description="function evaluations per start")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="draws the starts after the first")

