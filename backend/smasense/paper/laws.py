"""The supervisor's two laws compared on the simulated rig: the paper's affine model in volts and
the same model in electrical power (``"input": "P"``), fitted on one calibration run and then
supervising the same babbling plan on identically seeded rigs.
"""

from __future__ import annotations

import numpy as np

from smasense.columns import sample_columns
from smasense.control.babbling import BabblingParams, BabblingPlan
from smasense.control.supervisor import Supervisor
from smasense.experiments.batch import (
    calibrate_thermal,
    fit_thermal_samples,
    new_sim_rig,
    run_plan,
)
from smasense.rig.sim import SimParams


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
