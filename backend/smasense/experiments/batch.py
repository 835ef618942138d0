"""Batch simulation: run a plan on a simulated rig as fast as the machine allows (no server).

Each tick is the live session's (:class:`~smasense.control.tick.ControlTick`), so a batch dataset is
what the same plan would have recorded through the server, on a rig of one coil or of several.
"""

from __future__ import annotations

import logging
from typing import Callable

from smasense.columns import Sample, sample_columns
from smasense.control.limb_plans import BabblingPlan, LimbBabblingParams
from smasense.control.plans import (
    BabblingParams,
    Plan,
    PressTestPlan,
    ThermalCalibrationParams,
    ThermalCalibrationPlan,
)
from smasense.control.reflex import ReflexArm
from smasense.control.supervisor import Supervisor
from smasense.control.thermal import (
    ThermalFit,
    ThermalModel,
    fit_thermal_model,
    model_input,
)
from smasense.control.tick import ControlTick, TickEstimator
from smasense.control.trip import HardTrip
from smasense.rig.base import Rig, SimClock
from smasense.rig.sim import SimParams, SimulatedRig
from smasense.rig.sim.rig import built_in

log = logging.getLogger(__name__)


def run_plan(
    rig: Rig,
    plan: Plan,
    *,
    rate_hz: float,
    supervisor: Supervisor | None = None,
    supervisors: dict[str, Supervisor] | None = None,
    trip: HardTrip | None = None,
    current_floor_A: float = 0.2,
    estimator: TickEstimator | None = None,
    progress: Callable[[float], None] | None = None,
    reflex: ReflexArm | None = None,
) -> tuple[list[Sample], str]:
    """Tick ``plan`` on ``rig`` until it is done or a fault ends it; returns samples and the end reason.

    Each tick is :meth:`ControlTick.tick`, the server loop's own, with the same ``estimator``
    (a :class:`~smasense.estimation.live.LiveEstimator`) when one is given, the angle the plan's
    ``theta_source`` names, and the contact ``reflex`` when one is armed. ``supervisors`` bound each
    actuator by name; ``supervisor`` is the one actuator's on a rig of one.
    """
    control = ControlTick(rig.describe(), trip or HardTrip(), current_floor_A)
    if supervisor is not None:
        (only,) = control.steps
        supervisors = {only: supervisor}
    angle = getattr(plan, "angle_column", "theta")   # the base column its controller reads (theta_source)

    def tick(reading, t):
        cut = None if reflex is None else (lambda sample: (reflex.reflex.limb,) if reflex.cut(t, sample) else ())
        return control.tick(reading, t_run_s=t, plan=plan, supervisors=supervisors, estimator=estimator, angle=angle,
                            cut=cut)

    period = 1.0 / rate_hz
    t0 = rig.clock.now()
    samples: list[Sample] = []
    k = 0
    reason = "completed"
    while True:
        t = k * period
        rig.clock.sleep_until(t0 + t)
        result = tick(rig.read(), t)
        rig.apply(result.u)
        sample = result.sample
        sample["t"] = round(t, 9)
        samples.append(sample)
        if result.fault is not None:
            reason = f"fault: {result.fault}"
            break
        if plan.done(t):
            break
        k += 1
        if progress is not None and k % 200 == 0:
            progress(t)
    return samples, reason


def new_sim_rig(seed: int | None, *, plate_mm: float | None = None, params: SimParams | None = None,
                instrument_seed: int | None = None, plate_at_mm: float | None = None) -> SimulatedRig:
    """A simulated rig on a virtual clock. Rigs with the same ``instrument_seed`` share the supply's and
    thermocouple's calibration errors, as one bench's runs do; the noise follows ``seed``. ``plate_at_mm``:
    where the plate touches the limb (None: the tip)."""
    rig = SimulatedRig(params, seed=seed, clock=SimClock(None), plate_mm=plate_mm, instrument_seed=instrument_seed)
    if plate_at_mm is not None:
        rig.set_scenario(plate_at_mm=plate_at_mm)
    return rig

def calibrate_thermal(rig: SimulatedRig, *, rate_hz: float = 20.0, params: ThermalCalibrationParams | None = None,
                      progress=None, input: str = "V") -> tuple[ThermalFit, list[Sample]]:
    plan = ThermalCalibrationPlan(params or ThermalCalibrationParams(), rig.describe().V_max_V)
    samples, _ = run_plan(rig, plan, rate_hz=rate_hz, progress=progress)
    return fit_thermal_samples(samples, rate_hz, input), samples

def fit_thermal_samples(samples: list[Sample], rate_hz: float, input: str = "V") -> ThermalFit:
    cols = sample_columns(samples, ("T", "u", "R"))
    return fit_thermal_model(cols["T"], model_input(cols["u"], cols["R"], input), 1.0 / rate_hz, input=input)

def simulate_babbling(
    params: BabblingParams,
    *,
    seed: int,
    rate_hz: float = 20.0,
    thermal_model: ThermalModel | None = None,
    sim_params: SimParams | None = None,
    estimator: TickEstimator | None = None,
    progress=None,
    instrument_seed: int | None = None,
    plate_at_mm: float | None = None,
) -> tuple[list[Sample], dict]:
    """A babbling dataset; without a thermal model one is calibrated first on the same instrument."""
    rig = new_sim_rig(seed, plate_mm=params.plate_mm, params=sim_params, instrument_seed=instrument_seed,
                      plate_at_mm=plate_at_mm)
    info: dict = {}
    if thermal_model is None:
        cal_rig = new_sim_rig(seed + 1_000_003, params=sim_params, instrument_seed=instrument_seed)
        fit, _ = calibrate_thermal(cal_rig, rate_hz=rate_hz)
        thermal_model = fit.model
        info["thermal_fit"] = {"a1": fit.model.a1, "a2": fit.model.a2, "a3": fit.model.a3,
                               "dt_s": fit.model.dt_s, "rmse_C": fit.rmse_C}
    supervisor = Supervisor(thermal_model, params.T_max, params.gamma, params.lead_s)
    plan = BabblingPlan(params, rig.describe().V_max_V, 1.0 / rate_hz)
    samples, reason = run_plan(rig, plan, rate_hz=rate_hz, supervisor=supervisor, estimator=estimator,
                               progress=progress)
    info.update(end_reason=reason, setpoints=plan.setpoints, summary=plan.summary())
    return samples, info

def simulate_press_test(*, seed: int, rate_hz: float = 20.0, sim_params: SimParams | None = None,
                        instrument_seed: int | None = None, **plan_kw) -> list[Sample]:
    rig = new_sim_rig(seed, params=sim_params, instrument_seed=instrument_seed)
    samples, _ = run_plan(rig, PressTestPlan(rig, seed=seed, **plan_kw), rate_hz=rate_hz)
    return samples


# --- rigs with several actuators ---------------------------------------------------------------------

def simulate_limb_babbling(params: LimbBabblingParams, thermal_model: ThermalModel, *, seed: int, rig: str = "sim:pair",
                           rate_hz: float = 20.0, plate: tuple[str, float, int] | None = None,
                           sim_params: SimParams | None = None, instrument_seed: int | None = None,
                           progress=None) -> tuple[list[Sample], dict]:
    """Babbling on a built-in rig with several actuators (``sim:pair``, ``sim:two-limbs``), one supervisor
    per actuator on ``thermal_model`` (the coils are alike); ``plate``: (limb, mm, side)."""
    r = built_in(rig, sim_params, seed=seed, clock=SimClock(None), instrument_seed=instrument_seed)
    if plate is not None:
        r.set_plate(*plate)
    plan = BabblingPlan(params, r.describe().V_max_V, 1.0 / rate_hz, r.layout)
    supervisors = {
        a.name: Supervisor(thermal_model, params.T_max, params.gamma, params.lead_s) for a in r.layout.actuators
    }
    samples, reason = run_plan(r, plan, rate_hz=rate_hz, supervisors=supervisors, progress=progress)
    return samples, {"end_reason": reason, "setpoints": plan.setpoints, "columns": r.layout.columns(),
                     "layout": r.layout.public()}
