"""Heating and cooling branches of a recording (pure functions): the hysteresis the paper targets."""

from __future__ import annotations

import numpy as np


def branches(t: np.ndarray, T: np.ndarray, *, window_s: float = 2.0, eps_C_per_s: float = 0.05) -> np.ndarray:
    """+1 heating, -1 cooling, 0 neither, from the slope of T over a centred window of ``window_s``."""
    t, T = np.asarray(t, float), np.asarray(T, float)
    out = np.zeros(len(t), dtype=int)
    ok = np.isfinite(T)
    if ok.sum() < 3:
        return out
    tt, TT = t[ok], T[ok]
    lo = np.searchsorted(tt, tt - window_s / 2)
    hi = np.searchsorted(tt, tt + window_s / 2, side="right") - 1
    span = tt[hi] - tt[lo]
    slope = np.where(span > 0, (TT[hi] - TT[lo]) / np.where(span > 0, span, 1), 0.0)
    out[np.flatnonzero(ok)] = np.where(slope > eps_C_per_s, 1, np.where(slope < -eps_C_per_s, -1, 0))
    return out


def branch_gap(x: np.ndarray, y: np.ndarray, branch: np.ndarray, levels: np.ndarray, tol: float) -> list[dict]:
    """At each level of ``y`` (within ``tol``), the mean ``x`` on heating and on cooling, and their gap."""
    rows = []
    for level in levels:
        m = np.isfinite(x) & np.isfinite(y) & (np.abs(y - level) <= tol)
        h, c = m & (branch > 0), m & (branch < 0)
        if h.sum() >= 3 and c.sum() >= 3:
            rows.append({"level": float(level), "x_heating": float(x[h].mean()), "x_cooling": float(x[c].mean()),
                         "gap": float(x[h].mean() - x[c].mean()), "n": int(h.sum() + c.sum())})
    return rows
