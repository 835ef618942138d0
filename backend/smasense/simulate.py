"""Batch simulation: run a plan on the simulated rig as fast as the machine allows (no server).

The per-tick logic is the live session's (:class:`~smasense.control.step.ControlStep`), so a
batch dataset is what the same plan would have recorded through the server.
"""

from __future__ import annotations

import logging
from typing import Callable

import numpy as np

from .columns import Sample, sample_columns
from .control.plans import (BabblingParams, BabblingPlan, Command, ThermalCalibrationParams,
                            ThermalCalibrationPlan)
from .control.step import ControlStep
from .control.supervisor import Supervisor
from .control.thermal import model_input, ThermalFit, ThermalModel, fit_thermal_model
from .control.trip import HardTrip
from .rig.base import SimClock
from .rig.sim import SimParams, SimulatedRig

log = logging.getLogger(__name__)


def run_plan(rig: SimulatedRig, plan, *, rate_hz: float, supervisor: Supervisor | None = None,
             trip: HardTrip | None = None, current_floor_A: float = 0.2, estimator=None,
             progress: Callable[[float], None] | None = None) -> tuple[list[Sample], str]:
    """Tick ``plan`` on ``rig`` until it is done or the hard trip fires; returns samples and the end reason.

    Each tick is :meth:`ControlStep.tick`, the server loop's own, with the same ``estimator``
    (a :class:`~smasense.estimation.live.LiveEstimator`) when one is given.
    """
    step = ControlStep(rig.describe(), trip or HardTrip(), current_floor_A)
    period = 1.0 / rate_hz
    t0 = rig.clock.now()
    samples: list[Sample] = []
    k = 0
    reason = "completed"
    while True:
        t = k * period
        rig.clock.sleep_until(t0 + t)
        tick = step.tick(rig.read(), t_run_s=t, plan=plan, supervisor=supervisor, estimator=estimator)
        rig.apply(tick.u)
        sample = tick.sample
        sample["t"] = round(t, 9)
        samples.append(sample)
        if tick.fault is not None:
            reason = f"fault: {tick.fault}"
            break
        if plan.done(t):
            break
        k += 1
        if progress is not None and k % 200 == 0:
            progress(t)
    return samples, reason


def new_sim_rig(seed: int | None, *, plate_mm: float | None = None, params: SimParams | None = None) -> SimulatedRig:
    return SimulatedRig(params, seed=seed, clock=SimClock(None), plate_mm=plate_mm)


def calibrate_thermal(rig: SimulatedRig, *, rate_hz: float = 20.0, params: ThermalCalibrationParams | None = None,
                      progress=None, input: str = "V") -> tuple[ThermalFit, list[Sample]]:
    plan = ThermalCalibrationPlan(params or ThermalCalibrationParams(), rig.describe().V_max_V)
    samples, _ = run_plan(rig, plan, rate_hz=rate_hz, progress=progress)
    return fit_thermal_samples(samples, rate_hz, input), samples


def fit_thermal_samples(samples: list[Sample], rate_hz: float, input: str = "V") -> ThermalFit:
    cols = sample_columns(samples, ("T", "u", "R"))
    return fit_thermal_model(cols["T"], model_input(cols["u"], cols["R"], input), 1.0 / rate_hz, input=input)


def compare_supervisor_laws(*, seed: int = 1, T_max: float = 100.0, gamma: float = 0.8, rate_hz: float = 20.0,
                            lead_s: float = 0.0, params: BabblingParams | None = None,
                            sim_params: SimParams | None = None) -> dict:
    """The paper's law (a model in volts) and the power law side by side: both fitted on one
    calibration run, then the same babbling plan on identically seeded rigs.

    Per law: the peak measured temperature minus T_max, the time the supervisor spent limiting, and
    the setpoint tracking it allowed (mean |theta - setpoint|).
    """
    params = params or BabblingParams(T_max=T_max, gamma=gamma, setpoint_range=(10.0, 45.0), n_setpoints=12,
                                      hold_s=40.0, seed=seed)
    params = params.model_copy(update={"T_max": T_max, "gamma": gamma})
    _, cal = calibrate_thermal(new_sim_rig(seed + 1_000_003, params=sim_params), rate_hz=rate_hz)
    out = {"T_max": T_max, "gamma": gamma, "lead_s": lead_s, "seed": seed, "duration_s": params.duration_s or params.n_setpoints * params.hold_s}
    for law in ("V", "P"):
        fit = fit_thermal_samples(cal, rate_hz, law)
        rig = new_sim_rig(seed, plate_mm=params.plate_mm, params=sim_params)
        plan = BabblingPlan(params, rig.describe().V_max_V, 1.0 / rate_hz)
        samples, reason = run_plan(rig, plan, rate_hz=rate_hz, supervisor=Supervisor(fit.model, T_max, gamma, lead_s))
        c = sample_columns(samples, ("T", "u", "u_nom", "theta", "setpoint"))
        limiting = c["u"] < c["u_nom"] - 1e-9
        track = np.abs(c["theta"] - c["setpoint"])
        out[law] = {"peak_minus_T_max_C": float(np.nanmax(c["T"]) - T_max), "limiting_s": float(limiting.sum() / rate_hz),
                    "limiting_fraction": float(limiting.mean()), "mean_tracking_error_deg": float(np.nanmean(track)),
                    "thermal_rmse_C": fit.rmse_C, "end_reason": reason,
                    "model": {"a1": fit.model.a1, "a2": fit.model.a2, "a3": fit.model.a3, "input": law}}
    return out


def simulate_babbling(params: BabblingParams, *, seed: int, rate_hz: float = 20.0,
                      thermal_model: ThermalModel | None = None, sim_params: SimParams | None = None,
                      estimator=None, progress=None) -> tuple[list[Sample], dict]:
    """A babbling dataset; without a thermal model one is calibrated first on the same rig."""
    rig = new_sim_rig(seed, plate_mm=params.plate_mm, params=sim_params)
    info: dict = {}
    if thermal_model is None:
        cal_rig = new_sim_rig(seed + 1_000_003, params=sim_params)
        fit, _ = calibrate_thermal(cal_rig, rate_hz=rate_hz)
        thermal_model = fit.model
        info["thermal_fit"] = {"a1": fit.model.a1, "a2": fit.model.a2, "a3": fit.model.a3,
                               "dt_s": fit.model.dt_s, "rmse_C": fit.rmse_C}
    supervisor = Supervisor(thermal_model, params.T_max, params.gamma, params.lead_s)
    plan = BabblingPlan(params, rig.describe().V_max_V, 1.0 / rate_hz)
    samples, reason = run_plan(rig, plan, rate_hz=rate_hz, supervisor=supervisor, estimator=estimator,
                               progress=progress)
    info.update(end_reason=reason, setpoints=plan.setpoints)
    return samples, info


class PressTestPlan:
    """Simulated rig only: voltage holds with finger pushes (force pulses) of seeded random peak force.

    The finger-contact counterpart of the plate campaign (ground truth from the force sensor), for
    calibrating and checking a contact detector against the kind of contact it must detect.
    """

    def __init__(self, rig: SimulatedRig, *, voltages=(2.1, 2.2, 2.3, 2.4, 2.5), hold_s: float = 60.0,
                 press_every_s: float = 12.0, press_s: float = 3.0, force_N=(0.03, 0.4), seed: int = 0) -> None:
        self.rig, self.voltages, self.hold_s = rig, list(voltages), hold_s
        self.press_every_s, self.press_s, self.force_N = press_every_s, press_s, force_N
        self.rng = np.random.default_rng(seed)
        self._next_press = press_every_s

    @property
    def total_s(self) -> float:
        return len(self.voltages) * self.hold_s

    def command(self, t_s: float, sample: dict):
        if t_s >= self._next_press and t_s < self.total_s - self.press_s:
            self.rig.push(float(self.rng.uniform(*self.force_N)), self.press_s)
            self._next_press += self.press_every_s
        return Command(self.voltages[min(int(t_s // self.hold_s), len(self.voltages) - 1)])

    def done(self, t_s: float) -> bool:
        return t_s >= self.total_s

    def progress(self, t_s: float) -> dict:
        return {"elapsed_s": t_s, "total_s": self.total_s}


class TrianglePlan:
    """A slow open-loop voltage triangle, ``V_lo`` -> ``V_hi`` -> ``V_lo`` over ``duration_s``: one
    quasi-static heating/cooling cycle of the free limb (the loops of the R-T-F planes)."""

    def __init__(self, V_lo: float = 0.5, V_hi: float = 2.55, duration_s: float = 1200.0) -> None:
        self.V_lo, self.V_hi, self.duration_s = V_lo, V_hi, duration_s

    def command(self, t_s: float, sample: dict):
        x = 1.0 - abs(2.0 * t_s / self.duration_s - 1.0)
        return Command(self.V_lo + (self.V_hi - self.V_lo) * max(0.0, x))

    def done(self, t_s: float) -> bool:
        return t_s >= self.duration_s

    def progress(self, t_s: float) -> dict:
        return {"elapsed_s": t_s, "total_s": self.duration_s}


def simulate_press_test(*, seed: int, rate_hz: float = 20.0, sim_params: SimParams | None = None, **plan_kw) -> list[Sample]:
    rig = new_sim_rig(seed, params=sim_params)
    samples, _ = run_plan(rig, PressTestPlan(rig, seed=seed, **plan_kw), rate_hz=rate_hz)
    return samples
