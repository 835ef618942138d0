"""The coil's materials and the limb's geometry as pure functions (docs/physics.md sections 1-5 and 9).

Units: temperatures in degC, stresses in MPa, lengths in mm, forces in N, angles in rad,
resistances in ohm, time in s.

The coil's martensite is two populations (docs/physics.md 9.2, Brinson 1993's ``xi = xi_S + xi_T``):
a *detwinned* share ``xi_S0 = delta_0/delta_L_coil`` that carries the recoverable strain and is
shifted by stress, and a *twinned* rest that carries none and is not. The coil force comes from
the detwinned part; the total martensite fraction sets resistance, stiffness and latent heat.
``detwinned_fraction = 1`` in :class:`SimParams` gives the single-population coil of sections 1-8.

The step that advances a rig of any layout (:mod:`smasense.rig.sim.kernel`) runs every 10 ms of simulated
time, so these are compiled (``smasense.jit``): a coil's state is a row of floats (indices below) and its
constants another (:func:`kernel_constants`). The Python-facing helpers (:func:`phase_update`, ...) wrap
the same compiled functions, so there is one physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from smasense.beam import tip_displacement_scalar, tip_jacobian_scalar
from smasense.jit import njit
from smasense.rig.sim.params import SimParams

SQRT3 = math.sqrt(3.0)
HEATING, COOLING, IDLE = 1, -1, 0
THETA_MAX_RAD = 1.1  # F_el and delta_L rise monotonically up to about 1.166 rad

# --- constants of a parameter set (K[...]) --------------------------------------------------------
(K_L, K_W, K_ZETA, K_DELTA0, K_DLC, K_XIS0, K_KA, K_KM, K_SIGMA_PER_N, K_CA, K_CM, K_AS, K_AF, K_MS,
 K_MF, K_HA, K_TAU_TH, K_LATENT, K_TC_BETA, K_TC_TAU, K_THETA_TAU, K_RLEAD, K_RM, K_RA, K_ALPHA_M,
 K_ALPHA_A, K_KAPPA_M, K_KAPPA_A, K_SIGMA_CR, K_AXIAL_PER_N, K_CJ, K_GWJ, K_GJA, N_K) = range(34)

# --- a coil's state (S[...], a row of the kernel's coil state) ----------------------------------------
# a phase population occupies 7 slots: xi, xi_M_hat, xi_A_hat, ta_prev, tm_prev, direction, moved
P_XI, P_XIM, P_XIA, P_TA, P_TM, P_DIR, P_MOVED = range(7)
S_TW, S_TTC, S_FCOIL, S_RWIRE, S_XI = range(5)   # wire and junction degC, coil force N, wire ohm, martensite
S_POP_S = 5           # detwinned population
S_POP_T = 12          # twinned population
N_S = 19


def detwinned_fraction(p: SimParams) -> float:
    """``xi_S0 = delta_0 / delta_L_coil`` (docs/physics.md 9.2) unless the parameters set it."""
    if p.detwinned_fraction is not None:
        return p.detwinned_fraction
    return min(1.0, p.delta0_mm / coil_transformation_length_mm(p))


def coil_transformation_length_mm(p: SimParams) -> float:
    """``delta_L_coil = pi n D^2 gamma_L / d`` with ``gamma_L = sqrt(3) eps_L``."""
    return math.pi * p.n_turns * p.D_mm**2 * SQRT3 * p.eps_L / p.d_mm


def coil_stiffness_N_mm(xi: float, p: SimParams) -> float:
    G_A = p.E_A_MPa / (2.0 * (1.0 + p.nu))
    G_M = p.E_M_MPa / (2.0 * (1.0 + p.nu))
    G = xi * G_M + (1.0 - xi) * G_A
    return G * p.d_mm**4 / (8.0 * p.n_turns * p.D_mm**3)


def wire_stress_MPa(force_N: float, p: SimParams) -> float:
    """Equivalent (von Mises) stress ``sigma = sqrt(3) tau``, ``tau = 8 F D / (pi d^3)``."""
    return SQRT3 * 8.0 * force_N * p.D_mm / (math.pi * p.d_mm**3)


def axial_stress_MPa(force_N: float, p: SimParams) -> float:
    """The normal stress along the wire of a helical coil pulled by ``force_N``: ``F sin(alpha) / A``.

    A coil's wire carries the load as torsion (``tau``, :func:`wire_stress_MPa`), plus a direct axial
    force ``F sin(alpha)`` and a bending moment that is antisymmetric over the section. The helix angle
    is taken at the installed extension of a close-wound coil: pitch ``d + delta0/n`` over ``pi D``
    (about 5 degrees here, so 0.46 MPa per newton against 101 MPa/N of equivalent stress). This is the
    stress the tensile coefficients of resistivity (``kappa``) apply to: for an isotropic conductor a
    shear stress does not change the axial resistivity to first order, and torsion changes neither
    the wire's length nor its section (docs/physics.md 5).
    """
    alpha = math.atan((p.d_mm + p.delta0_mm / p.n_turns) / (math.pi * p.D_mm))
    return force_N * math.sin(alpha) / (math.pi * p.d_mm**2 / 4.0)


@lru_cache(maxsize=64)
def kernel_of(p: SimParams) -> np.ndarray:
    """The constants of ``p`` for the compiled step, computed once per parameter set (read-only)."""
    return kernel_constants(p)


def kernel_constants(p: SimParams) -> np.ndarray:
    """The constants the compiled step reads (a new array; :func:`kernel_of` caches them)."""
    K = np.zeros(N_K)
    area_cm2 = p.wire_area_m2 * 1e4
    length_cm = p.L_wire_m * 1e2
    K[K_L], K[K_W], K[K_ZETA], K[K_DELTA0] = p.L_mm, p.w_mm, p.zeta_N, p.delta0_mm
    K[K_DLC], K[K_XIS0] = coil_transformation_length_mm(p), detwinned_fraction(p)
    K[K_KA], K[K_KM] = coil_stiffness_N_mm(0.0, p), coil_stiffness_N_mm(1.0, p)
    K[K_SIGMA_PER_N] = wire_stress_MPa(1.0, p)
    K[K_CA], K[K_CM] = p.C_A_MPa_per_C, p.C_M_MPa_per_C
    K[K_SIGMA_CR] = p.sigma_cr_MPa
    K[K_AXIAL_PER_N] = axial_stress_MPa(1.0, p)
    K[K_AS], K[K_AF], K[K_MS], K[K_MF] = p.A_s_C, p.A_f_C, p.M_s_C, p.M_f_C
    K[K_HA], K[K_TAU_TH] = p.h_W_m2K * p.wire_surface_m2, p.thermal_tau_s
    K[K_LATENT] = p.H_J_kg / p.c_J_kgK
    K[K_TC_BETA], K[K_TC_TAU], K[K_THETA_TAU] = p.tc_beta, p.tc_tau_s, p.theta_tau_s
    K[K_RLEAD] = p.R_lead_ohm
    K[K_RM] = p.rho_M_uohm_cm * 1e-6 * length_cm / area_cm2
    K[K_RA] = p.rho_A_uohm_cm * 1e-6 * length_cm / area_cm2
    K[K_ALPHA_M], K[K_ALPHA_A] = p.alpha_M_per_K, p.alpha_A_per_K
    K[K_KAPPA_M], K[K_KAPPA_A] = p.kappa_M_per_MPa, p.kappa_A_per_MPa
    # the thermocouple's junction as a node of its own (docs/physics.md 12; capacity 0: no node)
    K[K_CJ], K[K_GWJ], K[K_GJA] = p.junction_C_J_K, p.junction_G_wire_W_K, p.junction_G_amb_W_K
    K.setflags(write=False)
    return K


# --- 1. phase kinetics (Liang-Rogers cosine, stress-shifted, Gilardi 2010 minor loops) --------------

@njit
def heating_branch_jit(ta_C: float, xi_M_hat: float, A_s: float, A_f: float) -> float:
    """Martensite fraction on the M->A branch at shifted temperature ``ta = T - sigma/C_A``."""
    if ta_C <= A_s:
        return xi_M_hat
    if ta_C >= A_f:
        return 0.0
    return 0.5 * xi_M_hat * (math.cos(math.pi / (A_f - A_s) * (ta_C - A_s)) + 1.0)


@njit
def cooling_branch_jit(tm_C: float, xi_A_hat: float, M_s: float, M_f: float) -> float:
    """Martensite fraction on the A->M branch at ``tm = T - sigma/C_M``."""
    if tm_C >= M_s:
        return xi_A_hat
    if tm_C <= M_f:
        return 1.0
    return 0.5 * (1.0 - xi_A_hat) * math.cos(math.pi / (M_s - M_f) * (tm_C - M_f)) + 0.5 * (1.0 + xi_A_hat)


@njit
def _clip01(x: float) -> float:
    return 0.0 if x < 0.0 else 1.0 if x > 1.0 else x


@njit
def population_step(xi, xi_M_hat, xi_A_hat, ta_prev, tm_prev, direction, moved, T_C, shift_A_C, shift_M_C,
                    A_s, A_f, M_s, M_f):
    """Advance one martensite population to wire temperature ``T_C``; shifts are ``sigma/C``.

    On a reversal the new branch is re-anchored through the current point, so partial cycles
    trace minor loops inside the major loop and ``xi`` never jumps. A reversal that follows no
    transformation (a dip of the shifted temperature while the coil's force rises, say) keeps the
    old branch: re-anchoring there would drift the branch with every small wobble.
    Returns the seven fields of the population in the order of the ``P_*`` indices.
    """
    ta = T_C - shift_A_C
    tm = T_C - shift_M_C
    if ta > ta_prev and ta_prev > -1e8:
        if direction != HEATING and moved == 0.0 and direction != IDLE:
            direction, moved = HEATING, 0.0
        elif direction != HEATING:
            if A_s < ta < A_f:
                k_A = math.cos(math.pi / (A_f - A_s) * (ta - A_s))
                xi_M_hat = _clip01(2.0 * xi / (1.0 + k_A)) if 1.0 + k_A > 1e-9 else xi
            else:
                xi_M_hat = xi
            direction, moved = HEATING, 0.0
        new = min(xi, heating_branch_jit(ta, xi_M_hat, A_s, A_f))
        if new != xi:
            moved = 1.0
        xi = new
    elif tm < tm_prev:
        if direction != COOLING and moved == 0.0 and direction != IDLE:
            direction, moved = COOLING, 0.0
        elif direction != COOLING:
            if M_f < tm < M_s:
                k_M = math.cos(math.pi / (M_s - M_f) * (tm - M_f))
                xi_A_hat = _clip01((2.0 * xi - 1.0 - k_M) / (1.0 - k_M)) if 1.0 - k_M > 1e-9 else xi
            else:
                xi_A_hat = xi
            direction, moved = COOLING, 0.0
        new = max(xi, cooling_branch_jit(tm, xi_A_hat, M_s, M_f))
        if new != xi:
            moved = 1.0
        xi = new
    return _clip01(xi), xi_M_hat, xi_A_hat, ta, tm, direction, moved


@njit
def _advance_population(S, o, T_C, shift_A_C, shift_M_C, K):
    (S[o + P_XI], S[o + P_XIM], S[o + P_XIA], S[o + P_TA], S[o + P_TM], S[o + P_DIR],
     S[o + P_MOVED]) = population_step(S[o + P_XI], S[o + P_XIM], S[o + P_XIA], S[o + P_TA], S[o + P_TM],
                                       S[o + P_DIR], S[o + P_MOVED], T_C, shift_A_C, shift_M_C,
                                       K[K_AS], K[K_AF], K[K_MS], K[K_MF])
    return S[o + P_XI]


# --- 3. where a load or plate touches the limb (docs/physics.md 9.1 and 11) -------------------------

@njit
def _raised_cosine(x: float) -> float:
    """0 -> 1 -> 0 over x in [0, 1]."""
    return 0.5 * (1.0 - math.cos(2.0 * math.pi * x))


@njit
def point_displacement_scalar(theta_rad: float, s_mm: float, L_mm: float) -> float:
    """Lateral displacement of the point at arc length ``s_mm``: the paper's ``delta = s sin^2(phi)/phi``
    on the arc up to it, bent by ``phi = theta s / L`` (the tip's ``delta_L`` at ``s_mm >= L``)."""
    if s_mm >= L_mm:
        return tip_displacement_scalar(theta_rad, L_mm)
    return tip_displacement_scalar(theta_rad * s_mm / L_mm, s_mm)


@njit
def load_arm_mm(theta_rad: float, s_mm: float, L_mm: float) -> float:
    """The lever of a load at arc length ``s_mm`` in the limb's moment balance (mm/rad): the tip's
    ``d delta_L / d theta`` scaled by the ratio of the two points' moment arms about the base,
    ``sin(theta s/L) / sin(theta)`` (-> s/L at small angles). At small angles a load F at s therefore
    has the moment ``F s`` about the base; at the tip it is exactly the tip load's lever."""
    J = tip_jacobian_scalar(theta_rad, L_mm)
    if s_mm >= L_mm:
        return J
    sn = math.sin(theta_rad)
    if abs(sn) < 1e-9:
        return J * s_mm / L_mm
    return J * math.sin(theta_rad * s_mm / L_mm) / sn


@njit
def _contact_angle(plate_mm: float, L_mm: float, s_mm: float = 1e9) -> float:
    if plate_mm >= point_displacement_scalar(THETA_MAX_RAD, s_mm, L_mm):
        return THETA_MAX_RAD
    lo, hi = 0.0, THETA_MAX_RAD
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if point_displacement_scalar(mid, s_mm, L_mm) < plate_mm:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def contact_angle_rad(plate_mm: float, p: SimParams, s_mm: float | None = None) -> float:
    """Angle at which the tip's ``delta_L`` (or the point's at arc length ``s_mm``) reaches a plate
    ``plate_mm`` away (docs/physics.md 9.1 and 11)."""
    return float(_contact_angle(float(plate_mm), p.L_mm, 1e9 if s_mm is None else float(s_mm)))


# --- 5. resistance ----------------------------------------------------------------------------------

@njit
def wire_resistance_jit(T_C: float, xi: float, sigma_MPa: float, K) -> float:
    """``R_wire = (L/A)[xi rho_M + (1 - xi) rho_A]`` with temperature and stress coefficients (no leads);
    ``sigma_MPa`` is the axial normal stress (:func:`axial_stress_MPa`), not the coil's shear."""
    dT = T_C - 25.0
    r_M = K[K_RM] * (1.0 + K[K_ALPHA_M] * dT + K[K_KAPPA_M] * sigma_MPa)
    r_A = K[K_RA] * (1.0 + K[K_ALPHA_A] * dT + K[K_KAPPA_A] * sigma_MPa)
    return xi * r_M + (1.0 - xi) * r_A


def wire_resistance_ohm(T_C: float, xi: float, sigma_MPa: float, p: SimParams) -> float:
    """The wire's own resistance; the supply sees it in series with ``R_lead_ohm``."""
    return float(wire_resistance_jit(T_C, xi, sigma_MPa, kernel_of(p)))


# --- Python-facing views (tests, docs) ---------------------------------------------------------------

@dataclass(slots=True)
class PhaseState:
    """One martensite population, for tests and plots (the step keeps it inside the state vector)."""

    xi: float = 1.0          # martensite fraction
    xi_M_hat: float = 1.0    # amplitude of the heating branch
    xi_A_hat: float = 0.0    # amplitude of the cooling branch
    ta_prev: float = -1e9    # T - sigma/C_A at the previous update
    tm_prev: float = -1e9    # T - sigma/C_M at the previous update
    direction: int = IDLE
    moved: bool = False      # xi changed since the last reversal


def heating_branch(ta_C: float, xi_M_hat: float, p: SimParams) -> float:
    return heating_branch_jit(ta_C, xi_M_hat, p.A_s_C, p.A_f_C)


def cooling_branch(tm_C: float, xi_A_hat: float, p: SimParams) -> float:
    return cooling_branch_jit(tm_C, xi_A_hat, p.M_s_C, p.M_f_C)


def phase_update(s: PhaseState, T_C: float, sigma_MPa: float, p: SimParams) -> PhaseState:
    """Advance one population for a new wire temperature and stress (see :func:`population_step`)."""
    out = population_step(s.xi, s.xi_M_hat, s.xi_A_hat, s.ta_prev, s.tm_prev, float(s.direction),
                          1.0 if s.moved else 0.0, T_C, sigma_MPa / p.C_A_MPa_per_C, sigma_MPa / p.C_M_MPa_per_C,
                          p.A_s_C, p.A_f_C, p.M_s_C, p.M_f_C)
    return PhaseState(out[0], out[1], out[2], out[3], out[4], int(out[5]), bool(out[6]))


def initial_phase(T_C: float, p: SimParams) -> PhaseState:
    """Fully martensitic below A_s; fully austenitic above A_f (wire equilibrated at T)."""
    xi = 1.0 if T_C < p.A_s_C else 0.0
    return PhaseState(xi=xi, xi_M_hat=xi, xi_A_hat=xi, ta_prev=T_C, tm_prev=T_C)


def _set_population(S: np.ndarray, o: int, ph: PhaseState) -> None:
    S[o:o + 7] = (ph.xi, ph.xi_M_hat, ph.xi_A_hat, ph.ta_prev, ph.tm_prev, ph.direction, float(ph.moved))
