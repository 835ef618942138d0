"""The simulated rig, of any layout: the physics of :mod:`smasense.rig.sim.kernel` stepped in time behind
the same Rig protocol as hardware, with one supply channel and one thermocouple per coil and one camera
angle, force plate and bend sensor per limb, each with its sensor model (docs/physics.md 6 and 11).

One coil (``sim``) is the layout of one; ``sim:pair`` and ``sim:two-limbs`` are the built-in layouts of
several. Readings come as the layout's sample columns (bare on one coil, ``V.fwd``, ``T.limb0_rev``,
``theta.limb1``, ... with several), so a session, recorder or export takes them as they are. Each
instrument has its own calibration errors and faults; noise comes from one seeded source, so a run is a
function of its seed and of the commands at its ticks.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from types import EllipsisType

import numpy as np

from smasense import limits
from smasense.errors import ParamError
from smasense.jit import njit
from smasense.layout import ONE_COIL, Layout, pair, two_limbs
from smasense.rig.base import Clock, DeviceNotConnectedError, Reading, RigDescription, SimClock
from smasense.rig.sim import bend, document, kernel
from smasense.rig.sim import physics as ph
from smasense.rig.sim import sensors as sn
from smasense.rig.sim.bend import BendSensor
from smasense.rig.sim.params import SimParams

PER_COIL_FAULTS = ("tc_open", "tc_dropout_prob", "current_stuck_A", "tc_nan")
RIG_FAULTS = ("psu_disconnected", "read_delay_s", "read_hang_s")
PER_LIMB_FAULTS = ("camera_lost",)


class TooManyLoads(ValueError):
    """A push or pad beyond ``limits.MAX_ACTIVE_LOADS`` in progress (HTTP 422 at the API)."""


# what a compiled advance reports (bits of its return value)
STRIPS_LOW, NOISE_LOW, SOME_NAN = 1, 2, 4


@njit
def advance(CS, K, E, LS, LP, order, V, X, n_full, pulses, pads, next_t, period, C, Fc, Fl, Oc, Ol, pipe, meta,
            normals, uniforms, noise, strips, strip_normals, read) -> int:
    """Physics steps (``X`` = dt, dt_last, T_amb, t0), each followed by the instruments due at its end;
    then the camera frames whose latency has passed become visible. With ``read``, each limb's bend
    strip is read at the end too (``Ol[l, O_BEND]``), warmed by the mean rise of its limb's coils, and each
    coil's true wire temperature copied (``Oc[k, O_TW]``).
    Returns ``STRIPS_LOW | NOISE_LOW | SOME_NAN``, as they hold: a strip's or the instruments' block of
    draws needs refilling before the next call; a reading has no usable value."""
    dt, dt_last, T_amb, t0 = X[0], X[1], X[2], X[3]
    n = n_full + (1 if dt_last > 0.0 else 0)
    t = t0
    for j in range(n):
        h = dt if j < n_full else dt_last
        t = t0 + j * dt + h
        kernel.step(CS, K, E, LS, LP, order, V, h, T_amb, t, pulses, pads)
        sn.sample_due(t, V, CS, K, LS, next_t, period, C, Fc, Fl, Oc, Ol, pipe, meta, normals, uniforms, noise)
    flags = NOISE_LOW if noise[sn.N_NEXT_NORMAL] > sn.LOW or noise[sn.N_NEXT_UNIFORM] > sn.LOW else 0
    for l in range(LS.shape[0]):
        while meta[l, 1] > 0 and pipe[l, meta[l, 0], 0] <= t + 1e-12:
            Ol[l, sn.O_THETA] = pipe[l, meta[l, 0], 1]
            meta[l, 0] = (meta[l, 0] + 1) % sn.PIPE
            meta[l, 1] -= 1
        if read:
            rise, n_coils = 0.0, 0
            for k in range(CS.shape[0]):
                if int(E[k, kernel.E_LIMB]) == l:
                    rise += CS[k, ph.S_TW]
                    n_coils += 1
            rise = rise / n_coils - T_amb
            Ol[l, sn.O_BEND] = bend.strip_read(strips[l], strip_normals[l], t, math.degrees(LS[l, kernel.L_THETA]),
                                               rise, noise[sn.N_ON] != 0)
            if strips[l, bend.S_CURSOR] > bend.LOW:
                flags |= STRIPS_LOW
    if read:
        for k in range(CS.shape[0]):
            Oc[k, sn.O_TW] = CS[k, ph.S_TW]
        for x in Oc.flat:
            if math.isnan(x):
                return flags | SOME_NAN
        for x in Ol.flat:
            if math.isnan(x):
                return flags | SOME_NAN
    return flags


@dataclass(frozen=True)
class CoilTruth:
    """One coil's hidden state (for tests and docs; the controller never sees it)."""

    T_w: float            # wire temperature, degC
    T_tc: float           # thermocouple junction, degC
    F_coil: float         # coil force, N
    R_wire: float         # wire resistance without leads, ohm
    xi: float             # total martensite fraction
    detwinned: float      # detwinned martensite, as a fraction of the wire (m_S)
    detwinned_weight: float   # the detwinned population's share of the wire
    T_junction: float = math.nan   # the junction node's temperature, degC (docs/physics.md 12; NaN: no node)


@dataclass(frozen=True)
class LimbTruth:
    """One limb's hidden state."""

    theta: float          # rad, relative to the base (or the parent's tip) tangent
    theta_eq: float       # rad, the angle it relaxes to
    F_plate: float        # N, the plate's normal force
    F_tip: float          # N, pushes and pads


SERIES = {"sim:two-limbs": {"limb1": "limb0"}}
LIMB_LENGTHS_MM = {"sim:two-limbs": (94.0, 94.0)}   # the group's tag chain: 0.188 m over two limbs


DRIFT_STREAM = 1          # a run's drift draws from its seed's second stream, so its noise stays what it was


class SimulatedRig:
    """Simulated coils on one or more limbs, behind the layout's readings.

    Physics advances in ``physics_dt_s`` steps up to ``clock.now()`` whenever the rig is read or
    commanded, so the same seed and the same commands at the same ticks give identical samples.
    ``apply({name: V})`` sets named coils (the others keep their voltage); one number sets every coil.
    ``instrument_seed``: the supplies' and thermocouples' calibration errors, shared by the rigs given
    the same one (one bench's runs); None: drawn from the run's own noise.
    """

    def __init__(self, params: SimParams | None = None, *, layout: Layout = ONE_COIL,
                 coupling: kernel.CouplingParams | None = None, parents: dict[str, str] | None = None,
                 seed: int | None = None, clock: Clock | None = None, plate_mm: float | None = None,
                 instrument_seed: int | None = None) -> None:
        self.layout = layout
        self.params = params or SimParams()
        self.coupling = coupling or kernel.CouplingParams()
        self.clock = clock or SimClock(1.0)
        self.seed = seed
        self.noise = sn.Noise(seed)
        self.T_amb_C = self.params.T_amb_C
        self.parents = dict(parents or {})
        self._lock = threading.Lock()
        self.K, self.E, self.LP, self.order = kernel.build_constants(layout, self.params, self.coupling,
                                                                     parents=self.parents)
        self.CS, self.LS = kernel.initial_state(self.T_amb_C, self.K, self.E, self.LP, self.order, self.params)
        self.names = [a.name for a in layout.actuators]
        self.limb_names = [limb.name for limb in layout.limbs]
        n_c, n_l = len(self.names), len(self.limb_names)
        self.V = np.zeros(n_c)
        self._t = self.clock.now()
        self._pulses, self._pads = kernel.NO_PULSES, kernel.NO_PADS
        # each limb's plate: (mm from it or None: no plate, side, where along it: None the tip)
        self._plates: dict[str, tuple[float | None, int, float | None]] = {n: (None, 1, None) for n in self.limb_names}
        p = self.params
        self.period = np.array(
            [1.0 / p.psu_rate_hz, 1.0 / p.tc_rate_hz] * n_c + [1.0 / p.cam_rate_hz, 1.0 / p.plate_rate_hz] * n_l
        )
        self.next_t = np.zeros(2 * (n_c + n_l))
        self.C = sn.sensor_constants(p)
        cal = sn.Noise(instrument_seed) if instrument_seed is not None else self.noise
        # each coil's supply channel and thermocouple its own calibration errors, drawn once
        self.Fc = np.array([sn.calibration(p, cal) for _ in range(n_c)])
        self.Fl = sn.camera_calibration(p, cal, n_l)
        if instrument_seed is not None and p.run_drift > 0:      # this run's drift about its bench's instrument
            drift = sn.Noise(None if seed is None else [seed, DRIFT_STREAM])    # apart from the run's noise
            fresh = np.array([sn.calibration(p, drift) for _ in range(n_c)])
            for j, nominal in sn.CALIBRATED:
                self.Fc[:, j] += p.run_drift * (fresh[:, j] - nominal)
            self.Fl += p.run_drift * sn.camera_calibration(p, drift, n_l)
        # what a read sees, one flat row in the order of the reading's columns: each coil's cells, then each limb's
        self._out = np.full(4 * n_c + 3 * n_l, np.nan)
        self.Oc, self.Ol = self._out[:4 * n_c].reshape(n_c, 4), self._out[4 * n_c:].reshape(n_l, 3)
        self.pipe = np.zeros((n_l, sn.PIPE, 2))
        self.meta = np.zeros((n_l, 2), dtype=np.int64)
        self._X = np.zeros(4)
        # draws per step at most: normals V, i, T per coil and theta, F per limb; uniforms a dropout per coil
        # and a frame drop, an outlier and its sign per limb
        self._max_steps = sn.Noise.RESERVE // max(3 * n_c + 2 * n_l, n_c + 3 * n_l)
        self._closed = False
        self.psu_disconnected = False
        self.read_delay_s = 0.0       # each read takes this long in rig time (an overrunning tick)
        self.read_hang_s = 0.0        # each read blocks this long in wall time (a hung driver)
        self._tc_nan: set[str] = set()   # thermocouples that report NaN (a driver that parsed garbage)
        # one bend sensor per limb (docs/physics.md 11), each with its own seeded noise; their rows live in
        # the arrays the compiled read walks
        self.bends = {
            name: BendSensor(seed=None if seed is None else seed * 100 + j) for j, name in enumerate(self.limb_names)
        }
        self.strips, self.strip_normals = np.zeros((n_l, bend.N_S)), np.zeros((n_l, bend.BLOCK))
        for j, name in enumerate(self.limb_names):
            self.bends[name].adopt(self.strips[j], self.strip_normals[j])
        self._index = {name: k for k, name in enumerate(self.names)}
        _warm(self.params)
        col = layout.column        # the reading's column names, in the order of Oc's and Ol's cells
        self._columns = [col(base, name) for name in self.names for base in ("V", "i", "T", "T_wire")] + \
            [col(base, name) for name in self.limb_names for base in ("theta", "F_ext", "bend")]
        if plate_mm is not None:
            self.set_plate(None, plate_mm)

    # --- Rig protocol ---------------------------------------------------------------------------------
    def describe(self) -> RigDescription:
        n = len(self.names)
        return RigDescription(
            kind="sim", name="simulated SMA limb, one coil" if n == 1 else f"simulated SMA limbs, {n} coils",
            V_min_V=0.0, V_max_V=self.params.V_max_V,
            R_nominal_ohm=ph.wire_resistance_ohm(self.params.T_amb_C, 1.0, 0.0, self.params) + self.params.R_lead_ohm,
            has_force_plate=True, layout=self.layout, has_bend=True, A_s_C=self.params.A_s_C,
            thermocouple_lag_s=self._thermocouple_lag_s(),
            details={"seed": self.seed, "T_amb_C": self.T_amb_C, "parents": self.parents,
                     "physics_dt_s": self.params.physics_dt_s,
                     "zeta_N": {limb: float(self.LP[j, kernel.LP_ZETA]) for j, limb in enumerate(self.limb_names)}})

    def _thermocouple_lag_s(self) -> float:
        """The reading's time constant behind the wire: the junction node's C / (G_wire + G_amb) where the
        twin has one (its first coil's), else the datasheet twin's first-order lag ``tc_tau_s``."""
        p = self.params
        if p.junction_C_J_K > 0:
            return p.junction_C_J_K / (p.junction_G_wire_W_K + p.junction_G_amb_W_K)
        return p.tc_tau_s

    def apply(self, voltages: dict[str, float] | float) -> None:
        """Set the named coils' supply voltages (each in 0..V_max); the others keep theirs. One number
        sets every coil (``apply(0.0)``: all off)."""
        if not isinstance(voltages, dict):
            voltages = dict.fromkeys(self.names, float(voltages))
        index, V_max = self._index, self.params.V_max_V
        rows = []
        for name, v in voltages.items():
            k = index.get(name)
            if k is None:
                raise ValueError(f"no actuator {name!r}; this rig has {self.names}")
            if not (0.0 <= v <= V_max):
                raise ValueError(f"voltage {v} V for {name} outside the supply's 0..{V_max} V")
            rows.append((k, float(v)))
        with self._lock:
            self._check_connected()
            t = self.clock.now()
            if t - self._t > 1e-12:
                self._advance(t)
            V = self.V
            for k, v in rows:
                V[k] = v

    def read(self) -> Reading:
        """Every coil's V, i, T and every limb's theta, F_ext and bend, named by the layout (None: no value)."""
        if self.read_hang_s > 0:                   # outside the lock: a hung transport, not a locked rig
            time.sleep(self.read_hang_s)
        if self.read_delay_s > 0:
            self.clock.sleep_until(self.clock.now() + self.read_delay_s)
        with self._lock:
            if self._closed or self.psu_disconnected:
                self._check_connected()
            t = self.clock.now()
            flags = self._advance(t, read=True)
            values = self._out.tolist()
            out: dict[str, float | None] = dict(zip(self._columns, values))
            if flags & SOME_NAN:
                out = {name: None if v != v else v for name, v in out.items()}
            for name in self._tc_nan:
                out[self.layout.column("T", name)] = math.nan
            return Reading(t, out)

    def close(self) -> None:
        with self._lock:
            self.V[:] = 0.0
            self._closed = True

    @property
    def applied_V(self) -> dict[str, float]:
        """The voltage each supply channel is set to now (what the last successful apply commanded)."""
        return {name: float(v) for name, v in zip(self.names, self.V)}

    # --- scenario -------------------------------------------------------------------------------------
    def set_plate(self, limb: str | None, plate_mm: float | None, side: int = 1, at_mm: float | None = None) -> None:
        """A rigid plate ``plate_mm`` from limb ``limb``'s tip (or from its point at ``at_mm`` from the base)
        on side ``side`` (None: no plate); ``limb`` None names the only limb."""
        j = self._limb(limb)
        limb = self.limb_names[j]
        if side not in (1, -1):
            raise ParamError("side", "a plate's side is +1 or -1")
        s = self._check_at(j, at_mm, "plate_at_mm")          # checked before anything changes
        with self._lock:
            self._advance(self.clock.now())
            self._plates[limb] = (None if plate_mm is None else float(plate_mm), side, at_mm)
            self.LP[j, kernel.LP_PLATE_S] = s
            if plate_mm is None:
                self.LP[j, kernel.LP_PLATE_SIDE] = 0.0
            else:
                self.LP[j, kernel.LP_THC] = ph._contact_angle(float(plate_mm), float(self.LP[j, kernel.LP_L]), s)
                self.LP[j, kernel.LP_PLATE_SIDE] = side

    def _check_at(self, j: int, at_mm: float | None, field: str = "at_mm") -> float:
        """Arc length from limb ``j``'s base of a load or plate (None: its tip); ParamError on ``field``
        beyond the limb."""
        L = float(self.LP[j, kernel.LP_L])
        if at_mm is None:
            return L
        if not 0.1 * L <= at_mm <= L:
            raise ParamError(field, f"a contact acts {0.1 * L:g}..{L:g} mm from the limb's base, not at {at_mm:g} mm")
        return float(at_mm)

    def push(self, force_N: float, duration_s: float, limb: str | None = None, at_mm: float | None = None) -> None:
        """A raised-cosine push of peak ``force_N`` on a limb at ``at_mm`` from its base (its tip; positive
        opposes positive theta), starting now; ``limb`` may be left out on a rig with one limb."""
        j = self._limb(limb)
        s = self._check_at(j, at_mm)
        with self._lock:
            self._advance(self.clock.now())
            self._check_loads()
            self._pulses = np.vstack([self._pulses, [j, self.clock.now(), force_N, duration_s, s]])

    def press(self, depth_mm: float, duration_s: float, stiffness_N_per_mm: float = 0.8, limb: str | None = None,
              side: int = 1, at_mm: float | None = None) -> None:
        """A compliant pad on side ``side`` of a limb, pressed ``depth_mm`` into it at ``at_mm`` from its base
        (its tip), starting now."""
        j = self._limb(limb)
        if side not in (1, -1):
            raise ParamError("side", "a pad's side is +1 or -1")
        s = self._check_at(j, at_mm)
        with self._lock:
            self._advance(self.clock.now())
            self._check_loads()
            theta = float(self.LS[j, kernel.L_THETA])
            y0 = side * math.copysign(ph.point_displacement_scalar(abs(theta), s, float(self.LP[j, kernel.LP_L])),
                                      theta)
            self._pads = np.vstack(
                [self._pads, [j, side, self.clock.now(), y0, depth_mm, duration_s, stiffness_N_per_mm, s]]
            )

    def _check_loads(self) -> None:
        """Pushes and pads cost every physics step: at most ``limits.MAX_ACTIVE_LOADS`` at once."""
        self._drop_finished(self.clock.now())
        if len(self._pulses) + len(self._pads) >= limits.MAX_ACTIVE_LOADS:
            raise TooManyLoads(f"{limits.MAX_ACTIVE_LOADS} pushes and pads are in progress: wait for one to end")

    def _drop_finished(self, t: float) -> None:
        if len(self._pulses):
            self._pulses = self._pulses[self._pulses[:, 1] + self._pulses[:, 3] >= t]
        if len(self._pads):
            self._pads = self._pads[self._pads[:, 2] + self._pads[:, 5] >= t]

    # --- SimControls (PUT /api/rig/sim, POST /api/rig/sim/push, PUT /api/rig/sim/faults) -----------------
    @property
    def sim(self) -> "SimulatedRig":
        return self

    def scenario(self) -> dict:
        return {"plates": {name: (None if mm is None else {"plate_mm": mm, "side": side,
                                                          **({"at_mm": at} if at is not None else {})})
                           for name, (mm, side, at) in self._plates.items()},
                "T_amb_C": self.T_amb_C, "noise": self.noise.enabled, "speed": getattr(self.clock, "speed", None),
                "faults": self.faults()}

    def set_scenario(self, *, plate_mm: float | None | EllipsisType = ..., T_amb_C: float | None = None,
                     noise: bool | None = None, limb: str | None = None, side: int = 1,
                     plate_at_mm: float | None | EllipsisType = ...) -> dict:
        """The plate of ``limb`` (None: the only limb) on ``side``, touching it at ``plate_at_mm`` from its
        base (None: its tip); ``...`` leaves either as it is. Checked whole before anything changes."""
        if not (isinstance(plate_mm, EllipsisType) and isinstance(plate_at_mm, EllipsisType)):
            mm, _, at = self._plates[self.limb_names[self._limb(limb)]]
            self.set_plate(limb, mm if isinstance(plate_mm, EllipsisType) else plate_mm, side,
                           at if isinstance(plate_at_mm, EllipsisType) else plate_at_mm)
        with self._lock:
            if T_amb_C is not None:
                self.T_amb_C = T_amb_C
            if noise is not None:
                self.noise.enabled = noise
        return self.scenario()

    def start_at(self, temperatures_C: dict[str, float]) -> None:
        """Put the named coils' wire, junction and thermocouple at these temperatures now, as a recording's
        first readings found them (the others stay where they are). Only below the austenite start, where
        the wire is martensite as it started: a warmer start has a phase history this cannot know."""
        rows = {}
        for name, T in temperatures_C.items():
            k = self._index.get(name)
            if k is None:
                raise ParamError("actuator", f"no actuator {name!r}; this rig has {self.names}")
            if not (math.isfinite(T) and -20.0 <= T < float(self.K[k, ph.K_AS])):
                raise ParamError("temperatures_C", f"{name}: {T} degC is not a martensite start "
                                 f"(below the austenite start, {float(self.K[k, ph.K_AS]):g} degC)")
            rows[k] = float(T)
        with self._lock:
            self._advance(self.clock.now())
            for k, T in rows.items():
                self.CS[k, ph.S_TW] = self.CS[k, ph.S_TTC] = self.CS[k, kernel.C_TJ] = T
                self.CS[k, kernel.C_T_PREV] = T

    def faults(self) -> dict:
        """The faults on now: the rig's, each limb's camera and each coil's thermocouple and current readback."""
        per = {}
        for k, name in enumerate(self.names):
            stuck = float(self.Fc[k, sn.F_I_STUCK])
            per[name] = {
                "tc_open": bool(self.Fc[k, sn.F_TC_OPEN]),
                "tc_dropout_prob": float(self.Fc[k, sn.F_TC_DROPOUT]),
                "current_stuck_A": None if stuck != stuck else stuck,
                "tc_nan": name in self._tc_nan,
            }
        return {"psu_disconnected": self.psu_disconnected, "read_delay_s": self.read_delay_s,
                "read_hang_s": self.read_hang_s,
                "camera_lost": {name: bool(self.Fl[j, sn.FL_CAM_LOST]) for j, name in enumerate(self.limb_names)},
                "actuators": per}

    def set_faults(self, actuator: str | None = None, limb: str | None = None, **changes) -> dict:
        """``psu_disconnected``, ``read_delay_s``, ``read_hang_s`` for the rig; ``tc_open``, ``tc_dropout_prob``,
        ``current_stuck_A``, ``tc_nan`` for one ``actuator``; ``camera_lost`` for one ``limb`` (either may be
        left out where the rig has one). Checked whole before anything changes: a bad name or value leaves
        every fault as it was (ValueError). None switches a fault off."""
        unknown = set(changes) - set(PER_COIL_FAULTS) - set(RIG_FAULTS) - set(PER_LIMB_FAULTS)
        if unknown:
            raise ValueError(f"unknown fault {sorted(unknown)[0]!r}")
        coil_changes = {k: v for k, v in changes.items() if k in PER_COIL_FAULTS}
        if actuator is None and len(self.names) == 1:
            actuator = self.names[0]
        if (coil_changes or actuator is not None) and actuator not in self.names:
            raise ValueError(f"name the actuator for {sorted(coil_changes)}: one of {self.names}" if actuator is None
                             else f"no actuator {actuator!r}; this rig has {self.names}")
        p = changes.get("tc_dropout_prob")
        if p is not None and not 0.0 <= float(p) <= 1.0:
            raise ValueError("tc_dropout_prob is a probability in [0, 1]")
        delays = {key: float(changes[key] or 0.0) for key in ("read_delay_s", "read_hang_s") if key in changes}
        bad = next((key for key, value in delays.items() if not 0.0 <= value <= 5.0), None)
        if bad is not None:
            raise ValueError(f"{bad} must be within 0..5 s")
        j = self._limb(limb) if "camera_lost" in changes or limb is not None else None
        k = self._index[actuator] if actuator is not None else None
        with self._lock:                       # everything checked: apply it all
            if coil_changes and k is not None:
                self._coil_faults(k, **coil_changes)
            if "psu_disconnected" in changes:
                self.psu_disconnected = bool(changes["psu_disconnected"])
            for key, value in delays.items():
                setattr(self, key, value)
            if j is not None and "camera_lost" in changes:
                self.Fl[j, sn.FL_CAM_LOST] = float(bool(changes["camera_lost"]))
        return self.faults()

    def _coil_faults(self, k: int, **faults) -> None:
        """Apply checked per-coil faults to coil ``k`` (the caller holds the lock)."""
        for key, value in faults.items():
            if key == "tc_open":
                self.Fc[k, sn.F_TC_OPEN] = float(bool(value))
            elif key == "tc_dropout_prob":
                self.Fc[k, sn.F_TC_DROPOUT] = float(value or 0.0)
            elif key == "current_stuck_A":
                self.Fc[k, sn.F_I_STUCK] = math.nan if value is None else float(value)
            elif key == "tc_nan":
                (self._tc_nan.add if value else self._tc_nan.discard)(self.names[k])

    # --- truth -----------------------------------------------------------------------------------------
    def coil(self, name: str | None = None) -> CoilTruth:
        """Coil ``name``'s hidden state (None: the rig's only coil)."""
        if name is None and len(self.names) == 1:
            name = self.names[0]
        if name not in self.names:
            raise ValueError(f"no actuator {name!r}; this rig has {self.names}")
        r = self.CS[self._index[name]]
        w_S = float(r[kernel.C_WS])
        return CoilTruth(float(r[ph.S_TW]), float(r[ph.S_TTC]), float(r[ph.S_FCOIL]), float(r[ph.S_RWIRE]),
                         float(r[ph.S_XI]), w_S * float(r[ph.S_POP_S + ph.P_XI]), w_S,
                         float(r[kernel.C_TJ]) if self.K[self._index[name], ph.K_CJ] > 0 else math.nan)

    def truths(self) -> tuple[list[float], list[float]]:
        """Every coil's thermocouple junction (degC, in the layout's order) and every limb's angle (rad), as
        :meth:`coil` and :meth:`limb` give them one at a time (a replay reads them on every row)."""
        return self.CS[:, ph.S_TTC].tolist(), self.LS[:, kernel.L_THETA].tolist()

    def limb(self, name: str | None = None) -> LimbTruth:
        """Limb ``name``'s hidden state (None: the rig's only limb)."""
        r = self.LS[self._limb(name)]
        return LimbTruth(float(r[kernel.L_THETA]), float(r[kernel.L_THETA_EQ]), float(r[kernel.L_FPLATE]),
                         float(r[kernel.L_TIP]))

    # --- internals ------------------------------------------------------------------------------------
    def _limb(self, name: str | None) -> int:
        if name is None and len(self.limb_names) == 1:
            return 0
        if name not in self.limb_names:
            raise ParamError("limb", f"no limb {name!r}; this rig has {self.limb_names}")
        return self.limb_names.index(name)

    def _check_connected(self) -> None:
        if self._closed:
            raise DeviceNotConnectedError("simulated rig is closed")
        if self.psu_disconnected:
            raise DeviceNotConnectedError("power supply not responding (injected fault)")

    def _advance(self, t_end: float, read: bool = False) -> int:
        """Step the physics up to ``t_end`` in ``physics_dt_s`` steps (the last one shorter if need be);
        each instrument samples at the first step end at or after each of its due times. A long span goes
        in chunks, so that one compiled call never draws more noise than the block has left. ``read``: the
        bend strips are read at ``t_end`` (by the last call, one of no steps when no time has passed).
        Returns the last call's flags (0 when none was made)."""
        dt, X = self.params.physics_dt_s, self._X
        while True:
            t0 = self._t
            span = t_end - t0
            if span > 1e-12:
                n_full = int(span / dt + 1e-9)
                last = n_full <= self._max_steps
                if last:
                    dt_last, chunk_end = span - n_full * dt, t_end
                else:
                    n_full, dt_last, chunk_end = self._max_steps, 0.0, t0 + self._max_steps * dt
            elif read:
                n_full, dt_last, chunk_end, last = 0, 0.0, t0, True
            else:
                return 0
            if self._pulses.shape[0] or self._pads.shape[0]:
                self._drop_finished(t0)
            X[0], X[1], X[2], X[3] = dt, dt_last if dt_last > 1e-12 else 0.0, self.T_amb_C, t0
            flags = advance(self.CS, self.K, self.E, self.LS, self.LP, self.order, self.V, X, n_full, self._pulses,
                            self._pads, self.next_t, self.period, self.C, self.Fc, self.Fl, self.Oc, self.Ol,
                            self.pipe, self.meta, self.noise.normals, self.noise.uniforms, self.noise.state,
                            self.strips, self.strip_normals, read and last)
            if flags & NOISE_LOW:
                self.noise.ensure()
            if flags & STRIPS_LOW:
                for sensor in self.bends.values():
                    sensor.refill()
            self._t = chunk_end
            if last:
                return flags


_warmed = False
_warm_lock = threading.RLock()          # the scratch rig re-enters


def _warm(p: SimParams) -> None:
    """Compile every kernel a read calls, once per process, before any loop runs.

    Numba compiles on the first call; without its on-disk cache (a fresh clone, a new Python) that
    took seconds in the first read, and the first read is the control loop's first tick: the watchdog
    fired at start-up. A scratch pair (its own noise, never the caller's) reads once with a coil on, a
    plate, a push and a pad, so the types the loop will meet are all compiled here, on the thread that
    builds the rig.
    """
    global _warmed
    with _warm_lock:
        if _warmed:
            return
        _warmed = True                 # before the scratch rig, which must not warm itself
        scratch = SimulatedRig(p, layout=pair(), seed=0, clock=SimClock(None))
        scratch.set_plate("limb", 30.0, -1)
        scratch.apply({"fwd": min(1.0, p.V_max_V)})
        scratch.push(0.01, 0.05)
        scratch.press(1.0, 0.05)
        scratch.clock.sleep_until(0.1)
        scratch.read()
        scratch.close()


BUILT_IN = ("sim", "sim:pair", *SERIES)


def built_in(name: str, params: SimParams | None = None, coupling: kernel.CouplingParams | None = None,
             **kw) -> SimulatedRig:
    """``sim`` (one coil), ``sim:pair`` (the paper's limb with coils on both edges) or ``sim:two-limbs``
    (the group's rig)."""
    if name == "sim":
        return SimulatedRig(params, coupling=coupling, **kw)
    if name == "sim:pair":
        return SimulatedRig(params, layout=pair(), coupling=coupling, **kw)
    if name == "sim:two-limbs":
        q = coupling or kernel.CouplingParams(limb_L_mm=LIMB_LENGTHS_MM[name])
        return SimulatedRig(params, layout=two_limbs(), coupling=q, parents=SERIES[name], **kw)
    raise ValueError(f"no built-in rig {name!r}: one of {', '.join(BUILT_IN)}")


def load_coupling(path: str | Path | None, name: str) -> kernel.CouplingParams | None:
    """The coupling a twin's TOML (``smasense twin fit``, docs/twin.md) gives the built-in rig ``name``: all
    of it on the rig it was identified on; on another, only the fields that name no coil or limb (its
    pretension, detwinning, cross-conductance). None: the file is not a twin's, or gives no coupling."""
    if path is None or Path(path).suffix != ".toml":
        return None
    return coupling_of(document.read(path)[0], name)


def coupling_of(doc: dict, name: str) -> kernel.CouplingParams | None:
    """:func:`load_coupling` of a twin's TOML already parsed."""
    if not isinstance(doc.get("identification"), dict) or not isinstance(doc.get("coupling"), dict):
        return None
    values = dict(doc["coupling"])
    if doc["identification"].get("rig") != name:
        for own in ("limb_L_mm", "junction_G_wire_scale"):
            values.pop(own, None)
    base = kernel.CouplingParams(limb_L_mm=LIMB_LENGTHS_MM.get(name))
    return kernel.CouplingParams(**(base.model_dump() | values))
