"""The affine thermal model ``T[k+1] = a1 T[k] + a2 u[k] + a3`` and its least-squares fit (pure functions).

T in degC, dt in s. The input u is either the applied voltage (``input="V"``, the paper's model, u in V)
or the electrical power heating the wire (``input="P"``, u = V i = V^2/R in W): Joule heat goes as
V^2/R, so a model linear in power fits the physics where one linear in volts cannot.
"""

from __future__ import annotations

import math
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


# --- the two-node model: the wire and the thermocouple's junction (docs/thermal.md) ----------------------

STRUCTURES = ("affine", "two_node")

# The junction's steady share of the wire's rise, rho, when a fit is not told one. The thermocouple alone
# cannot tell it: from u to the reading, the two nodes give two poles and one gain, and rho trades against
# the wire's gain a2 (docs/thermal.md). This is the smallest share among the lab's four coils as the twin
# identified them from the group's recordings (examples/twin_group_rig.toml: limb0_fwd, G_wj 0.0185 W/K
# against G_ja 0.0382 W/K; the others 0.56-0.69): the smallest share puts the wire hottest, the side a
# guard errs on.
JUNCTION_SHARE_DEFAULT = 0.33


@dataclass(frozen=True)
class TwoNodeModel:
    """The wire heated by u and cooled to the room; the junction following a share of the wire's rise::

        Tw[k+1] = a1 Tw[k] + a2 u[k] + (1 - a1) T_amb
        Tj[k+1] = e Tj[k] + (1 - e) (T_amb + rho (Tw[k] - T_amb)),   e = exp(-dt / tau_j)

    The thermocouple reads Tj. degC, s; u in V or W as ``input`` says (see :func:`model_input`).
    """

    a1: float
    a2: float
    T_amb_C: float
    tau_j_s: float
    rho: float
    dt_s: float
    input: str = "P"

    def validate(self) -> "TwoNodeModel":
        values = (self.a1, self.a2, self.T_amb_C, self.tau_j_s, self.rho, self.dt_s)
        if not all(np.isfinite(values)):
            raise ThermalModelError("two-node model parameters must be finite")
        if not 0.0 < self.a1 < 1.0:
            raise ThermalModelError(f"a1 = {self.a1:.6g}: the wire's must be in (0, 1)")
        if not self.a2 > 0.0:
            raise ThermalModelError(f"a2 = {self.a2:.6g}: must be > 0 (heating raises the wire)")
        if not (self.tau_j_s > 0.0 and self.dt_s > 0.0):
            raise ThermalModelError("tau_j_s and dt_s must be > 0")
        if not 0.0 < self.rho <= 1.0:
            raise ThermalModelError(f"junction share rho = {self.rho:g}: must be in (0, 1]")
        if self.input not in INPUTS:
            raise ThermalModelError(f"input {self.input!r}: must be one of {sorted(INPUTS)}")
        return self

    @property
    def e(self) -> float:
        return float(np.exp(-self.dt_s / self.tau_j_s))

    @property
    def tau_w_s(self) -> float:
        return -self.dt_s / float(np.log(self.a1))

    def wire(self) -> ThermalModel:
        """The wire's node as the paper's affine model, the one a supervisor guarding the wire bounds."""
        return ThermalModel(self.a1, self.a2, (1.0 - self.a1) * self.T_amb_C, self.dt_s, self.input)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A, B, C of the state ``x = (Tw - T_amb, Tj - T_amb)``: ``x[k+1] = A x[k] + B u[k]``, ``y = C x``."""
        e = self.e
        A = np.array([[self.a1, 0.0], [(1.0 - e) * self.rho, e]])
        return A, np.array([self.a2, 0.0]), np.array([0.0, 1.0])

    def at_rest(self, T_C: float) -> np.ndarray:
        """The state whose reading is ``T_C`` with both nodes steady (the junction at its share of the wire)."""
        rise = T_C - self.T_amb_C
        return np.array([rise / self.rho, rise])

    def simulate(self, u: np.ndarray, T0_C: float) -> tuple[np.ndarray, np.ndarray]:
        """The wire's and the junction's temperatures (degC) under inputs ``u`` from the rest state reading
        ``T0_C``; sample k is the state before ``u[k]`` acts."""
        from scipy.signal import lfilter

        u = np.nan_to_num(np.asarray(u, dtype=float))
        x0 = self.at_rest(T0_C)
        n = len(u)
        drive = np.concatenate([[0.0], self.a2 * u[:-1]]) if n else u
        w, _ = lfilter([1.0], [1.0, -self.a1], drive, zi=[x0[0]])       # w[k] = a1 w[k-1] + a2 u[k-1]
        e = self.e
        feed = np.concatenate([[0.0], (1.0 - e) * self.rho * w[:-1]]) if n else w
        j, _ = lfilter([1.0], [1.0, -e], feed, zi=[x0[1]])
        return w + self.T_amb_C, j + self.T_amb_C

    def describe(self) -> dict:
        return {"a1": self.a1, "a2": self.a2, "T_amb_C": self.T_amb_C, "tau_w_s": self.tau_w_s,
                "tau_j_s": self.tau_j_s, "rho": self.rho, "dt_s": self.dt_s, "input": self.input}


@dataclass(frozen=True)
class WireEstimate:
    """What the observer runs on: the model and its steady Kalman gain ``L`` (the wire's, the junction's),
    from the noise model it was designed for (``q_wire_C2``: the wire's disturbance per step,
    ``r_tc_C2``: the thermocouple's noise; variances in degC^2)."""

    model: TwoNodeModel
    gain: tuple[float, float]
    q_wire_C2: float
    r_tc_C2: float


def observer_gain(model: TwoNodeModel, q_wire_C2: float, r_tc_C2: float) -> WireEstimate:
    """The steady-state Kalman filter of ``model`` measured by its thermocouple: the disturbance enters the
    wire only (``Q = diag(q_wire, 0)``), the reading carries white noise of variance ``r_tc``."""
    from scipy.linalg import solve_discrete_are

    if not (q_wire_C2 > 0.0 and r_tc_C2 > 0.0):
        raise ThermalModelError("the observer's noise variances must be > 0")
    A, _, C = model.matrices()
    Q = np.diag([q_wire_C2, 1e-12 * q_wire_C2])
    P = solve_discrete_are(A.T, C.reshape(2, 1), Q, np.array([[r_tc_C2]]))   # the prior covariance
    L = P @ C / float(C @ P @ C + r_tc_C2)
    return WireEstimate(model, (float(L[0]), float(L[1])), float(q_wire_C2), float(r_tc_C2))


class WireObserver:
    """The wire's temperature from the thermocouple, the command and R, tick by tick: predict with the model
    under the last tick's input, correct by the gain times the reading's innovation. A missing reading
    predicts only."""

    def __init__(self, estimate: WireEstimate) -> None:
        self.estimate = estimate
        m = estimate.model
        self._A, self._B, _ = m.matrices()
        self._x: np.ndarray | None = None

    @property
    def T_wire_C(self) -> float | None:
        return None if self._x is None else float(self._x[0]) + self.estimate.model.T_amb_C

    def step(self, T_C: float | None, u_prev: float | None) -> float | None:
        """This tick's estimate, from its reading ``T_C`` and the model input that acted since the last
        tick (``u_prev``; None or NaN: none known, taken as 0)."""
        m = self.estimate.model
        if self._x is None:
            if T_C is None or not math.isfinite(T_C):
                return None
            self._x = m.at_rest(T_C)
            return self.T_wire_C
        u = u_prev if u_prev is not None and math.isfinite(u_prev) else 0.0
        x = self._A @ self._x + self._B * u
        if T_C is not None and math.isfinite(T_C):
            innovation = T_C - m.T_amb_C - x[1]
            Lw, Lj = self.estimate.gain
            x = x + np.array([Lw, Lj]) * innovation
        self._x = x
        return self.T_wire_C


@dataclass(frozen=True)
class TwoNodeFit:
    estimate: WireEstimate
    sigma: dict[str, float]          # each fitted parameter's standard error (tau_w_s, K_w, tau_j_s, T_amb_C)
    rmse_C: float                    # the simulated reading against the measured, over every run
    n_samples: int


def fit_two_node(T_C: np.ndarray, u: np.ndarray, dt_s: float, segments: np.ndarray | None = None,
                 input: str = "P", rho: float = JUNCTION_SHARE_DEFAULT) -> TwoNodeFit:
    """The two-node model's wire time constant and gain, junction lag and room temperature, fitted by least
    squares on the simulated thermocouple against the measured (each run from its own first reading, at
    rest), at the junction share ``rho`` it is told. Standard errors from the fit's Jacobian. The observer's
    noise model comes from the same data: the reading's noise is the affine model's one-step residual, and the
    wire's disturbance the one whose stationary spread on the reading is the fit's residual."""
    from scipy.optimize import least_squares

    T = np.asarray(T_C, dtype=float)
    uu = np.asarray(u, dtype=float)
    if T.shape != uu.shape or T.ndim != 1:
        raise ThermalModelError("T and u must be 1-D arrays of the same length")
    if not 0.0 < rho <= 1.0:
        raise ThermalModelError(f"junction share rho = {rho:g}: must be in (0, 1]")
    seg = np.zeros(len(T), dtype=int) if segments is None else np.asarray(segments)
    one_step = fit_thermal_model(T, uu, dt_s, seg, input=input)      # the start, and the reading's noise
    affine = one_step.model
    pieces = []
    for s in np.unique(seg):
        idx = np.flatnonzero(seg == s)
        first = idx[np.isfinite(T[idx])]
        if len(first) < 10:
            continue
        pieces.append((uu[idx[0]:idx[-1] + 1], T[idx[0]:idx[-1] + 1], float(T[first[0]])))
    if not pieces:
        raise ThermalModelError("no run has 10 readings to fit on")

    def model_of(p) -> TwoNodeModel:
        tau_w, K_w, tau_j, T_amb = p
        a1 = float(np.exp(-dt_s / tau_w))
        return TwoNodeModel(a1, float(K_w) * (1.0 - a1), float(T_amb), float(tau_j), rho, dt_s, input)

    def residuals(p) -> np.ndarray:
        m = model_of(p)
        out = []
        for u_s, T_s, T0 in pieces:
            _, Tj = m.simulate(u_s, T0)
            r = Tj - T_s
            out.append(r[np.isfinite(r)])
        return np.concatenate(out)

    tau_tc = max(affine.tau_s, 2 * dt_s) if np.isfinite(affine.tau_s) else 30.0
    K_tc = affine.a2 / (1.0 - affine.a1)
    T_amb0 = float(np.clip(affine.a3 / (1.0 - affine.a1), -20.0, 60.0))
    lo, hi = [dt_s, 1e-9, dt_s / 10, -20.0], [3600.0, 1e6, 600.0, 60.0]
    best = None
    for split in (0.9, 0.6):                     # two starts: most of the lag in the wire, or less of it
        p0 = np.clip([split * tau_tc, K_tc / rho, max((1 - split) * tau_tc, dt_s), T_amb0],
                     np.array(lo) * 1.0001, np.array(hi) * 0.9999)
        res = least_squares(residuals, p0, bounds=(lo, hi), x_scale="jac")
        if best is None or res.cost < best.cost:
            best = res
    assert best is not None
    r = best.fun
    n, k = len(r), len(best.x)
    s2 = float(r @ r) / max(n - k, 1)
    try:
        cov = np.linalg.inv(best.jac.T @ best.jac) * s2
        sig = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        sig = np.full(k, np.nan)
    model = model_of(best.x).validate()
    rmse = float(np.sqrt(np.mean(r ** 2)))
    r_tc = max(one_step.rmse_C, 0.05) ** 2
    q_wire = max((rmse / model.rho) ** 2 * (1.0 - model.a1 ** 2), 1e-6)
    estimate = observer_gain(model, q_wire, r_tc)
    names = ("tau_w_s", "K_w", "tau_j_s", "T_amb_C")
    return TwoNodeFit(estimate, {nm: float(v) for nm, v in zip(names, sig)}, rmse, n)
