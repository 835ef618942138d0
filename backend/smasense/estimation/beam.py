"""The paper's constant-curvature beam model of the soft limb (pure functions, SI-ish units).

Lengths in mm, Young's modulus in N/mm^2 (MPa), forces in N, angles in rad unless named ``_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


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
        """``zeta = 4 E I / (L w)``: 4.1767 N for the paper's limb (SIMULATOR.md section 3)."""
        return 4.0 * self.E_MPa * self.I_mm4 / (self.L_mm * self.w_mm)


PAPER_LIMB = LimbGeometry()


def elastic_force_N(theta_rad, zeta_N: float = PAPER_LIMB.zeta_N):
    """Actuator force that holds the limb at ``theta``: ``zeta sin^2(theta)/theta`` (0 at theta = 0).

    Floats take a ``math`` path (the simulator's physics step and the live loop call this every tick).
    """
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


def tip_offset_mm(theta_rad, L_mm: float = PAPER_LIMB.L_mm):
    """Lateral tip position ``y = (L/theta)(1 - cos theta)`` of a constant-curvature limb."""
    if isinstance(theta_rad, float):
        t = theta_rad
        return L_mm * (1.0 - math.cos(t)) / t if abs(t) >= 1e-9 else L_mm * t / 2.0
    theta = np.asarray(theta_rad, dtype=float)
    safe = np.where(np.abs(theta) < 1e-9, 1.0, theta)
    y = np.where(np.abs(theta) < 1e-9, L_mm * theta / 2.0, L_mm * (1.0 - np.cos(safe)) / safe)
    return y if y.ndim else float(y)


def tip_jacobian_mm(theta_rad, L_mm: float = PAPER_LIMB.L_mm):
    """``dy/dtheta = L (theta sin theta - 1 + cos theta) / theta^2`` in mm/rad (L/2 at theta = 0)."""
    if isinstance(theta_rad, float):
        t = theta_rad
        if abs(t) < 1e-6:
            return L_mm / 2.0 - L_mm * t * t / 8.0
        return L_mm * (t * math.sin(t) - 1.0 + math.cos(t)) / (t * t)
    theta = np.asarray(theta_rad, dtype=float)
    safe = np.where(np.abs(theta) < 1e-6, 1.0, theta)
    j = np.where(
        np.abs(theta) < 1e-6,
        L_mm / 2.0 - L_mm * theta**2 / 8.0,
        L_mm * (safe * np.sin(safe) - 1.0 + np.cos(safe)) / safe**2,
    )
    return j if j.ndim else float(j)
