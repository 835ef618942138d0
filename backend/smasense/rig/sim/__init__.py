"""The simulated rig (SIMULATOR.md): physics, sensor models and parameters."""

from .params import SimParams, load_params
from .rig import SimulatedRig


__all__ = ["SimParams", "SimulatedRig", "load_params"]
