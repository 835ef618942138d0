"""Plane geometry shared by the camera driver, the emulator's camera and the logger importer: link angles, and
the tag chain one camera reads (:class:`TagChain`)."""

from __future__ import annotations

import math
from dataclasses import dataclass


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


class ChainError(ValueError):
    """A tag chain that cannot be read: repeated tags, a base not on it, a limb with too few tags."""


@dataclass(frozen=True)
class TagChain:
    """One camera's AprilTag chain and the limbs it spans: ``tags`` in order along the chain, ``limbs`` in the
    same order, and on a chain over two limbs the ``base`` tag they share (the group's rig: 101-109, base
    105). Each limb's segment runs from the chain's end to the base (the first limb's) or from the base to the
    end (the second's), base included, and its angle is measured in chain order, first link to last
    (:func:`chain_angle_deg`), so one frame gives every limb's angle. A chain of one limb is its whole list.
    """

    tags: tuple[int, ...]
    limbs: tuple[str, ...] = ("",)
    base: int | None = None

    def __post_init__(self) -> None:
        tags, limbs = tuple(self.tags), tuple(self.limbs)
        object.__setattr__(self, "tags", tags)
        object.__setattr__(self, "limbs", limbs)
        if len(set(tags)) != len(tags):
            raise ChainError(f"tags {list(tags)}: each tag once, in order along the chain")
        if not 1 <= len(limbs) <= 2 or len(set(limbs)) != len(limbs):
            raise ChainError(f"limbs {list(limbs)}: a chain spans one limb, or two on either side of its base")
        if len(limbs) == 2 and self.base is None:
            raise ChainError("a chain over two limbs names the base tag they share")
        if self.base is not None and self.base not in tags:
            raise ChainError(f"base {self.base}: not one of the chain's tags {list(tags)}")
        if len(limbs) == 1 and self.base is not None and self.base not in (tags[0], tags[-1]):
            raise ChainError(f"base {self.base}: a chain of one limb has its base at one end")
        for limb, seg in self.segments().items():
            if len(seg) < 3:
                raise ChainError(f"limb {limb or 'of the chain'}: {list(seg)} has fewer than three tags "
                                 "(an angle needs a first and a last link)")

    def segments(self) -> dict[str, tuple[int, ...]]:
        """Each limb's tags in chain order, the shared base in both."""
        if len(self.limbs) == 1:
            return {self.limbs[0]: self.tags}
        assert self.base is not None        # two limbs have a base (__post_init__)
        k = self.tags.index(self.base)
        return {self.limbs[0]: self.tags[:k + 1], self.limbs[1]: self.tags[k:]}

    def angles(self, centres: dict[int, tuple[float, float]]) -> dict[str, float | None]:
        """Every limb's chain angle in one frame's tag centres (None where a tag it needs is missing)."""
        return {limb: chain_angle_deg(centres, list(seg)) for limb, seg in self.segments().items()}


# the group's two-limb rig (the ezloophw recordings): one camera, tags 101-109, 105 at the shared base
GROUP_CHAIN = TagChain(tuple(range(101, 110)), ("limb0", "limb1"), base=105)
