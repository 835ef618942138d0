"""``smasense emulate``: physics-backed instruments on loopback for the real hardware drivers.

The limb is the simulator's (:class:`~smasense.rig.sim.SimulatedRig`, the same step and sensor
models) on a wall clock scaled by ``--speed``; in front of it sit an SCPI supply on TCP
(:mod:`.scpi`) or the board's firmware on a pseudo-terminal (:mod:`.board`), a thermocouple, a force
plate and a bend sensor on pseudo-terminals (:mod:`.serial_dev`), an MJPEG camera over HTTP that
renders the AprilTag chain at the simulated angle (:mod:`.camera`): each sensor kind's stand-ins made
by its factory (:mod:`.stand_ins`); and a small JSON control API for the scenario and transport-level
faults (:mod:`.control_api`). :mod:`.emulator` puts them together and writes the rig file.
"""

from typing import Any, Protocol


class Faultable(Protocol):
    """An instrument (or the simulated limb behind them) that takes fault injections by name (each its own)."""

    def set_faults(self, *args: Any, **changes: Any) -> dict: ...
