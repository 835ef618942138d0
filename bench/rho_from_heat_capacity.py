"""Can the junction's share rho be identified from the wire's heat capacity? (issue 48, part 2: a probe.)

The thermocouple alone cannot tell rho: the two-node model's reading has two poles and one gain, and rho trades
against the wire's gain (docs/thermal.md). The wire's heat capacity C = m c ties that gain to the wire's time
constant (K_w = tau_w / C, with P in watts), which leaves rho to the fit. Per seed, one thermal calibration on
the one-coil rig (as ``bench/wire_guard_bench.py`` fits its models), the two-node model fitted with K_w tied to
C, free in tau_w, rho, tau_j and T_amb (three starts, the best kept); its rho against the simulator's own, and
the fitted model's wire, simulated open-loop from the calibration's command, against the simulator's wire.
Three variants: the datasheet's sensible heat (m c); that with the latent heat spread over a 20 degC
transformation (m (c + H / 20 K)), the bounds of what the wire's capacity is during a calibration that
crosses its transformation; and the sensible heat with the latent heat taken from the resistance. There the
wire's heat input is ``P - m H dxi/dt``, the austenite fraction ``xi`` read off R between its cold and hot
extremes in the calibration (R over 1 s, its 99th and 1st percentiles). That ignores R's own dependence on
temperature and stress.

    .venv/bin/python bench/rho_from_heat_capacity.py [--twin | --datasheet] [--seeds 1 2 3]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from smasense.columns import sample_columns
from smasense.control.batch import model_input, new_sim_rig, run_plan
from smasense.control.plans import ThermalCalibrationParams, ThermalCalibrationPlan
from smasense.control.thermal import TwoNodeModel
from smasense.rig.sim import SimParams
from smasense.rig.sim import physics as ph
from smasense.rig.sim.document import load_params

TWIN = Path(__file__).resolve().parents[1] / "examples" / "twin_group_rig.toml"
RATE_HZ = 20.0
TRANSFORMATION_SPAN_C = 20.0


def fit_with_capacity(T: np.ndarray, u: np.ndarray, C_J_K: float, dt_s: float):
    T0 = float(T[np.isfinite(T)][0])

    def model_of(q) -> TwoNodeModel:
        tau_w, rho, tau_j, T_amb = q
        a1 = float(np.exp(-dt_s / tau_w))
        return TwoNodeModel(a1, float(tau_w / C_J_K * (1 - a1)), float(T_amb), float(tau_j), float(rho), dt_s, "P")

    def residuals(q) -> np.ndarray:
        r = model_of(q).simulate(u, T0)[1] - T
        return r[np.isfinite(r)]

    best = None
    for q0 in ([10.0, 0.5, 2.0, 25.0], [20.0, 0.9, 1.0, 25.0], [5.0, 0.3, 5.0, 25.0]):
        s = least_squares(residuals, q0, bounds=([0.1, 0.01, 0.01, -20.0], [600.0, 1.0, 200.0, 60.0]),
                          x_scale="jac")
        if best is None or s.cost < best.cost:
            best = s
    assert best is not None
    return model_of(best.x), float(np.sqrt(np.mean(best.fun ** 2))), T0


def latent_from_R(R: np.ndarray, mass_kg: float, H_J_kg: float) -> np.ndarray:
    """The transformation's heat uptake, W, from the resistance: ``m H dxi/dt`` with ``xi`` the share of the
    cold-to-hot drop of R (over 1 s) that has happened."""
    R = np.asarray(R, dtype=float).copy()
    for k in range(1, len(R)):             # a missing readback holds the last
        if not np.isfinite(R[k]):
            R[k] = R[k - 1]
    w = int(RATE_HZ)
    smooth = np.convolve(R, np.ones(w) / w, mode="same")
    R_cold, R_hot = np.nanpercentile(smooth[w:-w], 99), np.nanpercentile(smooth[w:-w], 1)
    xi = np.clip((R_cold - smooth) / (R_cold - R_hot), 0.0, 1.0)
    return mass_kg * H_J_kg * np.gradient(xi) * RATE_HZ


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--twin", action="store_true", help=f"the identified twin ({TWIN.name}); default the datasheet's")
    args = ap.parse_args()
    sp = load_params(TWIN) if args.twin else None
    p = sp or SimParams()
    C = {"m c": p.wire_mass_kg * p.c_J_kgK,
         "m (c + H/20 K)": p.wire_mass_kg * (p.c_J_kgK + p.H_J_kg / TRANSFORMATION_SPAN_C),
         "m c, latent heat from R": p.wire_mass_kg * p.c_J_kgK}
    r0 = new_sim_rig(0, rig="sim", params=sp)
    k = r0.K[0]
    own = (float(k[ph.K_GWJ] / (k[ph.K_GWJ] + k[ph.K_GJA])) if k[ph.K_CJ] > 0 else float(k[ph.K_TC_BETA]))
    print(f"{'the identified twin' if args.twin else 'the datasheet twin'}: the coil's own share {own:.3f}; "
          + ", ".join(f"C = {name} = {c:.3f} J/K" for name, c in list(C.items())[:2]))
    print("| capacity | seed | tau_w (s) | rho (own) | tau_j (s) | reading RMS (degC) | wire, open loop: RMS (degC) |")
    print("|---|---|---|---|---|---|---|")
    for seed in args.seeds:
        rig = new_sim_rig(seed + 1_000_003, rig="sim", params=sp)
        cal, _ = run_plan(rig, ThermalCalibrationPlan(ThermalCalibrationParams(), rig.describe().V_max_V, rig.layout),
                          rate_hz=RATE_HZ)
        c = sample_columns(cal, ("T", "u", "R", "T_wire"))
        u = model_input(c["u"], c["R"], "P")
        for name, cap in C.items():
            heat = u - latent_from_R(c["R"], p.wire_mass_kg, p.H_J_kg) if "from R" in name else u
            m, rmse, T0 = fit_with_capacity(c["T"], heat, cap, 1.0 / RATE_HZ)
            wire = m.simulate(heat, T0)[0]
            err = float(np.sqrt(np.nanmean((wire - c["T_wire"]) ** 2)))
            print(f"| {name} | {seed} | {m.tau_w_s:.2f} | {m.rho:.3f} ({own:.3f}) | {m.tau_j_s:.2f} | {rmse:.2f} | "
                  f"{err:.1f} |")


if __name__ == "__main__":
    main()
