"""Physics of the simulated SMA limb as pure functions (SIMULATOR.md sections 1-5).

Units: temperatures in degC, stresses in MPa, lengths in mm, forces in N, angles in rad,
resistances in ohm, time in s. Scalar ``math`` on purpose: this runs every 10 ms of sim time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Callable

from ...estimation.beam import tip_jacobian_mm, tip_offset_mm
from .params import SimParams

SQRT3 = math.sqrt(3.0)
HEATING, COOLING, IDLE = 1, -1, 0


# --- 1. phase kinetics (Liang-Rogers cosine, stress-shifted, Gilardi 2010 minor loops) --------

@dataclass(slots=True)
class PhaseState:
    xi: float = 1.0          # martensite fraction
    xi_M_hat: float = 1.0    # amplitude of the heating branch
    xi_A_hat: float = 0.0    # amplitude of the cooling branch
    ta_prev: float = -1e9    # T - sigma/C_A at the previous update
    tm_prev: float = -1e9    # T - sigma/C_M at the previous update
    direction: int = IDLE
    moved: bool = False      # xi changed since the last reversal


def heating_branch(ta_C: float, xi_M_hat: float, p: SimParams) -> float:
    """Martensite fraction on the M->A branch at stress-shifted temperature ``ta = T - sigma/C_A``."""
    if ta_C <= p.A_s_C:
        return xi_M_hat
    if ta_C >= p.A_f_C:
        return 0.0
    a_A = math.pi / (p.A_f_C - p.A_s_C)
    return 0.5 * xi_M_hat * (math.cos(a_A * (ta_C - p.A_s_C)) + 1.0)


def cooling_branch(tm_C: float, xi_A_hat: float, p: SimParams) -> float:
    """Martensite fraction on the A->M branch at ``tm = T - sigma/C_M``."""
    if tm_C >= p.M_s_C:
        return xi_A_hat
    if tm_C <= p.M_f_C:
        return 1.0
    a_M = math.pi / (p.M_s_C - p.M_f_C)
    return 0.5 * (1.0 - xi_A_hat) * math.cos(a_M * (tm_C - p.M_f_C)) + 0.5 * (1.0 + xi_A_hat)


def _clip01(x: float) -> float:
    return 0.0 if x < 0.0 else 1.0 if x > 1.0 else x


def phase_update(s: PhaseState, T_C: float, sigma_MPa: float, p: SimParams) -> PhaseState:
    """Advance the martensite fraction for a new wire temperature and stress.

    On a reversal the new branch is re-anchored through the current point, so partial cycles
    trace minor loops inside the major loop and ``xi`` never jumps. A reversal that follows no
    transformation (a dip of the stress-shifted temperature while the coil's force rises, say)
    keeps the old branch: re-anchoring there would drift the branch with every small wobble.
    """
    ta = T_C - sigma_MPa / p.C_A_MPa_per_C
    tm = T_C - sigma_MPa / p.C_M_MPa_per_C
    xi, xi_M_hat, xi_A_hat, direction, moved = s.xi, s.xi_M_hat, s.xi_A_hat, s.direction, s.moved
    if ta > s.ta_prev and s.ta_prev > -1e8:
        if direction != HEATING and not moved and direction != IDLE:
            direction, moved = HEATING, False
        elif direction != HEATING:
            if p.A_s_C < ta < p.A_f_C:
                k_A = math.cos(math.pi / (p.A_f_C - p.A_s_C) * (ta - p.A_s_C))
                xi_M_hat = _clip01(2.0 * xi / (1.0 + k_A)) if 1.0 + k_A > 1e-9 else xi
            else:
                xi_M_hat = xi
            direction, moved = HEATING, False
        new = min(xi, heating_branch(ta, xi_M_hat, p))
        moved = moved or new != xi
        xi = new
    elif tm < s.tm_prev:
        if direction != COOLING and not moved and direction != IDLE:
            direction, moved = COOLING, False
        elif direction != COOLING:
            if p.M_f_C < tm < p.M_s_C:
                k_M = math.cos(math.pi / (p.M_s_C - p.M_f_C) * (tm - p.M_f_C))
                xi_A_hat = _clip01((2.0 * xi - 1.0 - k_M) / (1.0 - k_M)) if 1.0 - k_M > 1e-9 else xi
            else:
                xi_A_hat = xi
            direction, moved = COOLING, False
        new = max(xi, cooling_branch(tm, xi_A_hat, p))
        moved = moved or new != xi
        xi = new
    return PhaseState(_clip01(xi), xi_M_hat, xi_A_hat, ta, tm, direction, moved)


def initial_phase(T_C: float, p: SimParams) -> PhaseState:
    """Fully martensitic below A_s; fully austenitic above A_f (wire equilibrated at T)."""
    xi = 1.0 if T_C < p.A_s_C else 0.0
    return PhaseState(xi=xi, xi_M_hat=xi, xi_A_hat=xi, ta_prev=T_C, tm_prev=T_C)


# --- 2. coil spring -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Derived:
    """Constants of a parameter set, computed once (the hot path runs every 10 ms of sim time)."""

    k_A: float          # coil stiffness, austenite, N/mm
    k_M: float          # coil stiffness, martensite, N/mm
    delta_L: float      # transformation extension, mm
    zeta: float         # beam constant, N
    sigma_per_N: float  # equivalent wire stress per newton of coil force, MPa/N
    tau_thermal: float  # wire thermal time constant, s
    hA: float           # convective conductance, W/K


def derived(p: SimParams) -> Derived:
    return p.derived


def _derive(p: SimParams) -> Derived:
    return Derived(coil_stiffness_N_mm(0.0, p), coil_stiffness_N_mm(1.0, p), coil_transformation_length_mm(p),
                   p.zeta_N, wire_stress_MPa(1.0, p), p.thermal_tau_s, p.h_W_m2K * p.wire_surface_m2)


def coil_stiffness_N_mm(xi: float, p: SimParams) -> float:
    G_A = p.E_A_MPa / (2.0 * (1.0 + p.nu))
    G_M = p.E_M_MPa / (2.0 * (1.0 + p.nu))
    G = xi * G_M + (1.0 - xi) * G_A
    return G * p.d_mm**4 / (8.0 * p.n_turns * p.D_mm**3)


def coil_transformation_length_mm(p: SimParams) -> float:
    """``delta_L = pi n D^2 gamma_L / d`` with ``gamma_L = sqrt(3) eps_L``."""
    return math.pi * p.n_turns * p.D_mm**2 * SQRT3 * p.eps_L / p.d_mm


def coil_force_N(delta_mm: float, xi: float, p: SimParams) -> float:
    """``F = k(xi) (delta - delta_L xi)+``: no compression force from a coil (k is linear in xi)."""
    d = derived(p)
    stretch = delta_mm - d.delta_L * xi
    return (xi * d.k_M + (1.0 - xi) * d.k_A) * stretch if stretch > 0.0 else 0.0


def wire_stress_MPa(force_N: float, p: SimParams) -> float:
    """Equivalent (von Mises) stress ``sigma = sqrt(3) tau``, ``tau = 8 F D / (pi d^3)``."""
    return SQRT3 * 8.0 * force_N * p.D_mm / (math.pi * p.d_mm**3)


# --- 3. limb equilibrium and contact -------------------------------------------------------------

THETA_MAX_RAD = 1.1  # F_el rises monotonically up to about 1.166 rad


@lru_cache(maxsize=256)
def contact_angle_rad(plate_mm: float, p: SimParams) -> float:
    """Angle at which the tip meets a plate ``plate_mm`` from its neutral position (bisection)."""
    if plate_mm >= tip_offset_mm(THETA_MAX_RAD, p.L_mm):
        return THETA_MAX_RAD
    lo, hi = 0.0, THETA_MAX_RAD
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if tip_offset_mm(mid, p.L_mm) < plate_mm:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


TipLoad = Callable[[float], float]   # tip force (N) pushing the limb back, as a function of theta (rad)


def no_load(_theta: float) -> float:
    return 0.0


def _net_force(theta: float, xi: float, load: TipLoad, p: SimParams) -> float:
    """Coil force minus what holds the limb at theta (elastic + tip load mapped to the coil line)."""
    d = p.derived
    stretch = p.delta0_mm - p.w_mm * theta - d.delta_L * xi
    f_coil = (xi * d.k_M + (1.0 - xi) * d.k_A) * stretch if stretch > 0.0 else 0.0
    f_el = d.zeta * math.sin(theta) ** 2 / theta if theta > 1e-12 else 0.0
    if load is no_load:
        return f_coil - f_el
    return f_coil - f_el - load(theta) * tip_jacobian_mm(theta, p.L_mm) / p.w_mm


def free_equilibrium_rad(xi: float, load: TipLoad, p: SimParams, hi: float = THETA_MAX_RAD) -> float:
    """Bending angle in [0, hi] where the coil balances the elastic limb and the tip load.

    The net force falls monotonically with theta on [0, THETA_MAX_RAD], so bisection finds the
    unique root; the angle is clamped to ``hi`` (a plate) when the root lies beyond it.
    """
    f_lo = _net_force(0.0, xi, load, p)
    if f_lo <= 0.0:
        return 0.0
    f_hi = _net_force(hi, xi, load, p)
    if f_hi >= 0.0:
        return hi
    # Illinois (regula falsi with halving): a handful of evaluations instead of bisection's 30
    lo, side = 0.0, 0
    for _ in range(60):
        x = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        fx = _net_force(x, xi, load, p)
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


def plate_force_N(theta_c: float, xi: float, load: TipLoad, p: SimParams) -> float:
    """Normal force on a plate blocking the tip at theta_c: ``w (F_coil - F_el)/J`` less the tip load."""
    net = _net_force(theta_c, xi, load, p)
    return max(0.0, net * p.w_mm / tip_jacobian_mm(theta_c, p.L_mm))


# --- 4. thermal ----------------------------------------------------------------------------------

def wire_temperature_step(T_C: float, power_W: float, T_amb_C: float, dt_s: float, p: SimParams) -> float:
    """Exact step of ``m c dT/dt = P - h A (T - T_amb)`` for power held over dt (latent heat apart)."""
    d = p.derived
    T_inf = T_amb_C + power_W / d.hA
    return T_inf + (T_C - T_inf) * math.exp(-dt_s / d.tau_thermal)


def latent_heat_K(dxi: float, p: SimParams) -> float:
    """Temperature change from a change of martensite fraction: heating (dxi < 0) absorbs heat."""
    return p.H_J_kg / p.c_J_kgK * dxi


def thermocouple_step(T_tc_C: float, T_w_C: float, T_amb_C: float, dt_s: float, p: SimParams) -> float:
    target = T_amb_C + p.tc_beta * (T_w_C - T_amb_C)
    return target + (T_tc_C - target) * math.exp(-dt_s / p.tc_tau_s)


# --- 5. resistance -------------------------------------------------------------------------------

def wire_resistance_ohm(T_C: float, xi: float, sigma_MPa: float, p: SimParams) -> float:
    """``R = R_lead + (L/A)[xi rho_M + (1 - xi) rho_A]`` with temperature and stress coefficients."""
    rho_M = p.rho_M_uohm_cm * 1e-8 * (1.0 + p.alpha_M_per_K * (T_C - 25.0) + p.kappa_M_per_MPa * sigma_MPa)
    rho_A = p.rho_A_uohm_cm * 1e-8 * (1.0 + p.alpha_A_per_K * (T_C - 25.0) + p.kappa_A_per_MPa * sigma_MPa)
    return p.R_lead_ohm + p.L_wire_m / p.wire_area_m2 * (xi * rho_M + (1.0 - xi) * rho_A)


# --- the whole limb ------------------------------------------------------------------------------

@dataclass(slots=True)
class LimbState:
    T_w: float            # wire temperature, degC
    T_tc: float           # thermocouple junction temperature, degC
    phase: PhaseState
    theta: float          # bending angle, rad
    F_coil: float         # coil force, N
    F_plate: float        # plate normal force, N
    R_wire: float         # wire resistance, ohm
    theta_eq: float = 0.0  # equilibrium angle the limb relaxes to, rad (kept to skip unchanged solves)
    eq_key: tuple | None = None


def initial_state(T_amb_C: float, p: SimParams) -> LimbState:
    phase = initial_phase(T_amb_C, p)
    theta = free_equilibrium_rad(phase.xi, no_load, p)
    f = coil_force_N(p.delta0_mm - p.w_mm * theta, phase.xi, p)
    return LimbState(T_amb_C, T_amb_C, phase, theta, f, 0.0,
                     wire_resistance_ohm(T_amb_C, phase.xi, wire_stress_MPa(f, p), p))


def limb_step(s: LimbState, voltage_V: float, dt_s: float, p: SimParams, *, T_amb_C: float,
              plate_mm: float | None = None, load: TipLoad = no_load, theta_c: float | None = None) -> LimbState:
    """One physics step: Joule heating at the applied voltage, phase, mechanics, resistance.

    ``load(theta)`` is a tip force pushing the limb back (a finger); ``plate_mm`` a rigid plate.
    """
    i = voltage_V / (s.R_wire + p.R_lead_ohm) if voltage_V > 0 else 0.0
    T_w = wire_temperature_step(s.T_w, i * i * s.R_wire, T_amb_C, dt_s, p)
    sigma = s.F_coil * p.derived.sigma_per_N  # previous step's stress (SIMULATOR.md 1)
    phase = phase_update(s.phase, T_w, sigma, p)
    T_w += latent_heat_K(phase.xi - s.phase.xi, p)

    if theta_c is None:
        theta_c = contact_angle_rad(plate_mm, p) if plate_mm is not None else THETA_MAX_RAD
    key = (phase.xi, theta_c)
    if load is no_load and key == s.eq_key:
        theta_eq = s.theta_eq                      # nothing the equilibrium depends on has changed
    else:
        theta_eq = free_equilibrium_rad(phase.xi, load, p, theta_c)
    theta = theta_eq + (s.theta - theta_eq) * math.exp(-dt_s / p.theta_tau_s)
    if abs(theta - theta_eq) < 2e-4:
        theta = theta_eq
    theta = min(theta, theta_c)
    F_plate = plate_force_N(theta_c, phase.xi, load, p) if plate_mm is not None and theta >= theta_c else 0.0
    F_coil = coil_force_N(p.delta0_mm - p.w_mm * theta, phase.xi, p)
    R = wire_resistance_ohm(T_w, phase.xi, wire_stress_MPa(F_coil, p), p)
    T_tc = thermocouple_step(s.T_tc, T_w, T_amb_C, dt_s, p)
    return LimbState(T_w, T_tc, phase, theta, F_coil, F_plate, R, theta_eq, key if load is no_load else None)


__all__ = [name for name in dir() if not name.startswith("_")] + ["replace"]
