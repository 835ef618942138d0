"""Batch simulation: run a plan on a simulated rig as fast as the machine allows (no server).

Each tick is the live session's (:class:`~smasense.control.tick.ControlTick`), so a batch dataset is
what the same plan would have recorded through the server, on a rig of one coil or of several.
"""

from __future__ import annotations

import logging
from functools import partial
from typing import Callable

from smasense.columns import Sample, sample_columns
from smasense.control.babbling import BabblingParams, BabblingPlan
from smasense.control.plans import (
    Plan,
    PressTestPlan,
    ThermalCalibrationParams,
    ThermalCalibrationPlan,
)
from smasense.control.reflex import ReflexArm, decide_all
from smasense.control.supervisor import Supervisor
from smasense.control.thermal import (
    JUNCTION_SHARE_DEFAULT,
    ThermalFit,
    ThermalModel,
    TwoNodeFit,
    fit_thermal_model,
    fit_two_node,
    model_input,
)
from smasense.control.tick import ControlTick, TickEstimator
from smasense.control.trip import HardTrip
from smasense.rig.base import Rig, SimClock
from smasense.rig.sim import SimParams, SimulatedRig
from smasense.rig.sim.kernel import CouplingParams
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
    (a :class:`~smasense.estimation.live_estimator.LiveEstimator`) when one is given, the angle the plan's
    ``theta_source`` names, and the contact ``reflex`` when one is armed. ``supervisors`` bound each
    actuator by name; ``supervisor`` is the one actuator's on a rig of one.
    """
    control = ControlTick(rig.describe(), trip or HardTrip(), current_floor_A)
    if supervisor is not None:
        (only,) = control.steps
        supervisors = {only: supervisor}
    angle = getattr(plan, "angle_column", "theta")   # the base column its controller reads (theta_source)
    period = 1.0 / rate_hz
    t0 = rig.clock.now()
    samples: list[Sample] = []
    k = 0
    reason = "completed"
    cut = None
    armed = None if reflex is None else {reflex.reflex.limb: reflex}
    while True:
        t = k * period
        rig.clock.sleep_until(t0 + t)
        if armed is not None:
            cut = partial(decide_all, armed, t)
        result = control.tick(rig.read(), t_run_s=t, plan=plan, supervisors=supervisors, estimator=estimator,
                              angle=angle, cut=cut)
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


def new_sim_rig(seed: int | None, *, rig: str = "sim", plate_mm: float | None = None, params: SimParams | None = None,
                instrument_seed: int | None = None, plate_at_mm: float | None = None,
                coupling: CouplingParams | None = None) -> SimulatedRig:
    """The built-in simulated rig ``rig`` on a virtual clock. Rigs with the same ``instrument_seed`` share the
    supplies' and thermocouples' calibration errors, as one bench's runs do; the noise follows ``seed``.
    ``plate_mm`` and ``plate_at_mm``: a plate facing the only limb, touching it there (None: the tip).
    ``coupling``: how its coils sit on its limbs (None: the rig's default)."""
    r = built_in(rig, params, coupling, seed=seed, clock=SimClock(None), instrument_seed=instrument_seed)
    if plate_mm is not None or plate_at_mm is not None:
        r.set_scenario(plate_mm=plate_mm, plate_at_mm=plate_at_mm)
    return r


def calibrate_thermal(rig: SimulatedRig, *, rate_hz: float = 20.0, params: ThermalCalibrationParams | None = None,
                      progress=None, input: str = "V") -> tuple[ThermalFit, list[Sample]]:
    plan = ThermalCalibrationPlan(params or ThermalCalibrationParams(), rig.describe().V_max_V)
    samples, _ = run_plan(rig, plan, rate_hz=rate_hz, progress=progress)
    return fit_thermal_samples(samples, rate_hz, input), samples

def fit_thermal_samples(samples: list[Sample], rate_hz: float, input: str = "V") -> ThermalFit:
    cols = sample_columns(samples, ("T", "u", "R"))
    return fit_thermal_model(cols["T"], model_input(cols["u"], cols["R"], input), 1.0 / rate_hz, input=input)


def fit_two_node_samples(samples: list[Sample], rate_hz: float, input: str = "P",
                         rho: float = JUNCTION_SHARE_DEFAULT) -> TwoNodeFit:
    """The two-node model and the wire's observer fitted on one calibration's samples (one coil's columns)."""
    cols = sample_columns(samples, ("T", "u", "R"))
    return fit_two_node(cols["T"], model_input(cols["u"], cols["R"], input), 1.0 / rate_hz, input=input, rho=rho)

def simulate_babbling(
    params: BabblingParams,
    *,
    seed: int,
    rig: str = "sim",
    rate_hz: float = 20.0,
    thermal_model: ThermalModel | None = None,
    sim_params: SimParams | None = None,
    estimator: TickEstimator | None = None,
    progress=None,
    instrument_seed: int | None = None,
    plate_at_mm: float | None = None,
    plate: tuple[str, float, int] | None = None,
    coupling: CouplingParams | None = None,
) -> tuple[list[Sample], dict]:
    """A babbling dataset on the built-in rig ``rig`` (``sim``, ``sim:pair``, ``sim:two-limbs``), each
    actuator under a supervisor of ``thermal_model`` (the coils are alike); without one, one is calibrated
    first on the same instrument (a one-coil rig's calibration). The plate: ``params.plate_mm`` facing the
    only limb (touching it at ``plate_at_mm``), or ``plate`` = (limb, mm, side) on any rig. ``coupling``: how the
    rig's coils sit on its limbs (a twin's, docs/twin.md; None: the rig's default)."""
    r = new_sim_rig(seed, rig=rig, plate_mm=params.plate_mm, params=sim_params, instrument_seed=instrument_seed,
                    plate_at_mm=plate_at_mm, coupling=coupling)
    if plate is not None:
        r.set_plate(*plate)
    info: dict = {}
    if thermal_model is None:
        cal_rig = new_sim_rig(seed + 1_000_003, params=sim_params, instrument_seed=instrument_seed)
        fit, _ = calibrate_thermal(cal_rig, rate_hz=rate_hz)
        thermal_model = fit.model
        info["thermal_fit"] = {"a1": fit.model.a1, "a2": fit.model.a2, "a3": fit.model.a3,
                               "dt_s": fit.model.dt_s, "rmse_C": fit.rmse_C}
    plan = BabblingPlan(params, r.describe().V_max_V, 1.0 / rate_hz, r.layout)
    supervisors = {
        a.name: Supervisor(thermal_model, params.T_max, params.gamma, params.lead_s) for a in r.layout.actuators
    }
    samples, reason = run_plan(r, plan, rate_hz=rate_hz, supervisors=supervisors, estimator=estimator,
                               progress=progress)
    info.update(end_reason=reason, setpoints=plan.setpoints, summary=plan.summary(), columns=r.layout.columns(),
                layout=r.layout.public(), rig_name=r.describe().name)
    return samples, info


def simulate_press_test(*, seed: int, rate_hz: float = 20.0, sim_params: SimParams | None = None,
                        instrument_seed: int | None = None, **plan_kw) -> list[Sample]:
    rig = new_sim_rig(seed, params=sim_params, instrument_seed=instrument_seed)
    samples, _ = run_plan(rig, PressTestPlan(rig, seed=seed, **plan_kw), rate_hz=rate_hz)
    return samples


SIMULATE_KINDS = ("babbling", "thermal_calibration", "contact_test")


def simulate(kind: str, *, duration_s: float, seed: int, rate_hz: float = 20.0, sim_params: SimParams | None = None,
             instrument_seed: int | None = None, T_max: float = 100.0, gamma: float = 0.8, hold_s: float = 60.0,
             plate_mm: float | None = None, thermal_model: ThermalModel | None = None,
             estimator: TickEstimator | None = None, progress=None) -> tuple[list[Sample], dict]:
    """One dataset of ``kind`` (:data:`SIMULATE_KINDS`) on the one-coil simulated rig, ``duration_s`` of rig time:
    babbling under the supervisor (``T_max``, ``gamma``, ``hold_s`` per setpoint, the plate at ``plate_mm``;
    ValueError for parameters a babbling run refuses), a thermal calibration (nine holds), or voltage holds with
    finger pushes (``contact_test``, five holds). Returns the samples and how the run ended."""
    if kind == "babbling":
        params = BabblingParams(T_max=T_max, plate_mm=plate_mm, duration_s=duration_s, seed=seed, hold_s=hold_s,
                                gamma=gamma)
        return simulate_babbling(params, seed=seed, rate_hz=rate_hz, progress=progress, sim_params=sim_params,
                                 thermal_model=thermal_model, estimator=estimator, instrument_seed=instrument_seed)
    if kind == "contact_test":
        samples = simulate_press_test(seed=seed, rate_hz=rate_hz, sim_params=sim_params, hold_s=duration_s / 5,
                                      instrument_seed=instrument_seed)
        return samples, {"end_reason": "completed"}
    if kind == "thermal_calibration":
        rig = new_sim_rig(seed, plate_mm=plate_mm, params=sim_params, instrument_seed=instrument_seed)
        _, samples = calibrate_thermal(rig, rate_hz=rate_hz, params=ThermalCalibrationParams(hold_s=duration_s / 9),
                                       progress=progress)
        return samples, {"end_reason": "completed"}
    raise ValueError(f"no simulated kind {kind!r}: the kinds are {', '.join(SIMULATE_KINDS)}")
