"""Build the rig named by the settings: the simulator, or (later) hardware from a description file."""

from __future__ import annotations

from pathlib import Path

from ..config import Settings
from .base import Rig, SimClock
from .sim import SimulatedRig, load_params


class RigConfigError(ValueError):
    pass


def build_rig(settings: Settings) -> Rig:
    if settings.rig == "sim":
        params = load_params(settings.sim_params)
        return SimulatedRig(params, seed=settings.sim_seed, clock=SimClock(settings.sim_speed))
    path = Path(settings.rig)
    if not path.exists():
        raise RigConfigError(f"--rig must be 'sim' or an existing rig description file; {path} does not exist")
    raise RigConfigError(
        f"{path}: hardware rig descriptions are not supported by this build yet; use --rig sim")
