"""Figures of docs/simulator.md, made from the simulated rig itself.

    .venv/bin/pip install -e '.[docs]' && .venv/bin/python docs/figures/make_simulator_figures.py
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from smasense.rig.base import SimClock  # noqa: E402
from smasense.rig.sim import SimulatedRig  # noqa: E402

OUT = Path(__file__).parent
RATE = 20.0


def run(rig, volts, seconds, events=None):
    rows = []
    for k in range(1, int(seconds * RATE) + 1):
        t = rig.clock.now() + 1 / RATE
        rig.clock.sleep_until(t)
        if events and k in events:
            events[k](rig)
        r, s = rig.read(), rig.truth
        rows.append((t, np.nan if r.T_C is None else r.T_C,
                     r.V_V / r.i_A if r.V_V and r.i_A else np.nan,
                     np.nan if r.theta_deg is None else r.theta_deg,
                     np.nan if r.F_ext_N is None else r.F_ext_N,
                     s.T_w, s.T_tc, s.F_coil, s.R_wire, s.xi, math.degrees(s.theta), volts(t)))
        rig.apply(volts(t))
    names = ("t", "T", "R", "theta", "F_ext", "T_w", "T_tc", "F_coil", "R_wire", "xi", "theta_true", "u")
    a = np.array(rows)
    return {n: a[:, j] for j, n in enumerate(names)}


def loops():
    rig = SimulatedRig(seed=1, clock=SimClock(None))
    major = run(rig, lambda t: 0.5 + 2.1 * (1 - abs(t - 600) / 600), 1200)
    rig = SimulatedRig(seed=1, clock=SimClock(None))
    minor = run(rig, lambda t: 0.5 + (2.0 * min(t, 300) / 300 if t < 300 else 2.0 - 0.25 * min(t - 300, 150) / 150
                                     if t < 450 else 1.75 + 0.55 * min(t - 450, 250) / 250 if t < 700
                                     else 2.3 - 1.8 * min(t - 700, 500) / 500), 1200)
    heat = major["t"] < 600
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for mask, name, c in ((heat, "heating", "tab:red"), (~heat, "cooling", "tab:blue")):
        ax[0].plot(major["T"][mask], major["R"][mask], ".", ms=1.5, color=c, alpha=0.5, label=f"{name} (measured)")
        ax[0].plot(major["T_tc"][mask], major["R_wire"][mask], "-", color=c, lw=1.2)
        ax[1].plot(major["T_tc"][mask], major["F_coil"][mask], "-", color=c, lw=1.5, label=name)
        ax[2].plot(major["R_wire"][mask], major["F_coil"][mask], "-", color=c, lw=1.5, label=name)
    ax[1].plot(minor["T_tc"], minor["F_coil"], "-", color="0.4", lw=0.8, label="partial cycle (minor loop)")
    ax[2].plot(minor["R_wire"], minor["F_coil"], "-", color="0.4", lw=0.8, label="partial cycle")
    ax[0].set(
        xlabel="thermocouple T (°C)", ylabel="R (Ω)", title="R–T: martensite rise, drop through the transformation"
    )
    ax[1].set(xlabel="thermocouple T (°C)", ylabel="F_sma (N)", title="T–F_sma: a 20–25 °C hysteresis loop")
    ax[2].set(xlabel="R (Ω)", ylabel="F_sma (N)", title="R–F_sma: the branches nearly coincide")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "sim_loops.png", dpi=110)


def contact():
    rig = SimulatedRig(seed=2, clock=SimClock(None), plate_mm=25.0)
    d = run(rig, lambda t: 0.5 + 2.0 * min(t, 300) / 300 if t < 420 else 0.4, 600,
            events={int(360 * RATE): lambda r: r.set_scenario(plate_mm=None),
                    int(380 * RATE): lambda r: r.push(0.25, 2.0),
                    int(395 * RATE): lambda r: r.press(2.0, 3.0, 0.8)})
    fig, ax = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    ax[0].plot(d["t"], d["T"], lw=0.8, label="thermocouple T (°C)")
    ax[0].plot(d["t"], d["T_w"], lw=0.8, label="wire T (hidden)")
    ax[1].plot(d["t"], d["theta"], lw=0.6, label="θ camera (deg)")
    ax[2].plot(d["t"], d["F_ext"], lw=0.6, label="F_ext: plate, then finger (N)")
    ax[2].plot(d["t"], d["F_coil"] * 0.067, lw=0.8, ls=":", label="0.067 F_coil (N)")
    for a in ax:
        a.axvspan(0, 360, color="0.9", zorder=0)
        a.legend(fontsize=8, loc="upper left")
        a.grid(alpha=0.3)
    ax[0].set_title(
        "Contact episode: plate at 25 mm (shaded), plate removed at 360 s, a force pulse at 380 s, a pad at 395 s"
    )
    ax[2].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(OUT / "sim_contact.png", dpi=110)


if __name__ == "__main__":
    loops()
    contact()
    print("wrote", *sorted(p.name for p in OUT.glob("*.png")))
