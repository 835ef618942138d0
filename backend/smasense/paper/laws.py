"""The supervisor's laws compared on the simulated rig: the paper's affine model in volts and the same model
in electrical power (``"input": "P"``), and the law on the thermocouple against the law on the wire's estimate
(a two-node model), each fitted on one calibration run and then supervising the same babbling plan on
identically seeded rigs.
"""

from __future__ import annotations

import numpy as np

from smasense.columns import sample_columns
from smasense.control.babbling import BabblingParams, BabblingPlan
from smasense.control.batch import (
    calibrate_thermal,
    fit_thermal_samples,
    fit_two_node_samples,
    new_sim_rig,
    run_plan,
)
from smasense.control.plans import ThermalCalibrationParams, ThermalCalibrationPlan
from smasense.control.supervisor import Supervisor
from smasense.control.thermal import JUNCTION_SHARE_DEFAULT
from smasense.rig.sim import SimParams
from smasense.rig.sim.kernel import CouplingParams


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
    out: dict[str, object] = {
        "T_max": T_max,
        "gamma": gamma,
        "lead_s": lead_s,
        "seed": seed,
        "duration_s": params.duration_s or params.n_setpoints * params.hold_s,
    }
    for law in ("V", "P"):
        fit = fit_thermal_samples(cal, rate_hz, law)
        rig = new_sim_rig(seed, plate_mm=params.plate_mm, params=sim_params)
        plan = BabblingPlan(params, rig.describe().V_max_V, 1.0 / rate_hz)
        samples, reason = run_plan(rig, plan, rate_hz=rate_hz, supervisor=Supervisor(fit.model, T_max, gamma, lead_s))
        c = sample_columns(samples, ("T", "u", "u_nom", "theta", "setpoint"))
        limiting = c["u"] < c["u_nom"] - 1e-9
        track = np.abs(c["theta"] - c["setpoint"])
        out[law] = {
            "peak_minus_T_max_C": float(np.nanmax(c["T"]) - T_max),
            "limiting_s": float(limiting.sum() / rate_hz),
            "limiting_fraction": float(limiting.mean()),
            "mean_tracking_error_deg": float(np.nanmean(track)),
            "thermal_rmse_C": fit.rmse_C,
            "end_reason": reason,
            "model": {"a1": fit.model.a1, "a2": fit.model.a2, "a3": fit.model.a3, "input": law},
        }
    return out


def compare_guards(*, seed: int = 1, T_max: float = 100.0, gamma: float = 0.8, rate_hz: float = 20.0,
                   params: BabblingParams | None = None, sim_params: SimParams | None = None,
                   rho: float | dict[str, float] = JUNCTION_SHARE_DEFAULT, rig: str = "sim",
                   coupling: CouplingParams | None = None) -> dict:
    """The paper's law on the thermocouple against the same law on the wire's estimate (docs/thermal.md), on
    the built-in rig ``rig`` of any layout: each actuator's affine model in power and two-node model (at
    junction share ``rho``, one for all or one per actuator) fitted on one calibration run, then the same
    babbling plan on identically seeded rigs, each actuator under its own supervisor.

    Per guard and actuator: the wire's true peak minus T_max (the simulator's ``T_wire``), the thermocouple's
    peak minus T_max, the estimate's error against the truth (RMS, largest above and below), the time
    limiting; per guard the tracking it allowed (mean |theta - setpoint| over every limb). On a rig of one
    actuator the per-actuator figures are also the guard's own."""
    one_side = rig == "sim"
    params = params or BabblingParams(T_max=T_max, gamma=gamma, n_setpoints=12, hold_s=40.0, seed=seed,
                                      setpoint_range=(10.0, 45.0) if one_side else None)
    params = params.model_copy(update={"T_max": T_max, "gamma": gamma})
    cal_rig = new_sim_rig(seed + 1_000_003, rig=rig, params=sim_params, coupling=coupling)
    layout = cal_rig.layout       # each coil's calibration steps in turn, the others at their floor
    cal, _ = run_plan(cal_rig, ThermalCalibrationPlan(ThermalCalibrationParams(), cal_rig.describe().V_max_V, layout),
                      rate_hz=rate_hz)
    names = [a.name for a in layout.actuators]
    shares = rho if isinstance(rho, dict) else dict.fromkeys(names, rho)
    col = layout.column
    fits = {}
    for a in names:
        own = [{b: s.get(col(b, a)) for b in ("T", "u", "R")} for s in cal]
        fits[a] = (fit_thermal_samples(own, rate_hz, "P").model, fit_two_node_samples(own, rate_hz, "P", shares[a]))
    out: dict[str, object] = {"T_max": T_max, "gamma": gamma, "seed": seed, "rig": rig, "rho": shares,
                              "two_node": {a: f[1].estimate.model.describe() | {"rmse_C": f[1].rmse_C}
                                           for a, f in fits.items()}}
    for guard in ("thermocouple", "wire"):
        r = new_sim_rig(seed, rig=rig, plate_mm=params.plate_mm, params=sim_params, coupling=coupling)
        plan = BabblingPlan(params, r.describe().V_max_V, 1.0 / rate_hz, layout)
        sups = {a: Supervisor(m, T_max, gamma, guard=guard, wire=two.estimate) for a, (m, two) in fits.items()}
        samples, reason = run_plan(r, plan, rate_hz=rate_hz, supervisors=sups)
        per = {}
        for a in names:
            c = sample_columns(samples, tuple(col(b, a) for b in ("T", "T_wire", "T_wire_hat", "u", "u_nom")))
            T, Tw, hat, u, u_nom = (c[col(b, a)] for b in ("T", "T_wire", "T_wire_hat", "u", "u_nom"))
            err = hat - Tw
            per[a] = {
                "wire_peak_minus_T_max_C": float(np.nanmax(Tw) - T_max),
                "tc_peak_minus_T_max_C": float(np.nanmax(T) - T_max),
                "estimate_rms_C": float(np.sqrt(np.nanmean(err ** 2))),
                "estimate_max_over_C": float(np.nanmax(err)),
                "estimate_max_under_C": float(-np.nanmin(err)),
                "limiting_s": float((u < u_nom - 1e-9).sum() / rate_hz),
            }
        limbs = [limb.name for limb in layout.limbs if limb.name in plan.limbs]
        c = sample_columns(samples, tuple(col(b, limb) for limb in limbs for b in ("theta", "setpoint")))
        track = np.concatenate([np.abs(c[col("theta", limb)] - c[col("setpoint", limb)]) for limb in limbs])
        worst = max(per.values(), key=lambda x: x["wire_peak_minus_T_max_C"])
        out[guard] = worst | {"actuators": per, "mean_tracking_error_deg": float(np.nanmean(track)),
                              "end_reason": reason}
    return out
