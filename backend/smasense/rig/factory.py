"""Build the rig named by the settings: the simulator, or hardware from a TOML description file."""

from __future__ import annotations

from pathlib import Path

from smasense.config import Settings
from smasense.rig.base import Rig, SimClock
from smasense.rig.sim import SimParams, SimulatedRig, load_params
from smasense.rig.sim.kernel import CouplingParams
from smasense.rig.sim.rig import BUILT_IN, built_in, load_coupling


class RigConfigError(ValueError):
    pass


def simulated_rig(name: str, params: SimParams | None = None, coupling: CouplingParams | None = None,
                  **kw) -> SimulatedRig:
    """The built-in simulated rig ``name``: ``sim`` (one coil), ``sim:pair`` or ``sim:two-limbs``."""
    if name not in BUILT_IN:
        raise RigConfigError(f"no built-in simulated rig {name!r}: one of {', '.join(BUILT_IN)}")
    return built_in(name, params, coupling, **kw)


def build_rig(settings: Settings) -> Rig:
    if settings.rig in BUILT_IN:
        return simulated_rig(settings.rig, load_params(settings.sim_params),
                             load_coupling(settings.sim_params, settings.rig), seed=settings.sim_seed,
                             clock=SimClock(settings.sim_speed), instrument_seed=settings.sim_bench_seed)
    path = Path(settings.rig)
    if not path.exists():
        raise RigConfigError(f"--rig must be 'sim', 'sim:pair', 'sim:two-limbs' or an existing rig description "
                             f"file; {path} does not exist")
    try:
        from smasense.rig.hardware.description import RigDescriptionError, build_rig, load_spec
        from smasense.rig.hardware.kinds import resolve
    except ImportError as exc:
        raise RigConfigError(f"hardware rigs need the hardware extras ({exc.name} is missing): "
                             "pip install -e '.[hardware]'") from None

    try:
        spec = load_spec(path)
        problem = spec.nominal_problem(settings.current_floor_A)   # checked at the default floor; now at this server's
        if problem:
            raise RigDescriptionError(f"{path}: {problem} (current_floor_A {settings.current_floor_A:g})")
    except RigDescriptionError as exc:
        raise RigConfigError(str(exc)) from None
    driver = spec.driver()
    # the driver's errors for a bench unlike its file (not this board, a silent port): the server refuses to start
    unlike: tuple[type[BaseException], ...] = (resolve(driver.config_errors),) if driver.config_errors else ()
    try:
        rig = build_rig(spec, base_dir=path.parent)
    except unlike as exc:                    # its port cannot be opened
        raise RigConfigError(f"{path}: {exc}") from None
    try:
        return rig.connect()
    except unlike as exc:                    # nothing was armed
        rig.close()
        raise RigConfigError(f"{path}: {exc}") from None
    except Exception:
        rig.close()
        raise
