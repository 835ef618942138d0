"""The compiled step of a simulated rig of any layout: coils on limbs (docs/physics.md sections 1-5, 9, 10).

One coil is the layout of one: the same step, with no partner, no opposing coil and so no pretension.
Each coil is a row of state (wire and thermocouple temperature, both martensite populations, force and
resistance) advanced by the material helpers of :mod:`smasense.rig.sim.physics` (phase kinetics,
resistance); what couples the coils and the limbs is here:

1. **Moment balance with a signed angle.** A coil on side ``s`` (+1 bends the limb toward positive
   theta) changes length by ``s w theta``, so its elastic stretch is
   ``delta_0 + e_pre - s w theta - delta_L_coil m_S`` (``m_S``: detwinned martensite). The limb is at
   rest where ``sum_k s_k F_k(theta) = zeta sin^2(theta)/theta + load J(theta)/w`` (the paper's beam
   law is odd, so it holds for both signs). The left side falls monotonically with theta, so the root
   on the allowed interval (a plate on either side clamps it) is unique. A push on a straight limb of
   one coil bends it past 0 and stretches its coil, which resists (and its R sees the stress).
2. **Pretension.** A pair is installed taut: each coil is stretched past its detwinned strain until it
   carries ``pretension_N`` (by default the force at the critical stress of detwinning: a cold coil
   pulled further then detwins at once, docs/physics.md 10.2). A limb with coils on one side has none.
3. **Stress-induced detwinning** (Brinson 1993). Twinned martensite turns into detwinned martensite
   where the coil's stress exceeds ``sigma_s(T) = sigma_cr + C_M max(T - M_s, 0)``; the detwinned share
   of the martensite follows Brinson's cosine from the installed share at ``sigma_s`` to 1 at
   ``sigma_f(T)``. The conversion lengthens the coil's rest length, which lowers its stress, so the step
   solves for the conversion implicitly (the stress it ends at is the one the law asks for). Detwinned
   martensite is what the next heating recovers: a coil that was stretched pulls harder when heated
   next. Detwinned weight beyond the installed share goes back to the twinned population as it turns
   into austenite (martensite formed without load is twinned), so one heating resets it.
4. **Residual bend.** Nothing more is needed: after ``fwd`` heats and cools, ``rev`` has detwinned and
   pulls less than its pretension, so the limb rests bent toward ``fwd`` until ``rev`` is heated.
5. **Resistance of the pulled coil.** The wire of a coil twists rather than lengthens, so the geometric
   change of R is nil here; detwinned martensite's resistivity differs from twinned by
   ``rho_detwinned_rel`` (a parameter: no source gives a number for coiled Flexinol; see
   :class:`CouplingParams`). The stress coefficients act on the axial stress.
6. **Thermal cross-coupling** of the coils of one limb through the silicone: a conductance ``g`` from
   each coil to its partner, taken from the previous step (explicit; g is 1 % of the convective
   conductance, so the lag is immaterial).
7. **Limbs in series.** A limb with a parent is mounted at the parent's tip; its angle is relative to
   the parent's tip tangent. The parent carries the child's tip load as a force at its own tip and as a
   moment ``P L_child`` (the child's length as the lever arm: small-angle).

Units as in :mod:`smasense.rig.sim.physics`.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from smasense.beam import elastic_force_scalar, tip_jacobian_scalar
from smasense.jit import njit
from smasense.layout import Layout
from smasense.rig.sim import physics as ph
from smasense.rig.sim.params import SimParams

# --- per-coil constants E[k, ...]: how coil k sits on its limb (its material constants are K[k, ...]) ---
E_SIDE, E_LIMB, E_PRE_MM, E_SIGF, E_DETWIN, E_G, E_PARTNER, E_RHO_DETW, N_E = range(9)
# --- per-coil state CS[k, ...]: a coil's slots (physics.S_*), plus the detwinned population's weight ----
C_WS = ph.N_S            # weight of the detwinned population (xi_S0 at installation)
C_EQ_XI, C_EQ_MS = ph.N_S + 1, ph.N_S + 2    # xi and m_S its limb's last equilibrium was solved for
C_T_PREV = ph.N_S + 3    # the wire's temperature at the start of the step (its partner's heat flow reads it)
C_TJ = ph.N_S + 4        # the junction's temperature (a node of its own when K_CJ > 0; docs/physics.md 12)
N_CS = ph.N_S + 5
# --- per-limb constants LP[l, ...] and state LS[l, ...] ------------------------------------------------
# The coil's lever in a limb's balance, in units of its offset w (docs/physics.md 3). The limb's angle theta is
# the chord angle: the paper's tip displacement L sin^2(theta)/theta is the constant-curvature arc's of total
# bend phi = 2 theta, so a coil at offset w shortens by w phi = 2 w theta, and by virtual work its force acts
# on theta through 2 w: loads' moments divide by 2 w, and the plate's force is 2 w times the net over its lever.
LEVER = 2.0
LP_L, LP_W, LP_ZETA, LP_PARENT, LP_THC, LP_PLATE_SIDE, LP_PLATE_S, N_LP = range(8)
# L_LOAD: the tip force a limb passes to its parent; L_EQ_*: what its last equilibrium was solved for
# (plate side and angle, the children's load; L_EQ_SIDE NaN: solve again), so an unchanged limb is not re-solved
# L_LOAD_M: that load's moment about the limb's base (N mm; the load times L when it acts at the tip)
L_THETA, L_THETA_EQ, L_FPLATE, L_TIP, L_LOAD, L_EQ_SIDE, L_EQ_THC, L_EQ_CHILD, L_LOAD_M, N_LS = range(10)
# loads: pulses rows (limb, start_s, peak_N, duration_s, s_mm); pads rows (limb, side, start_s, y0_mm, depth_mm,
# duration_s, k_N_per_mm). A positive push opposes positive bending; a pad on side s pushes toward -s.


class CouplingParams(BaseModel):
    """How a rig's coils sit on its limbs and couple (docs/physics.md 10), beside the coil and limb
    parameters of :class:`~smasense.rig.sim.params.SimParams`. Units in the names."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    pretension_N: float | None = Field(None, ge=0, le=100.0, description=(
        "each coil's tension at installation on a limb with opposing coils; None: the force at the critical "
        "stress of detwinning (sigma_cr_MPa through the coil's stress per newton): a pair installed taut, "
        "each coil stretched until it starts to detwin (Dynalloy's ~70 MPa 'cooling deformation' stress)"))
    sigma_f_cr_MPa: float = Field(170.0, gt=0, le=2000.0, description=(
        "finish stress of detwinning: the detwinned share reaches 1 (Brinson 1993, sigma_f^cr = 170 MPa); "
        "its start is SimParams.sigma_cr_MPa"))
    detwinning: bool = Field(True, description="stress-induced detwinning of twinned martensite (off: the control)")
    rho_detwinned_rel: float = Field(0.0, ge=-0.05, le=0.05, description=(
        "relative resistivity of detwinned against twinned martensite. No source gives a number for coiled "
        "Flexinol: Furst, Crews and Seelecke (JIMSS 2013) show that an opposing wire distorts a wire's "
        "resistance-strain map, mostly through the wire's own strain, which a coil's twisting wire does not "
        "see. Kept at 0 with a range of +-5 %, so whether the opposite coil's R helps is the simulator's answer"))
    cross_conductance_W_K: float = Field(2.5e-4, ge=0, le=1.0, description=(
        "thermal conductance between the two coils of a limb through the silicone. The group's recordings "
        "(data/ezloophw) bound it: heating one coil to 104-111 C raised the opposite thermocouple by at most "
        "0.9 C, about 1 % of the rise; silicone (k about 0.2 W/(m K)) over the 7 mm between the coils along "
        "the 0.1 m limb gives the same order. 2.5e-4 W/K is 0.9 % of the wire's convective conductance"))
    limb_L_mm: tuple[Annotated[float, Field(ge=1.0, le=1000.0)], ...] | None = Field(None, max_length=16, description=(
        "each limb's length, base first; None: SimParams.L_mm for every limb"))
    junction_G_wire_scale: dict[str, Annotated[float, Field(gt=0.0, lt=100.0)]] | None = Field(None, max_length=64,
                                                                                             description=(
        "per coil, its wire-to-junction conductance relative to SimParams.junction_G_wire_W_K: thermocouples "
        "are placed by hand, each its own distance from its wire (docs/twin.md); a coil not named: 1"))


def build_constants(layout: Layout, p: SimParams, q: CouplingParams, *, parents: dict[str, str] | None = None):
    """``K`` (n_coils x N_K), ``E`` (n_coils x N_E) and ``LP`` (n_limbs x N_LP) for a layout.

    ``parents`` maps a limb to the limb it is mounted on (at that limb's tip); every limb of a chain
    lists its parent before it. The order in which the step solves the limbs (tip first) is returned too.
    """
    parents = parents or {}
    limb_index = {limb.name: j for j, limb in enumerate(layout.limbs)}
    n_c, n_l = len(layout.actuators), len(layout.limbs)
    if q.limb_L_mm is not None and len(q.limb_L_mm) != n_l:
        raise ValueError(f"limb_L_mm gives {len(q.limb_L_mm)} lengths for {n_l} limbs")
    K = np.zeros((n_c, ph.N_K))
    E = np.zeros((n_c, N_E))
    LP = np.zeros((n_l, N_LP))
    for j, limb in enumerate(layout.limbs):
        L = p.L_mm if q.limb_L_mm is None else q.limb_L_mm[j]
        pl = p.model_copy(update={"L_mm": L})
        LP[j, LP_L], LP[j, LP_W], LP[j, LP_ZETA] = L, pl.w_mm, pl.zeta_N
        parent = parents.get(limb.name)
        if parent is not None and limb_index.get(parent, j) >= j:
            raise ValueError(f"limb {limb.name}: its parent {parent!r} must be a limb listed before it")
        LP[j, LP_PARENT] = -1 if parent is None else limb_index[parent]
        LP[j, LP_THC] = ph.THETA_MAX_RAD
        LP[j, LP_PLATE_S] = L                 # a plate touches the tip unless placed along the limb
    k0 = ph.kernel_of(p)
    pre_N = q.pretension_N if q.pretension_N is not None else p.sigma_cr_MPa / ph.wire_stress_MPa(1.0, p)
    for k, a in enumerate(layout.actuators):
        j = limb_index[a.limb]
        K[k] = k0
        K[k, ph.K_L], K[k, ph.K_ZETA] = LP[j, LP_L], LP[j, LP_ZETA]
        partners = [i for i, b in enumerate(layout.actuators) if b.limb == a.limb and i != k]
        E[k, E_SIDE], E[k, E_LIMB] = a.side, j
        E[k, E_PRE_MM] = pre_N / k0[ph.K_KM] if -a.side in layout.sides(a.limb) else 0.0   # opposed: taut
        E[k, E_SIGF], E[k, E_DETWIN] = q.sigma_f_cr_MPa, 1.0 if q.detwinning else 0.0
        E[k, E_G] = q.cross_conductance_W_K if partners else 0.0
        E[k, E_PARTNER] = partners[0] if partners else -1
        E[k, E_RHO_DETW] = q.rho_detwinned_rel
        if q.junction_G_wire_scale is not None:
            K[k, ph.K_GWJ] *= q.junction_G_wire_scale.get(a.name, 1.0)
    for name, scale in (q.junction_G_wire_scale or {}).items():
        if name not in {a.name for a in layout.actuators}:
            raise ValueError(f"junction_G_wire_scale names {name!r}, not a coil of this layout")
        if not 0.0 < scale < 100.0:
            raise ValueError(f"junction_G_wire_scale of {name}: {scale} outside 0..100")
    # solve tip-most limbs first: a limb's load on its parent is known before the parent is solved
    depth = [0] * n_l
    for j in range(n_l):
        d, at = 0, j
        while LP[at, LP_PARENT] >= 0:
            at, d = int(LP[at, LP_PARENT]), d + 1
        depth[j] = d
    order = np.array(sorted(range(n_l), key=lambda j: -depth[j]), dtype=np.int64)
    return K, E, LP, order


# --- one coil ------------------------------------------------------------------------------------------

@njit
def coil_force(theta, CSk, Kk, Ek) -> float:
    """``k(xi) (delta_0 + e_pre - 2 s w theta - delta_L_coil m_S)+`` with ``m_S`` the detwinned martensite."""
    m_S = CSk[C_WS] * CSk[ph.S_POP_S + ph.P_XI]
    stretch = Kk[ph.K_DELTA0] + Ek[E_PRE_MM] - Ek[E_SIDE] * LEVER * Kk[ph.K_W] * theta - Kk[ph.K_DLC] * m_S
    xi = CSk[ph.S_XI]
    return (xi * Kk[ph.K_KM] + (1.0 - xi) * Kk[ph.K_KA]) * stretch if stretch > 0.0 else 0.0


@njit
def _idle(CSk) -> None:
    """Re-anchor both populations' branches through their current point at their next move."""
    for o in (ph.S_POP_S, ph.S_POP_T):
        CSk[o + ph.P_DIR] = ph.IDLE
        CSk[o + ph.P_MOVED] = 0.0


@njit
def _set_shares(CSk, w_S, m_S, m_T) -> None:
    CSk[C_WS] = w_S
    CSk[ph.S_POP_S + ph.P_XI] = min(1.0, m_S / w_S) if w_S > 1e-12 else 0.0
    CSk[ph.S_POP_T + ph.P_XI] = min(1.0, m_T / (1.0 - w_S)) if 1.0 - w_S > 1e-12 else 0.0
    _idle(CSk)


@njit
def _reset_extra(CSk, Kk) -> None:
    """Detwinned weight beyond the installed share goes back to the twinned population as it turns to
    austenite (what cools from austenite without load is twinned)."""
    w_S, xi0 = CSk[C_WS], Kk[ph.K_XIS0]
    if w_S <= xi0 + 1e-15:
        return
    xi_S = CSk[ph.S_POP_S + ph.P_XI]
    move = min(w_S - xi0, w_S * (1.0 - xi_S))
    if move <= 1e-15:
        return
    m_S, m_T = w_S * xi_S, (1.0 - w_S) * CSk[ph.S_POP_T + ph.P_XI]
    _set_shares(CSk, w_S - move, m_S, m_T)


@njit
def _detwinned_target(sigma, s_s, s_f, xi0) -> float:
    """Brinson's detwinned share of the martensite at stress ``sigma``: ``xi0`` at ``s_s``, 1 at ``s_f``."""
    if sigma <= s_s:
        return xi0
    if sigma >= s_f:
        return 1.0
    return 0.5 * (1.0 - xi0) * math.cos(math.pi / (s_s - s_f) * (sigma - s_f)) + 0.5 * (1.0 + xi0)


@njit
def detwin(theta, CSk, Kk, Ek) -> float:
    """Turn twinned into detwinned martensite where the stress asks for it; returns the amount (0..1).

    The conversion ``d`` lengthens the rest length by ``delta_L_coil d``, so the stress falls by
    ``c d`` (``c = k delta_L_coil sigma_per_N``); ``d`` solves ``target(sigma - c d) xi = m_S + d``
    (bisection: the left side falls and the right rises with ``d``).
    """
    if Ek[E_DETWIN] == 0.0:
        return 0.0
    w_S = CSk[C_WS]
    xi_S, xi_T, xi = CSk[ph.S_POP_S + ph.P_XI], CSk[ph.S_POP_T + ph.P_XI], CSk[ph.S_XI]
    m_S, m_T = w_S * xi_S, (1.0 - w_S) * xi_T
    if m_T <= 1e-12 or xi <= 1e-9:
        return 0.0
    shift = Kk[ph.K_CM] * max(CSk[ph.S_TW] - Kk[ph.K_MS], 0.0)
    s_s, s_f = Kk[ph.K_SIGMA_CR] + shift, Ek[E_SIGF] + shift
    sigma = coil_force(theta, CSk, Kk, Ek) * Kk[ph.K_SIGMA_PER_N]
    xi0 = Kk[ph.K_XIS0]
    if sigma <= s_s or _detwinned_target(sigma, s_s, s_f, xi0) * xi <= m_S:
        return 0.0
    c = (xi * Kk[ph.K_KM] + (1.0 - xi) * Kk[ph.K_KA]) * Kk[ph.K_DLC] * Kk[ph.K_SIGMA_PER_N]
    lo, hi = 0.0, min(m_T, (sigma - s_s) / c)
    if _detwinned_target(sigma - c * hi, s_s, s_f, xi0) * xi - m_S - hi >= 0.0:
        d = hi
    else:
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if _detwinned_target(sigma - c * mid, s_s, s_f, xi0) * xi - m_S - mid > 0.0:
                lo = mid
            else:
                hi = mid
        d = 0.5 * (lo + hi)
    if d <= 1e-15:
        return 0.0
    _set_shares(CSk, w_S + d, m_S + d, m_T - d)
    return d


# --- limbs ---------------------------------------------------------------------------------------------

@njit
def _limb_loads(l, theta, pulses, pads, t_s, L_mm, what) -> float:
    """Limb ``l``'s pushes and pads at angle ``theta`` (positive opposes positive bending), each at its arc
    length s from the base (docs/physics.md 11): ``what`` 0 their force (N), 1 their moment in the balance
    (force times ``ph.load_arm_mm``), 2 their moment about the base at rest (force times s, N mm)."""
    total = 0.0
    for j in range(pulses.shape[0]):
        if int(pulses[j, 0]) != l:
            continue
        x = (t_s - pulses[j, 1]) / pulses[j, 3]
        if 0.0 <= x <= 1.0:
            f = pulses[j, 2] * ph._raised_cosine(x)
            s = pulses[j, 4]
            total += f if what == 0 else f * ph.load_arm_mm(abs(theta), s, L_mm) if what == 1 else f * min(s, L_mm)
    for j in range(pads.shape[0]):
        if int(pads[j, 0]) != l:
            continue
        x = (t_s - pads[j, 2]) / pads[j, 5]
        if not 0.0 <= x <= 1.0:
            continue
        side, s = pads[j, 1], pads[j, 7]
        y = math.copysign(ph.point_displacement_scalar(abs(theta), s, L_mm), theta)
        overlap = side * y - (pads[j, 3] - pads[j, 4] * ph._raised_cosine(x))
        if overlap > 0.0:
            f = side * pads[j, 6] * overlap
            total += f if what == 0 else f * ph.load_arm_mm(abs(theta), s, L_mm) if what == 1 else f * min(s, L_mm)
    return total


@njit
def limb_net_N(theta, l, CS, K, E, LP, LS, pulses, pads, t_s) -> float:
    """Coils' net force on limb ``l`` minus what holds it at ``theta`` (elastic, own and child loads; a load's
    moment counts through the coil's lever ``LEVER w``)."""
    f = -elastic_force_scalar(theta, LP[l, LP_ZETA])
    for k in range(CS.shape[0]):
        if int(E[k, E_LIMB]) == l:
            f += E[k, E_SIDE] * coil_force(theta, CS[k], K[k], E[k])
    own = _limb_loads(l, theta, pulses, pads, t_s, LP[l, LP_L], 1) if pulses.shape[0] or pads.shape[0] else 0.0
    load, moment = 0.0, 0.0
    for c in range(LP.shape[0]):
        if int(LP[c, LP_PARENT]) == l:
            load += LS[c, L_LOAD]
            moment += LS[c, L_LOAD_M]
    if load != 0.0:
        own += load * tip_jacobian_scalar(theta, LP[l, LP_L])
    if own != 0.0 or moment != 0.0:
        f -= (own + moment) / (LEVER * LP[l, LP_W])
    return f


@njit
def limb_equilibrium(l, lo, hi, CS, K, E, LP, LS, pulses, pads, t_s) -> float:
    """The angle in [lo, hi] where limb ``l`` balances (the net force falls with theta: one root)."""
    f_lo = limb_net_N(lo, l, CS, K, E, LP, LS, pulses, pads, t_s)
    if f_lo <= 0.0:
        return lo
    f_hi = limb_net_N(hi, l, CS, K, E, LP, LS, pulses, pads, t_s)
    if f_hi >= 0.0:
        return hi
    side, x = 0, 0.5 * (lo + hi)
    for _ in range(60):
        x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        fx = limb_net_N(x, l, CS, K, E, LP, LS, pulses, pads, t_s)
        if fx > 0.0:
            lo, f_lo = x, fx
            if side == 1:
                f_hi *= 0.5
            side = 1
        else:
            hi, f_hi = x, fx
            if side == -1:
                f_lo *= 0.5
            side = -1
        if hi - lo < 1e-10 or fx == 0.0:
            break
    return x


@njit
def _child_load(l, LP, LS) -> float:
    total = 0.0
    for c in range(LP.shape[0]):
        if int(LP[c, LP_PARENT]) == l:
            total += LS[c, L_LOAD]
    return total


@njit
def _unchanged(l, CS, E, LP, LS, pulses, pads) -> bool:
    """Nothing limb ``l``'s equilibrium depends on has changed since it was last solved (no loads)."""
    if pulses.shape[0] or pads.shape[0] or math.isnan(LS[l, L_EQ_SIDE]):
        return False
    if LS[l, L_EQ_SIDE] != LP[l, LP_PLATE_SIDE] or LS[l, L_EQ_THC] != LP[l, LP_THC] \
            or LS[l, L_EQ_CHILD] != _child_load(l, LP, LS):
        return False
    for k in range(CS.shape[0]):
        if int(E[k, E_LIMB]) == l and (CS[k, C_EQ_XI] != CS[k, ph.S_XI]
                                       or CS[k, C_EQ_MS] != CS[k, C_WS] * CS[k, ph.S_POP_S + ph.P_XI]):
            return False
    return True


@njit
def _remember(l, CS, E, LP, LS, pulses, pads) -> None:
    if pulses.shape[0] or pads.shape[0]:
        LS[l, L_EQ_SIDE] = np.nan
        return
    LS[l, L_EQ_SIDE], LS[l, L_EQ_THC], LS[l, L_EQ_CHILD] = LP[l, LP_PLATE_SIDE], LP[l, LP_THC], _child_load(l, LP, LS)
    for k in range(CS.shape[0]):
        if int(E[k, E_LIMB]) == l:
            CS[k, C_EQ_XI], CS[k, C_EQ_MS] = CS[k, ph.S_XI], CS[k, C_WS] * CS[k, ph.S_POP_S + ph.P_XI]


# --- the step --------------------------------------------------------------------------------------------

@njit
def step(CS, K, E, LS, LP, order, V, dt, T_amb, t_s, pulses, pads) -> None:
    """Advance every coil and limb by ``dt`` (``V[k]``: coil k's supply voltage), in place."""
    n_c = CS.shape[0]
    for k in range(n_c):
        CS[k, C_T_PREV] = CS[k, ph.S_TW]
    # 1. heat and phase, coil by coil
    for k in range(n_c):
        Kk, CSk, Ek = K[k], CS[k], E[k]
        R_w = CSk[ph.S_RWIRE]
        i = V[k] / (R_w + Kk[ph.K_RLEAD]) if V[k] > 0.0 else 0.0
        hA, g, G_j = Kk[ph.K_HA], Ek[E_G], Kk[ph.K_GWJ]
        j = int(Ek[E_PARTNER])
        T_other = CS[j, C_T_PREV] if j >= 0 else T_amb
        T_inf = (hA * T_amb + i * i * R_w + g * T_other + G_j * CSk[C_TJ]) / (hA + g + G_j)
        T_w = T_inf + (CSk[ph.S_TW] - T_inf) * math.exp(-dt * (hA + g + G_j) / (hA * Kk[ph.K_TAU_TH]))
        sigma = CSk[ph.S_FCOIL] * Kk[ph.K_SIGMA_PER_N]
        xi_S = ph._advance_population(CSk, ph.S_POP_S, T_w, sigma / Kk[ph.K_CA],
                                      max(sigma - Kk[ph.K_SIGMA_CR], 0.0) / Kk[ph.K_CM], Kk)
        xi_T = ph._advance_population(CSk, ph.S_POP_T, T_w, 0.0, 0.0, Kk)
        w_S = CSk[C_WS]
        xi = w_S * xi_S + (1.0 - w_S) * xi_T
        T_w += Kk[ph.K_LATENT] * (xi - CSk[ph.S_XI])
        CSk[ph.S_TW], CSk[ph.S_XI] = T_w, xi
        _reset_extra(CSk, Kk)
    # 2. limbs, tip-most first
    for m in range(order.shape[0]):
        l = order[m]
        lo, hi = -ph.THETA_MAX_RAD, ph.THETA_MAX_RAD
        plate = LP[l, LP_PLATE_SIDE]
        if plate > 0.0:
            hi = LP[l, LP_THC]
        elif plate < 0.0:
            lo = -LP[l, LP_THC]
        if _unchanged(l, CS, E, LP, LS, pulses, pads):
            theta_eq = LS[l, L_THETA_EQ]
        else:
            theta_eq = limb_equilibrium(l, lo, hi, CS, K, E, LP, LS, pulses, pads, t_s)
            _remember(l, CS, E, LP, LS, pulses, pads)
        theta = theta_eq + (LS[l, L_THETA] - theta_eq) * math.exp(-dt / K[0, ph.K_THETA_TAU])
        if abs(theta - theta_eq) < 2e-4:
            theta = theta_eq
        theta = min(max(theta, lo), hi)
        F_plate = 0.0
        if plate != 0.0 and (theta >= hi if plate > 0.0 else theta <= lo):
            at = hi if plate > 0.0 else lo
            net = limb_net_N(at, l, CS, K, E, LP, LS, pulses, pads, t_s)
            arm = ph.load_arm_mm(abs(at), LP[l, LP_PLATE_S], LP[l, LP_L])
            F_plate = max(0.0, plate * net * LEVER * LP[l, LP_W] / arm)
        tip = _limb_loads(l, theta_eq, pulses, pads, t_s, LP[l, LP_L], 0)
        LS[l, L_THETA], LS[l, L_THETA_EQ], LS[l, L_FPLATE], LS[l, L_TIP] = theta, theta_eq, F_plate, abs(tip)
        LS[l, L_LOAD] = tip + plate * F_plate
        LS[l, L_LOAD_M] = (_limb_loads(l, theta_eq, pulses, pads, t_s, LP[l, LP_L], 2)
                           + plate * F_plate * min(LP[l, LP_PLATE_S], LP[l, LP_L]))
    # 3. coil forces at the new angles, detwinning, resistance and thermocouple
    for k in range(n_c):
        Kk, CSk, Ek = K[k], CS[k], E[k]
        theta = LS[int(Ek[E_LIMB]), L_THETA]
        detwin(theta, CSk, Kk, Ek)
        F = coil_force(theta, CSk, Kk, Ek)
        T_w, xi = CSk[ph.S_TW], CSk[ph.S_XI]
        R_w = ph.wire_resistance_jit(T_w, xi, F * Kk[ph.K_AXIAL_PER_N], Kk)
        extra = max(CSk[C_WS] * CSk[ph.S_POP_S + ph.P_XI] - Kk[ph.K_XIS0] * xi, 0.0)
        R_w += Kk[ph.K_RM] * Ek[E_RHO_DETW] * extra
        if Kk[ph.K_CJ] > 0.0:            # the junction a node: heated by the wire, cooled by the room
            G = Kk[ph.K_GWJ] + Kk[ph.K_GJA]
            T_j_inf = (Kk[ph.K_GWJ] * T_w + Kk[ph.K_GJA] * T_amb) / G
            target = CSk[C_TJ] = T_j_inf + (CSk[C_TJ] - T_j_inf) * math.exp(-dt * G / Kk[ph.K_CJ])
        else:
            target = T_amb + Kk[ph.K_TC_BETA] * (T_w - T_amb)
        CSk[ph.S_TTC] = target + (CSk[ph.S_TTC] - target) * math.exp(-dt / Kk[ph.K_TC_TAU])
        CSk[ph.S_FCOIL], CSk[ph.S_RWIRE] = F, R_w


# --- Python-facing: initial state and a named view ---------------------------------------------------------

def initial_state(T_amb_C: float, K: np.ndarray, E: np.ndarray, LP: np.ndarray, order: np.ndarray,
                  p: SimParams) -> tuple[np.ndarray, np.ndarray]:
    """Every coil equilibrated at ``T_amb_C`` (martensite below A_s) and every limb at rest."""
    n_c, n_l = K.shape[0], LP.shape[0]
    CS = np.zeros((n_c, N_CS))
    LS = np.zeros((n_l, N_LS))
    LS[:, L_EQ_SIDE] = np.nan
    phase = ph.initial_phase(T_amb_C, p)
    for k in range(n_c):
        ph._set_population(CS[k], ph.S_POP_S, phase)
        ph._set_population(CS[k], ph.S_POP_T, phase)
        CS[k, ph.S_TW] = CS[k, ph.S_TTC] = CS[k, C_TJ] = T_amb_C
        CS[k, ph.S_XI], CS[k, C_WS] = phase.xi, K[k, ph.K_XIS0]
    none3, none7 = np.zeros((0, 4)), np.zeros((0, 7))
    for l in order:
        LS[l, L_THETA] = LS[l, L_THETA_EQ] = limb_equilibrium(
            int(l), -ph.THETA_MAX_RAD, ph.THETA_MAX_RAD, CS, K, E, LP, LS, none3, none7, 0.0)
    for k in range(n_c):
        theta = LS[int(E[k, E_LIMB]), L_THETA]
        f = coil_force(theta, CS[k], K[k], E[k])
        CS[k, ph.S_FCOIL] = f
        CS[k, ph.S_RWIRE] = ph.wire_resistance_jit(T_amb_C, phase.xi, f * K[k, ph.K_AXIAL_PER_N], K[k])
    return CS, LS


NO_PULSES, NO_PADS = np.zeros((0, 5)), np.zeros((0, 8))
