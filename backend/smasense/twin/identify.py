"""Identification of the twin on recordings: a stated subset of the simulator's parameters fitted to the
recorded thermocouples and bend angles given the recorded command (docs/twin.md).

Least squares (``scipy.optimize.least_squares``, trust-region reflective, within the bounds of
:data:`FREE`) over :func:`smasense.twin.replay.replay`, from several starts run in parallel; the best
start wins. Residuals are each coil's thermocouple in units of ``SIGMA_T_C`` and each limb's angle in
units of ``SIGMA_THETA_DEG``, at every row of every file. The uncertainty of each value is the square root
of the diagonal of ``s^2 (J^T J)^-1`` at the optimum (``s^2`` the residuals' variance): a local figure,
which a value held at a bound does not have (reported as such).
"""

from __future__ import annotations

import math
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.optimize import least_squares

import smasense
from smasense.tasks import Tasks, cores
from smasense.twin.recording import COILS, LIMBS, Recording
from smasense.twin.replay import Twin, replay

SIGMA_T_C = 1.0          # a thermocouple residual of 1 degC weighs as ...
SIGMA_THETA_DEG = 1.0    # ... an angle residual of 1 deg


@dataclass(frozen=True)
class Free:
    """One fitted parameter: where it goes, its bounds, its start, and where the bounds come from."""

    name: str
    lo: float
    hi: float
    start: float
    log: bool               # fitted as log(value): a conductance, a capacity
    source: str
    offset: float = 0.0     # fitted as value + offset (a temperature shift about 0: its finite-difference step,
                            # 1 % of the fitted number, is then about 1 degC, not 0.01)


FREE: tuple[Free, ...] = (
    Free("drive_V", 3.0, 15.0, 10.0, False,
         "the supply behind the logger's PWM, not recorded: bench supplies for ~2-ohm coils, 3-15 V"),
    Free("h_W_m2K", 30.0, 400.0, 170.0, True,
         "wire to air: 30-70 in free air (Churchill-Chu, docs/physics.md 4); up to 400 where the coil lies on "
         "the silicone and conducts into it"),
    Free("junction_C_J_K", 0.01, 5.0, 0.15, True,
         "the junction's bead (about 1e-3 J/K) with the silicone around it: 0.01-5 g of silicone at ~1.3 J/(g K)"),
    Free("junction_G_wire_W_K", 1e-4, 0.05, 0.009, True,
         "wire to junction: a bead touching the wire conducts ~0.05 W/K; through a millimetre of silicone 1e-4"),
    Free("junction_G_amb_W_K", 1e-4, 0.05, 0.001, True,
         "junction to the room through the silicone and the base: as the wire-to-junction bound"),
    Free("transformation_shift_C", -25.0, 5.0, 0.0, False,
         "A_s, A_f, M_s, M_f shifted together from Dynalloy's HT (90 degC) values: its LT (70 degC) alloy is "
         "20 degC lower; the bands' widths are kept", offset=100.0),
    Free("E_limb_MPa", 0.36, 9.0, 1.79, True,
         "the limb's bending stiffness, through the modulus at the paper's 3.5 mm: its 1.79 MPa for its own limb; "
         "the group's silicone and thickness are not recorded, so E h^3 within a factor of 5 either way "
         "(a cast 1 mm thicker alone doubles it)"),
    Free("pretension_N", 0.05, 2.5, 0.5, True,
         "each coil's tension at installation: slack (0.05 N) to the force of detwinning (about 2.5 N)"),
)
REFERENCE_COIL = COILS[0]       # junction_G_wire_W_K is its conductance; the others' are scaled from it
FREE += tuple(
    Free(f"junction_scale.{coil}", 0.2, 5.0, 1.0, True,
         f"this coil's wire-to-junction conductance relative to {REFERENCE_COIL}'s (junction_G_wire_W_K): each "
         "thermocouple is placed by hand, and the same duty heats limb0_fwd's to 72-81 degC and the others' to "
         "104-115 degC")
    for coil in COILS if coil != REFERENCE_COIL)
NAMES = tuple(f.name for f in FREE)
SHIFTED = ("A_s_C", "A_f_C", "M_s_C", "M_f_C")


def twin_of(values: dict[str, float], base: Twin | None = None) -> Twin:
    """The twin with ``values`` (names of :data:`FREE`) set on ``base`` (the datasheet twin)."""
    base = base or Twin()
    p, update, coupled = base.params, dict[str, float](), dict[str, object]()
    scales = {name.split(".", 1)[1]: v for name, v in values.items() if name.startswith("junction_scale.")}
    for name, v in values.items():
        if name == "transformation_shift_C":
            update |= {k: getattr(p, k) + v for k in SHIFTED}
        elif name == "pretension_N":
            coupled[name] = v
        elif name != "drive_V" and not name.startswith("junction_scale."):
            update[name] = v
    if scales:
        coupled["junction_G_wire_scale"] = scales
    coupling = type(base.coupling)(**(base.coupling.model_dump() | coupled))
    return Twin(p.model_copy(update=update), coupling, values.get("drive_V", base.drive_V))


def residuals(rec: Recording, twin: Twin) -> np.ndarray:
    """Every coil's thermocouple and every limb's angle, twin minus recording, in sigma units (finite rows)."""
    sim = replay(rec, twin)
    parts = []
    for c in COILS:
        ok = np.isfinite(rec.T[c])
        parts.append((sim[f"T.{c}"][ok] - rec.T[c][ok]) / SIGMA_T_C)
    for limb in LIMBS:
        ok = np.isfinite(rec.theta[limb])
        parts.append((sim[f"theta.{limb}"][ok] - rec.theta[limb][ok]) / SIGMA_THETA_DEG)
    return np.concatenate(parts)


def _x_of(values: dict[str, float]) -> np.ndarray:
    return np.array([math.log(values[f.name]) if f.log else values[f.name] + f.offset for f in FREE])


def _values_of(x: np.ndarray) -> dict[str, float]:
    return {f.name: float(math.exp(v) if f.log else v - f.offset) for f, v in zip(FREE, x)}


def _bounds() -> tuple[np.ndarray, np.ndarray]:
    lo = np.array([math.log(f.lo) if f.log else f.lo + f.offset for f in FREE])
    hi = np.array([math.log(f.hi) if f.log else f.hi + f.offset for f in FREE])
    return lo, hi


def _all_residuals(x: np.ndarray, recs: list[Recording]) -> np.ndarray:
    twin = twin_of(_values_of(x))
    return np.concatenate([residuals(r, twin) for r in recs])


# The convergence test: a start ends converged when the cost, the step or the gradient stops moving by these
# (scipy's least_squares defaults, stated here so that the record says what "converged" meant); a start that
# reached max_nfev first is reported as stopped there, not converged
FTOL = XTOL = GTOL = 1e-8
STOPPED_BY = {-1: "no improvement possible", 0: "max evaluations", 1: "gtol", 2: "ftol", 3: "xtol",
              4: "ftol and xtol", 5: "Powell's ftol or xtol"}
NEAR_BEST = 0.05          # the best starts: those whose cost lies within 5 % of the lowest


# the methods a start may take: scipy's trust-region least squares on a finite-difference Jacobian (the
# default), or Powell's derivative-free search on the same cost, whose steps the phase's rough cost does not
# collapse (bench/README.md, "Does the twin's identification hang on its start?"); Powell's own test: the
# cost's relative change over an iteration below POWELL_FTOL, its steps below POWELL_XTOL (in the fitted units)
METHODS = ("lsq", "powell")
POWELL_FTOL, POWELL_XTOL = 1e-6, 1e-3
DIFF_STEP = 1e-2          # the finite-difference step, relative: smaller ones see the hysteresis's discontinuities


def _jacobian(x: np.ndarray, f0: np.ndarray, recs: list[Recording]) -> np.ndarray:
    """Forward differences of the residuals at ``x``, scipy's relative step (``DIFF_STEP * max(1, |x|)``, inward
    at an upper bound)."""
    lo, hi = _bounds()
    J = np.empty((len(f0), len(x)))
    for i in range(len(x)):
        h = DIFF_STEP * max(1.0, abs(x[i]))
        if x[i] + h > hi[i]:
            h = -h
        xi = x.copy()
        xi[i] += h
        J[:, i] = (_all_residuals(xi, recs) - f0) / h
    return J


def _one_start(args: tuple):
    x0, recs, max_nfev, *rest = args
    method = rest[0] if rest else "lsq"
    lo, hi = _bounds()
    if method == "powell":
        from scipy.optimize import minimize

        def cost(x: np.ndarray) -> float:
            r = _all_residuals(np.clip(x, lo, hi), recs)
            return 0.5 * float(r @ r)

        m = minimize(cost, np.clip(x0, lo, hi), method="Powell", bounds=list(zip(lo, hi)),
                     options={"maxfev": max_nfev, "ftol": POWELL_FTOL, "xtol": POWELL_XTOL})
        x = np.clip(m.x, lo, hi)
        fun = _all_residuals(x, recs)
        # the local interval's Jacobian, at the end point (len(x) more evaluations, not counted in the budget)
        return x, 0.5 * float(fun @ fun), _jacobian(x, fun, recs), fun, int(m.nfev), 5 if m.success else 0
    r = least_squares(_all_residuals, np.clip(x0, lo, hi), args=(recs,), bounds=(lo, hi), x_scale="jac",
                      diff_step=DIFF_STEP, max_nfev=max_nfev, ftol=FTOL, xtol=XTOL, gtol=GTOL)
    return r.x, r.cost, r.jac, r.fun, r.nfev, r.status


def starts(n: int, seed: int = 0) -> list[np.ndarray]:
    """The recordings' own reading first (a wire that cools in a few seconds, h 170; a junction reading 0.9
    of its rise, as the datasheet's beta, with a time constant of 15 s: docs/twin.md), then ``n - 1``
    starts drawn uniformly within the bounds (log-uniform where fitted as log)."""
    lo, hi = _bounds()
    rng = np.random.default_rng(seed)
    first = _x_of({f.name: f.start for f in FREE})
    return [first] + [lo + (hi - lo) * rng.random(len(FREE)) for _ in range(n - 1)]


@dataclass(frozen=True)
class Start:
    """How one start of the least squares ended."""

    cost: float
    nfev: int
    status: int                       # scipy's: > 0 converged (:data:`STOPPED_BY`), 0 at max_nfev
    values: dict[str, float]

    @property
    def converged(self) -> bool:
        return self.status > 0

    def public(self) -> dict:
        return {"cost": self.cost, "evaluations": self.nfev, "converged": self.converged,
                "stopped_by": STOPPED_BY.get(self.status, str(self.status)), "values": self.values}


@dataclass(frozen=True)
class Fit:
    values: dict[str, float]
    std: dict[str, float | None]      # None: at a bound, or not determined by the data
    at_bound: list[str]
    rms: dict[str, dict[str, float]]  # per file: "T" (degC over its driven coils) and "theta" (deg over its limbs)
    cost: float
    nfev: int
    starts: int
    files: list[dict]
    duty_max: float = 1.0             # the largest duty of any coil in the recordings: the lab's envelope
    runs: tuple[Start, ...] = ()      # every start, in the order they were given
    method: str = "lsq"               # how each start searched (:data:`METHODS`)

    def twin(self) -> Twin:
        return twin_of(self.values)

    @property
    def best_starts(self) -> tuple[Start, ...]:
        """The starts whose cost lies within :data:`NEAR_BEST` of the lowest."""
        return tuple(s for s in self.runs if s.cost <= self.cost * (1.0 + NEAR_BEST))

    def spread(self) -> dict[str, tuple[float, float]]:
        """Each value's lowest and highest over the best starts: how far the data pin it down beyond one start's
        local interval (one best start: a point)."""
        best = self.best_starts
        return {name: (min(s.values[name] for s in best), max(s.values[name] for s in best)) for name in NAMES} \
            if best else {}


def metrics(rec: Recording, twin: Twin) -> dict[str, float]:
    """What the check reports of a twin on a recording: the thermocouple RMS over its driven coils, the
    angle RMS over its moving limbs, and for each pulse of the recording the peak bend (deg, from the angle
    the pulse found) and the time from power-off until the limb is back within 10 % of that peak (s),
    recording against twin (each the mean over the file's pulses)."""
    sim = replay(rec, twin)
    out: dict[str, float] = {}
    driven = rec.driven()
    dT = np.concatenate([(sim[f"T.{c}"] - rec.T[c])[np.isfinite(rec.T[c])] for c in driven]) if driven else np.zeros(1)
    out["T_rms_C"] = float(np.sqrt(np.mean(dT**2)))
    limbs = sorted({c.split("_")[0] for c in driven})
    dth = np.concatenate([(sim[f"theta.{limb}"] - rec.theta[limb])[np.isfinite(rec.theta[limb])] for limb in limbs]) \
        if limbs else np.zeros(1)
    out["theta_rms_deg"] = float(np.sqrt(np.mean(dth**2)))
    pulses = []
    for c in driven:
        limb = c.split("_")[0]
        for on, off in _pulses(rec.t, rec.duty[c]):
            end = _next_on(rec.t, rec.duty[c], off)
            for who, th in (("rec", rec.theta[limb]), ("twin", sim[f"theta.{limb}"])):
                before = th[:on + 1][np.isfinite(th[:on + 1])]
                if not len(before) or not np.isfinite(th[on:end]).any():
                    continue
                seg = np.abs(th[on:end] - before[-1])          # the bend from where the pulse found the limb
                k_pk = int(np.nanargmax(seg))
                peak = float(seg[k_pk])
                after = np.flatnonzero((np.arange(on, end) >= off) & (seg <= 0.1 * peak))
                # NaN: not back before the next pulse or the file's end, or no bend to come back from
                back = float(rec.t[on + after[0]] - rec.t[off]) if len(after) and peak >= 0.5 else math.nan
                pulses.append((c, who, peak, back))
    for who in ("rec", "twin"):
        mine = [p for p in pulses if p[1] == who]
        if mine:
            out[f"peak_bend_deg_{who}"] = float(np.mean([p[2] for p in mine]))
            backs = [p[3] for p in mine if math.isfinite(p[3])]
            out[f"back_within_10pct_s_{who}"] = float(np.mean(backs)) if backs else math.nan
    return out


def _pulses(t: np.ndarray, duty: np.ndarray) -> list[tuple[int, int]]:
    """(first row on, first row off) of each run of nonzero duty."""
    on = duty > 0
    edges = np.flatnonzero(np.diff(on.astype(int)))
    starts = [int(e) + 1 for e in edges if not on[e]] + ([0] if on[0] else [])
    out = []
    for s in sorted(starts):
        off = np.flatnonzero(~on[s:])
        out.append((s, s + int(off[0]) if len(off) else len(t) - 1))
    return out


def _next_on(t: np.ndarray, duty: np.ndarray, off: int) -> int:
    later = np.flatnonzero(duty[off:] > 0)
    return off + int(later[0]) if len(later) else len(t)


def fit(recs: list[Recording], *, n_starts: int = 4, workers: int | None = None, max_nfev: int = 60,
        seed: int = 0, scheduler: str | None = None, scheduler_timeout_s: float = 10.0,
        on_start_done: Callable[[int], None] | None = None, start_values: list[dict[str, float]] | None = None,
        method: str = "lsq") -> Fit:
    """The best of ``n_starts`` least-squares fits of :data:`FREE` to ``recs``, the starts as tasks
    (:mod:`smasense.tasks`): on ``workers`` local processes (default one per start, up to the cores), or on
    the Dask cluster at ``scheduler``. ``on_start_done(i)`` as start ``i`` ends; what it raises stops the
    fit (the starts not begun are cancelled, the running ones end first). ``start_values``: the starts
    themselves (every name of :data:`FREE` each), in place of :func:`starts`' list. ``method``: how each start
    searches (:data:`METHODS`); ``max_nfev`` bounds its cost evaluations either way (a Powell search needs
    hundreds where the least squares stops after tens)."""
    if not recs:
        raise ValueError("no recording to fit")
    if n_starts < 1 or max_nfev < 1:
        raise ValueError(f"n_starts ({n_starts}) and max_nfev ({max_nfev}) must be at least 1")
    if method not in METHODS:
        raise ValueError(f"no method {method!r}: one of {', '.join(METHODS)}")
    x0s = [_x_of(v) for v in start_values] if start_values else starts(n_starts, seed)
    jobs = [(x0, recs, max_nfev, method) for x0 in x0s]
    with Tasks(workers or min(len(jobs), cores()), scheduler, scheduler_timeout_s) as tasks:
        results = tasks.map(_one_start, jobs, on_done=on_start_done)
    x, cost, J, fun, _, _ = min(results, key=lambda r: r[1])
    values = _values_of(x)
    lo, hi = _bounds()
    at_bound = [f.name for f, v, a, b in zip(FREE, x, lo, hi) if min(v - a, b - v) < 1e-6 * max(1.0, b - a)]
    dof = max(len(fun) - len(x), 1)
    s2 = float(fun @ fun) / dof
    std: dict[str, float | None] = {}
    try:
        cov = np.linalg.inv(J.T @ J) * s2
    except np.linalg.LinAlgError:
        cov = None
    for i, f in enumerate(FREE):
        if cov is None or f.name in at_bound or not cov[i, i] > 0:
            std[f.name] = None
        else:
            sd = math.sqrt(cov[i, i])
            std[f.name] = values[f.name] * sd if f.log else sd      # log-parameters: d(value) = value d(log value)
    twin = twin_of(values)
    rms = {r.name: {k: v for k, v in metrics(r, twin).items() if k in ("T_rms_C", "theta_rms_deg")} for r in recs}
    return Fit(values, std, at_bound, rms, float(cost), int(sum(r[4] for r in results)), len(jobs),
               [{"name": r.name, "sha256": r.sha256} for r in recs],
               max(float(np.nanmax(np.abs(d))) for r in recs for d in r.duty.values()),
               tuple(Start(float(r[1]), int(r[4]), int(r[5]), _values_of(r[0])) for r in results), method)


def code_version() -> str:
    """The package's version and, from a checkout, its commit."""
    try:
        rev = subprocess.run(["git", "-C", str(Path(smasense.__file__).parent), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev = ""
    return f"{getattr(smasense, '__version__', '0')}{'+' + rev if rev else ''}"
