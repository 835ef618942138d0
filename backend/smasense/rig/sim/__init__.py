"""The simulated rig (docs/physics.md): physics, sensor models and parameters."""

from smasense.rig.sim.document import load_params
from smasense.rig.sim.params import SimParams
from smasense.rig.sim.rig import SimulatedRig

__all__ = ["SimParams", "SimulatedRig", "load_params"]
