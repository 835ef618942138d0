"""The affine thermal model ``T[k+1] = a1 T[k] + a2 u[k] + a3`` and its least-squares fit (pure functions).

T in degC, dt in s. The input u is either the applied voltage (``input="V"``, the paper's model, u in V)
or the electrical power heating the wire (``input="P"``, u = V i = V^2/R in W): Joule heat goes as
V^2/R, so a model linear in power fits the physics where one linear in volts cannot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class ThermalModelError(ValueError):
    pass


INPUTS = {"V": "V", "P": "W"}      # model input -> unit of u


def model_input(u_V, R_ohm, input: str):
    """The model's input for applied volts ``u_V`` across a wire of resistance ``R_ohm``:
    the voltage itself (``"V"``) or the power ``u^2/R`` (``"P"``; NaN where R is unknown)."""
    u = np.asarray(u_V, dtype=float)
    if input == "V":
        return u
    if input == "P":
        R = np.asarray(R_ohm, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(R > 0, u * u / R, np.nan)
    raise ThermalModelError(f"input {input!r}: must be one of {sorted(INPUTS)}")


@dataclass(frozen=True)
class ThermalModel:
    a1: float
    a2: float
    a3: float
    dt_s: float
    input: str = "V"             # "V": u in volts (the paper's); "P": u in watts

    def validate(self) -> "ThermalModel":
        if not (np.isfinite(self.a1) and np.isfinite(self.a2) and np.isfinite(self.a3)):
            raise ThermalModelError("thermal model coefficients must be finite")
        if not abs(self.a1) < 1.0:
            raise ThermalModelError(f"a1 = {self.a1:.6g}: |a1| must be < 1 (a stable model)")
        if not self.a2 > 0.0:
            raise ThermalModelError(f"a2 = {self.a2:.6g}: a2 must be > 0 (heating raises T)")
        if not self.dt_s > 0.0:
            raise ThermalModelError("dt_s must be > 0")
        if self.input not in INPUTS:
            raise ThermalModelError(f"input {self.input!r}: must be one of {sorted(INPUTS)}")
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


def fit_thermal_model(T_C: np.ndarray, u: np.ndarray, dt_s: float, segments: np.ndarray | None = None,
                      input: str = "V") -> ThermalFit:
    """Least squares over consecutive valid pairs ``(T[k], u[k]) -> T[k+1]``; ``u`` already in the
    model's ``input`` (see :func:`model_input`).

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
    model = ThermalModel(float(coef[0]), float(coef[1]), float(coef[2]), float(dt_s), input)
    resid = y - A @ coef
    return ThermalFit(model, resid, float(np.sqrt(np.mean(resid**2))), n)
