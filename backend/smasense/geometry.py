"""Plane geometry shared by the camera driver and the logger importer."""

from __future__ import annotations

import math


def link_angle_deg(p0, p1, q0, q1) -> float:
    """Signed angle from link p0->p1 to link q0->q1 in degrees, counter-clockwise as viewed.

    Pixel coordinates have y pointing down, so the viewed counter-clockwise sense is the negative
    of the mathematical one computed on (x, y).
    """
    ax, ay = p1[0] - p0[0], p1[1] - p0[1]
    bx, by = q1[0] - q0[0], q1[1] - q0[1]
    return -math.degrees(math.atan2(ax * by - ay * bx, ax * bx + ay * by))


def chain_angle_deg(centres: dict[int, tuple[float, float]], tags: list[int]) -> float | None:
    """Angle from the first link (first two tags) to the last link (last two), or None if one is missing."""
    need = (tags[0], tags[1], tags[-2], tags[-1])
    if any(t not in centres for t in need):
        return None
    return link_angle_deg(centres[need[0]], centres[need[1]], centres[need[2]], centres[need[3]])
