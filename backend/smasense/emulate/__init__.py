"""``smasense emulate``: physics-backed instruments on loopback for the real hardware drivers.

The limb is the simulator's (:class:`~smasense.rig.sim.SimulatedRig`, the same step and sensor
models) on a wall clock scaled by ``--speed``; in front of it sit an SCPI supply on TCP
(:mod:`.scpi`), a thermocouple and a force plate on pseudo-terminals (:mod:`.serial_dev`), an
MJPEG camera over HTTP that renders the AprilTag chain at the simulated angle (:mod:`.camera`), and
a small JSON control API for the scenario and transport-level faults (:mod:`.control`).
"""

from typing import Any, Protocol


class Faultable(Protocol):
    """An instrument (or the simulated limb behind them) that takes fault injections by name (each its own)."""

    def set_faults(self, *args: Any, **changes: Any) -> dict: ...
