"""A recording's command run through the twin: the two-limb simulated rig, from the recording's first
temperatures, driven by the logger's PWM duty (docs/twin.md).

**Duty as an input.** The logger switches each coil's supply on for a fraction ``d`` of each PWM period,
far shorter than the wire's thermal time: the wire takes the mean power ``d V_s^2 / R``. The twin's supply
therefore sets ``V_s sqrt(d)``, the steady voltage of the same power; ``V_s``, the supply the logger does
not record, is the *drive gain* the identification fits.

The replay reads the twin's own state (its thermocouple junction's reading and each limb's angle),
noiseless, at each row's time, before that row's command is applied, as the logger read its sensors
before it commanded.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field

import numpy as np

from smasense.rig.base import SimClock
from smasense.rig.sim import SimParams
from smasense.rig.sim.kernel import CouplingParams
from smasense.rig.sim.rig import LIMB_LENGTHS_MM, built_in
from smasense.twin.recording import COILS, LIMBS, Recording

RIG = "sim:two-limbs"


@dataclass(frozen=True)
class Twin:
    """The twin of the group's rig: the simulator's parameters, its coupling, and the drive gain."""

    params: SimParams = field(default_factory=SimParams)
    coupling: CouplingParams = field(default_factory=lambda: CouplingParams(limb_L_mm=LIMB_LENGTHS_MM[RIG]))
    drive_V: float = 6.0          # V_s: the supply voltage at duty 1 (the datasheet twin: an assumption)


def replay(rec: Recording, twin: Twin) -> dict[str, np.ndarray]:
    """``t``, ``T.<coil>`` (degC) and ``theta.<limb>`` (deg, the twin's sign, from rest) at the recording's rows."""
    p = twin.params.model_copy(update={"T_amb_C": rec.T_amb_C, "V_max_V": max(twin.params.V_max_V, twin.drive_V)})
    rig = built_in(RIG, p, twin.coupling, seed=0, clock=SimClock(None))
    rig.set_scenario(noise=False)
    start = {c: T for c, T in rec.T_start.items() if T > rec.T_amb_C}
    if start:
        rig.start_at(start)
    n = len(rec.t)
    out = {"t": rec.t.copy(), **{f"T.{c}": np.empty(n) for c in COILS},
           **{f"theta.{limb}": np.empty(n) for limb in LIMBS}}
    T_cols = [(rig.names.index(c), out[f"T.{c}"]) for c in COILS]
    th_cols = [(rig.limb_names.index(limb), out[f"theta.{limb}"]) for limb in LIMBS]
    duty = [(c, rec.duty[c]) for c in COILS]
    t0 = float(rec.t[0])
    for k in range(n):
        rig.clock.sleep_until(float(rec.t[k]) - t0)
        rig.apply({c: twin.drive_V * math.sqrt(d[k]) for c, d in duty})   # advances to this row, then commands
        T_tc, theta = rig.truths()
        for j, col in T_cols:
            col[k] = T_tc[j]
        for j, col in th_cols:
            col[k] = math.degrees(theta[j])
    return out


def as_recorded(rec: Recording, sim: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The replay's columns in the logger's convention (its sign, from its rest angle), to plot over the file."""
    return {"t": sim["t"], **{f"T.{c}": sim[f"T.{c}"] for c in COILS},
            **{f"theta.{limb}": rec.theta_rest[limb] - sim[f"theta.{limb}"] for limb in LIMBS}}


def write_csv(path, cols: dict[str, np.ndarray]) -> None:
    """The replay's columns as CSV, six significant digits (``smasense twin replay --out``)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(cols))
        for row in np.column_stack(list(cols.values())):
            w.writerow([f"{v:.6g}" for v in row])


def figure(rec: Recording, sim: dict[str, np.ndarray], title: str = ""):
    """Twin over recording: each coil's thermocouple and each limb's angle (the logger's convention)."""
    from plotly.subplots import make_subplots

    shown = as_recorded(rec, sim)
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, subplot_titles=("thermocouple (degC)", "angle (deg)"))
    for c in COILS:
        fig.add_scatter(x=rec.t, y=rec.T[c], mode="markers", marker={"size": 3}, name=f"T.{c} recorded", row=1, col=1)
        fig.add_scatter(x=rec.t, y=shown[f"T.{c}"], mode="lines", name=f"T.{c} twin", row=1, col=1)
    for limb in LIMBS:
        recorded = rec.theta_rest[limb] - rec.theta[limb]
        fig.add_scatter(x=rec.t, y=recorded, mode="markers", marker={"size": 3}, name=f"theta.{limb} recorded",
                        row=2, col=1)
        fig.add_scatter(x=rec.t, y=shown[f"theta.{limb}"], mode="lines", name=f"theta.{limb} twin", row=2, col=1)
    fig.update_layout(title=title or rec.name, height=700, legend={"orientation": "h", "y": -0.12})
    fig.update_xaxes(title_text="t (s)", row=2, col=1)
    return fig
