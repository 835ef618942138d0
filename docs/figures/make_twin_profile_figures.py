"""The twin's cost profiles and its drive gain against the junction's share (docs/twin.md, "How far the recordings
pin each value down"), from the JSON that ``bench/twin_profiles.py --out`` writes.

    .venv/bin/pip install -e '.[docs]'
    .venv/bin/python bench/twin_profiles.py DIR/ezloophw_*.csv --out twin_profiles.json
    .venv/bin/python docs/figures/make_twin_profile_figures.py twin_profiles.json
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

OUT = Path(__file__).parent


def main(path: str) -> None:
    d = json.loads(Path(path).read_text())
    rise = d["cost_rise_95"]
    names = list(d["values"])
    cols = 4
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.5 * rows), squeeze=False)
    for ax, name in zip(axes.flat, names):
        v = d["values"][name]
        x = [p[0] for p in v["profile"]] + [v["value"]]
        y = [p[1] for p in v["profile"]] + [0.0]
        order = np.argsort(x)
        ax.plot(np.array(x)[order], np.array(y)[order], "o-", ms=3)
        ax.axhline(rise, color="tab:red", lw=0.8)
        ax.axvline(v["value"], color="0.5", lw=0.8, ls=":")
        ax.set_yscale("symlog", linthresh=10.0)      # a point below the twin's cost shows below zero
        if name.startswith("junction") or name in ("h_W_m2K", "E_limb_MPa", "pretension_N"):
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_title(name + (" (flat)" if v["unidentifiable"] else ""), fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    fig.suptitle(f"cost above the twin's, refitted (red: the 95 % bound, {rise:.0f})", fontsize=9)
    fig.tight_layout()
    fig.savefig(OUT / "twin_profiles.png", dpi=110)
    grid = d.get("drive_against_share")
    if grid:
        D = sorted({g["drive_V"] for g in grid})
        R = sorted({g["rho"] for g in grid})
        C = np.full((len(R), len(D)), np.nan)
        for g in grid:
            C[R.index(g["rho"]), D.index(g["drive_V"])] = g["cost"]
        fig, ax = plt.subplots(figsize=(5, 4))
        m = ax.pcolormesh(D, R, np.log10(C), shading="nearest")
        low = C.min()
        ax.contour(D, R, C - low, levels=[rise], colors="w", linewidths=1)
        vals = {k: v["value"] for k, v in d["values"].items()}
        ax.plot([vals["drive_V"]], [vals["junction_G_wire_W_K"] / (vals["junction_G_wire_W_K"]
                                                                  + vals["junction_G_amb_W_K"])], "r+", ms=10)
        ax.set_xlabel("drive_V (V): the supply behind the PWM")
        ax.set_ylabel("junction share rho = G_wire / (G_wire + G_amb)")
        fig.colorbar(m, label="log10 cost (the others at the twin's)")
        ax.set_title("the drive gain against the junction's share (a slice)", fontsize=9)
        fig.tight_layout()
        fig.savefig(OUT / "twin_drive_vs_share.png", dpi=110)


if __name__ == "__main__":
    main(sys.argv[1])
