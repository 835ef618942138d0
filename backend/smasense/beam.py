"""The paper's constant-curvature beam model of the soft limb (pure functions, SI-ish units).

Lengths in mm, Young's modulus in N/mm^2 (MPa), forces in N, angles in rad unless named ``_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smasense.jit import njit


@dataclass(frozen=True)
class LimbGeometry:
    """Silicone limb geometry; defaults are the paper's limb.

    ``L_mm`` length, ``b_mm`` width, ``h_mm`` thickness, ``w_mm`` SMA offset from the neutral axis,
    ``E_MPa`` silicone Young's modulus.
    """

    L_mm: float = 105.0
    b_mm: float = 60.0
    h_mm: float = 3.5
    w_mm: float = 3.5
    E_MPa: float = 1.79

    @property
    def I_mm4(self) -> float:
        return self.b_mm * self.h_mm**3 / 12.0

    @property
    def zeta_N(self) -> float:
        """``zeta = 4 E I / (L w)``: 4.1767 N for the paper's limb (docs/physics.md section 3)."""
        return 4.0 * self.E_MPa * self.I_mm4 / (self.L_mm * self.w_mm)


PAPER_LIMB = LimbGeometry()


@njit
def elastic_force_scalar(theta_rad: float, zeta_N: float) -> float:
    """``zeta sin^2(theta)/theta`` for one angle (compiled; the physics step calls it)."""
    return zeta_N * math.sin(theta_rad) ** 2 / theta_rad if abs(theta_rad) >= 1e-12 else 0.0


@njit
def tip_displacement_scalar(theta_rad: float, L_mm: float) -> float:
    """The paper's tip displacement ``delta_L = L sin^2(theta)/theta`` for one angle (mm)."""
    return L_mm * math.sin(theta_rad) ** 2 / theta_rad if abs(theta_rad) >= 1e-12 else L_mm * theta_rad


@njit
def tip_jacobian_scalar(theta_rad: float, L_mm: float) -> float:
    """``d delta_L / d theta = L (sin 2theta / theta - sin^2 theta / theta^2)`` (mm/rad; L at 0)."""
    t = theta_rad
    if abs(t) < 1e-6:
        return L_mm * (1.0 - t * t)
    s = math.sin(t)
    return L_mm * (2.0 * s * math.cos(t) / t - s * s / (t * t))


def elastic_force_N(theta_rad, zeta_N: float = PAPER_LIMB.zeta_N):
    """Actuator force that holds the limb at ``theta``: ``zeta sin^2(theta)/theta`` (0 at theta = 0)."""
    if isinstance(theta_rad, float):
        return zeta_N * math.sin(theta_rad) ** 2 / theta_rad if abs(theta_rad) >= 1e-12 else 0.0
    theta = np.asarray(theta_rad, dtype=float)
    safe = np.where(np.abs(theta) < 1e-12, 1.0, theta)
    force = np.where(np.abs(theta) < 1e-12, 0.0, zeta_N * np.sin(safe) ** 2 / safe)
    return force if force.ndim else float(force)


def f_sma_from_theta_deg(theta_deg, zeta_N: float = PAPER_LIMB.zeta_N):
    """``F_sma`` of the sample contract: the beam-model force for a bending angle in degrees."""
    if isinstance(theta_deg, float):       # the live loop's scalar path, without numpy overhead
        return elastic_force_N(math.radians(theta_deg), zeta_N)
    return elastic_force_N(np.deg2rad(theta_deg), zeta_N)


def tip_displacement_mm(theta_rad, L_mm: float = PAPER_LIMB.L_mm):
    """The paper's lateral tip displacement ``delta_L(theta) = L sin^2(theta)/theta`` (mm).

    The plates of the paper's campaign sit at ``delta_L^MAX`` = 20-50 mm in this measure
    (docs/physics.md section 9.1), so contact, plate force and finger pads all use it.
    """
    if isinstance(theta_rad, float):
        return tip_displacement_scalar(theta_rad, L_mm)
    theta = np.asarray(theta_rad, dtype=float)
    safe = np.where(np.abs(theta) < 1e-12, 1.0, theta)
    y = np.where(np.abs(theta) < 1e-12, L_mm * theta, L_mm * np.sin(safe) ** 2 / safe)
    return y if y.ndim else float(y)


def tip_jacobian_mm(theta_rad, L_mm: float = PAPER_LIMB.L_mm):
    """``d delta_L / d theta`` in mm/rad (L at theta = 0, zero at the peak near 1.166 rad)."""
    if isinstance(theta_rad, float):
        return tip_jacobian_scalar(theta_rad, L_mm)
    theta = np.asarray(theta_rad, dtype=float)
    safe = np.where(np.abs(theta) < 1e-6, 1.0, theta)
    j = np.where(np.abs(theta) < 1e-6, L_mm * (1.0 - theta**2),
                 L_mm * (2.0 * np.sin(safe) * np.cos(safe) / safe - np.sin(safe) ** 2 / safe**2))
    return j if j.ndim else float(j)
