"""Build the rig named by the settings: the simulator, or hardware from a TOML description file."""

from __future__ import annotations

from pathlib import Path

from smasense.config import Settings
from smasense.rig.base import Rig, SimClock
from smasense.rig.sim import SimulatedRig, load_params


class RigConfigError(ValueError):
    pass


def build_rig(settings: Settings) -> Rig:
    if settings.rig == "sim":
        params = load_params(settings.sim_params)
        return SimulatedRig(params, seed=settings.sim_seed, clock=SimClock(settings.sim_speed))
    path = Path(settings.rig)
    if not path.exists():
        raise RigConfigError(f"--rig must be 'sim' or an existing rig description file; {path} does not exist")
    try:
        from smasense.rig.hardware.description import (
            RigDescriptionError,
            build_hardware_rig,
            load_spec,
        )
    except ImportError as exc:
        raise RigConfigError(f"hardware rigs need the hardware extras ({exc.name} is missing): "
                             "pip install -e '.[hardware]'") from None

    try:
        rig = build_hardware_rig(load_spec(path), base_dir=path.parent)
    except RigDescriptionError as exc:
        raise RigConfigError(str(exc)) from None
    try:
        return rig.connect()
    except Exception:
        rig.close()
        raise
