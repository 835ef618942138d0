"""The affine thermal model ``T[k+1] = a1 T[k] + a2 u[k] + a3`` and its least-squares fit (pure functions).

T in degC, u in the rig's command unit (V on the simulated rig), dt in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class ThermalModelError(ValueError):
    pass


@dataclass(frozen=True)
class ThermalModel:
    a1: float
    a2: float
    a3: float
    dt_s: float

    def validate(self) -> "ThermalModel":
        if not (np.isfinite(self.a1) and np.isfinite(self.a2) and np.isfinite(self.a3)):
            raise ThermalModelError("thermal model coefficients must be finite")
        if not abs(self.a1) < 1.0:
            raise ThermalModelError(f"a1 = {self.a1:.6g}: |a1| must be < 1 (a stable model)")
        if not self.a2 > 0.0:
            raise ThermalModelError(f"a2 = {self.a2:.6g}: a2 must be > 0 (heating raises T)")
        if not self.dt_s > 0.0:
            raise ThermalModelError("dt_s must be > 0")
        return self

    def step(self, T_C, u):
        return self.a1 * np.asarray(T_C) + self.a2 * np.asarray(u) + self.a3

    @property
    def tau_s(self) -> float:
        """Equivalent first-order time constant ``-dt/ln(a1)``."""
        return -self.dt_s / np.log(self.a1) if 0 < self.a1 < 1 else float("nan")

    def steady_state_C(self, u: float) -> float:
        return (self.a2 * u + self.a3) / (1.0 - self.a1)


@dataclass(frozen=True)
class ThermalFit:
    model: ThermalModel
    residuals_C: np.ndarray      # one-step-ahead prediction errors, shape (n_pairs,)
    rmse_C: float
    n_pairs: int


def fit_thermal_model(T_C: np.ndarray, u: np.ndarray, dt_s: float, segments: np.ndarray | None = None) -> ThermalFit:
    """Least squares over consecutive valid pairs ``(T[k], u[k]) -> T[k+1]``.

    ``segments`` labels samples of different runs: no pair crosses a segment boundary.
    NaN in T or u drops the pairs that touch it. Raises ThermalModelError on too little data.
    """
    T = np.asarray(T_C, dtype=float)
    u = np.asarray(u, dtype=float)
    if T.shape != u.shape or T.ndim != 1:
        raise ThermalModelError("T and u must be 1-D arrays of the same length")
    ok = np.isfinite(T[:-1]) & np.isfinite(T[1:]) & np.isfinite(u[:-1])
    if segments is not None:
        seg = np.asarray(segments)
        ok &= seg[:-1] == seg[1:]
    n = int(ok.sum())
    if n < 10:
        raise ThermalModelError(f"only {n} usable (T[k], u[k], T[k+1]) pairs; at least 10 are needed")
    A = np.column_stack([T[:-1][ok], u[:-1][ok], np.ones(n)])
    y = T[1:][ok]
    if np.ptp(u[:-1][ok]) <= 0:
        raise ThermalModelError("u never changes: the data cannot separate a2 from a3 (use voltage steps)")
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    model = ThermalModel(float(coef[0]), float(coef[1]), float(coef[2]), float(dt_s))
    resid = y - A @ coef
    return ThermalFit(model, resid, float(np.sqrt(np.mean(resid**2))), n)
