"""The simulated rig (SIMULATOR.md): physics, sensor models and parameters."""

from .params import SimParams, load_params
from .rig import SimulatedRig


def sim_controls(rig) -> SimulatedRig | None:
    """The simulator's own controls (scenario, pushes, faults) if ``rig`` is the simulator, else None:
    the one place outside code learns what kind of rig it holds."""
    return rig if isinstance(rig, SimulatedRig) else None


__all__ = ["SimParams", "SimulatedRig", "load_params", "sim_controls"]
