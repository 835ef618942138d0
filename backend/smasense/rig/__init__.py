"""Rigs: the protocol, the simulated rig (sim/) and hardware drivers (hardware/)."""

from smasense.rig.base import (
    Clock,
    DeviceNotConnectedError,
    Reading,
    Rig,
    RigDescription,
    RigError,
    SimClock,
    WallClock,
)

__all__ = ["Clock", "DeviceNotConnectedError", "Reading", "Rig", "RigDescription", "RigError", "SimClock", "WallClock"]
