"""Figures and numbers of docs/real-data.md, from the group's ezloophw recordings through smasense's own importer.

    .venv/bin/pip install -e '.[docs]' && .venv/bin/python docs/figures/make_real_data_figures.py DIR

DIR holds the four ``ezloophw_*.csv`` recordings (they are not part of this repository).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from smasense.control.thermal import fit_thermal_model  # noqa: E402
from smasense.datasets.ezloophw import parse  # noqa: E402
from smasense.estimation.hysteresis import branch_gap, branches  # noqa: E402
from smasense.estimation.poly import fit_poly  # noqa: E402
from smasense.estimation.validation import cross_validate  # noqa: E402

OUT = Path(__file__).parent
COILS = {"limb0_rev": "MCPtemp_0", "limb0_fwd": "MCPtemp_1", "limb1_fwd": "MCPtemp_2", "limb1_rev": "MCPtemp_3"}
TAGS = {"limb0": [101, 102, 103, 104, 105], "limb1": [105, 106, 107, 108, 109]}
SINGLE = {"103045": "limb0_rev", "103831": "limb0_fwd", "105056": "limb1_fwd"}


def load(path: Path, actuator: str):
    rows, params, _ = parse(path.read_bytes(), {"actuator": actuator, "temperature": COILS[actuator],
                                                "tags": TAGS[actuator[:5]]})
    def col(c: str) -> np.ndarray:
        return np.array([np.nan if r[c] is None else r[c] for r in rows], dtype=float)

    return {c: col(c) for c in ("t", "u", "u_nom", "T", "theta")}, params


def main(data: Path) -> None:
    files = sorted(data.glob("ezloophw_*.csv"))
    if not files:
        sys.exit(f"no ezloophw_*.csv recordings in {data}")
    thermal, loops = [], []
    for f in files:
        stamp = f.stem.rsplit("_", 1)[1]
        for actuator in COILS:
            if stamp in SINGLE and SINGLE[stamp] != actuator:
                continue
            d, params = load(f, actuator)
            if np.nanmax(d["u"]) <= 0:
                continue
            fit = fit_thermal_model(d["T"], d["u"], 0.2)
            thermal.append({"file": f.name[-21:-4], "coil": actuator, "thermocouple": COILS[actuator],
                            "a1": fit.model.a1, "a2_C_per_duty": fit.model.a2, "a3_C": fit.model.a3,
                            "tau_s": fit.model.tau_s, "rmse_C": fit.rmse_C, "n": fit.n_pairs,
                            "steady_C_at_duty_0.35": fit.model.steady_state_C(0.35)})
            if stamp in SINGLE:
                br = branches(d["t"], d["T"])
                ok = np.isfinite(d["theta"]) & np.isfinite(d["T"])
                X, y = d["T"][ok, None], d["theta"][ok]
                cv = cross_validate(X, y, lambda a, b: fit_poly(a, b, ["T"], 3), folds=3, shuffle=True)
                err = cv.predictions - y
                lo, hi = np.percentile(y, [5, 95])
                gaps = branch_gap(d["T"], d["theta"], br, np.linspace(lo, hi, 8), tol=(hi - lo) / 16)
                loops.append(
                    {
                        "file": f.name[-21:-4],
                        "coil": actuator,
                        "d": d,
                        "br": br,
                        "ok": ok,
                        "pred": cv.predictions,
                        "mae_deg": cv.mae_N,
                        "range_deg": float(np.ptp(y)),
                        "err_heating_deg": float(err[br[ok] > 0].mean()),
                        "err_cooling_deg": float(err[br[ok] < 0].mean()),
                        "gap_C": float(np.mean([g["gap"] for g in gaps])) if gaps else None,
                    }
                )
    # figure 1: theta-T loops and the T-only model
    fig, ax = plt.subplots(1, len(loops), figsize=(5 * len(loops), 4.2))
    for a, L in zip(np.atleast_1d(ax), loops):
        d, br, ok = L["d"], L["br"], L["ok"]
        for b, name, c in ((1, "heating", "tab:red"), (-1, "cooling", "tab:blue"), (0, "neither", "0.7")):
            m = ok & (br == b)
            a.plot(d["T"][m], d["theta"][m], ".", ms=3, color=c, label=name)
        order = np.argsort(d["T"][ok])
        a.plot(d["T"][ok][order], L["pred"][order], "k-", lw=1, label="θ = g(T), cubic (CV)")
        a.set(title=f"{L['coil']} ({L['file']})\nT-only model MAE {L['mae_deg']:.2f}° of a {L['range_deg']:.1f}° range",
              xlabel="thermocouple T (°C)", ylabel="θ (deg, first to last link)")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "real_theta_T_loops.png", dpi=100)
    # figure 2: thermal model one-step fit on the all-coil file
    f = files[0]
    fig, ax = plt.subplots(2, 2, figsize=(12, 6), sharex=True)
    for a, actuator in zip(ax.ravel(), COILS):
        d, _ = load(f, actuator)
        fit = fit_thermal_model(d["T"], d["u"], 0.2)
        a.plot(d["t"], d["T"], lw=1, label=f"{COILS[actuator]} measured")
        sim = [d["T"][0]]
        for u in d["u"][:-1]:
            sim.append(fit.model.step(sim[-1], u))
        a.plot(d["t"], sim, lw=1, ls="--", label="affine model, simulated from the first T")
        a2 = a.twinx()
        a2.plot(d["t"], d["u"], color="0.6", lw=0.8)
        a2.set_ylabel("duty", color="0.5")
        a.set(title=f"{actuator}: a1={fit.model.a1:.4f}, a2={fit.model.a2:.1f} °C/duty, τ={fit.model.tau_s:.0f} s",
              ylabel="T (°C)")
        a.legend(fontsize=8, loc="upper left")
    for a in ax[-1]:
        a.set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(OUT / "real_thermal_fit.png", dpi=100)
    summary = {
        "thermal": thermal,
        "loops": [{k: v for k, v in L.items() if k not in ("d", "br", "ok", "pred")} for L in loops],
    }
    (OUT / "real_data_summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(Path(sys.argv[1]))
