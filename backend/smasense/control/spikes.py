"""The camera's lone outlier frames, rejected before anything reads the angle (docs/physics.md, "The
camera's outliers").

An AprilTag chain now and then reports one frame far from its neighbours (a tag's corners found a pixel
off, a tag mistaken for its neighbour): the lab's four recordings hold one such frame, a 6-degree jump
and back, in 6,574 frames of the two limbs. Passed on, each becomes a spike in the beam model's F_sma
(about 0.4 N on the paper's limb) and in every estimate that reads the angle. :class:`SpikeFilter` holds
a frame that jumps more than ``jump_deg`` from the last one accepted for one tick: if the next frame
jumps the same way, the move was real and it is accepted (a step of the limb is delayed by one tick);
if the next one comes back, the held frame was an outlier and is dropped. A limb moving less than
``jump_deg`` a tick passes untouched, and once a fast move is confirmed its frames pass until it slows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# a jump this large in one tick is ten times the camera's frame noise (0.2 deg, docs/simulator.md) and
# twice the largest tick-to-tick move of the simulated limb under babbling (1.1 deg at 20 Hz, 3 seeds);
# a hand's push moves it faster (2.9 deg a tick at 0.4 N) and is then seen one tick late
JUMP_DEG = 2.0


@dataclass
class SpikeFilter:
    """One limb's camera angle, its lone outliers dropped. ``held`` counts the frames held back a tick,
    ``rejected`` those dropped as outliers (a held frame the next one did not confirm)."""

    jump_deg: float = JUMP_DEG
    accepted: float | None = None
    pending: float | None = None
    moving: int = 0                  # the direction of a fast move in progress (+1, -1; 0: none)
    held: int = 0
    rejected: int = 0

    def __call__(self, theta: float | None) -> float | None:
        """The angle to use this tick for the camera's ``theta`` (deg; None: no frame)."""
        if theta is None or not math.isfinite(theta):
            return theta                         # no frame: nothing to judge; a held frame waits for the next
        a, p = self.accepted, self.pending
        d = 0.0 if a is None else theta - a
        if a is None or abs(d) <= self.jump_deg:
            if p is not None:                    # the held frame was alone: an outlier
                self.rejected += 1
            self.accepted, self.pending, self.moving = theta, None, 0
            return theta
        if self.moving * d > 0.0 or (p is not None and d * (p - a) > 0.0):
            # a fast move going on, or the held frame confirmed by this one: the limb moved
            self.accepted, self.pending, self.moving = theta, None, 1 if d > 0.0 else -1
            return theta
        if p is not None:
            self.rejected += 1                   # held, then contradicted by a jump the other way
        self.pending, self.moving = theta, 0
        self.held += 1
        return a
