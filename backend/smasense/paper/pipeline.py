"""The reproduction as a pipeline: the :class:`Context` its stages share, the :class:`Stage` each is, and the
order, derived from what each stage needs and makes (:func:`ordered`, checked when the stage list is built).

A stage is a function of the context. It reads the context's fields that earlier stages made (its
``needs``), sets its own (its ``makes``), and returns a :class:`~smasense.paper.common.StageResult`: its
tables, figures, findings and summary entries. A field it reads when present and does without otherwise
(the pose model's document, which the campaign runs live when there is one) is an ``after``: it orders the
stage after that field's maker where both run. ``findings`` is made by every stage, so a stage that needs it
(the sensitivity sweep, which restates earlier findings) comes after all the others.

A new finding is one stage in the module of its family (``paper/campaign.py``, ``contact.py``,
``families.py``, ``push.py``, ``pair.py``, ``proprioception.py``, ``sensitivity.py``), added to
:data:`smasense.paper.reproduce.STAGES`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Callable

from smasense.control.thermal import ThermalModel, ThermalModelError
from smasense.errors import ParamError
from smasense.estimation.registry import Registry
from smasense.paper import findings
from smasense.paper.common import StageResult
from smasense.rig.sim import SimParams
from smasense.rig.sim.kernel import CouplingParams
from smasense.storage import Storage
from smasense.tasks import Tasks

# what a run's own data cannot give (an unstable thermal fit, a model too few samples support): it stops that
# run's reproduction and is reported as its result, where a bug is raised
DATA_STOPS = (ThermalModelError, ParamError)


@dataclass
class Context:
    """What the stages share: the inputs of the reproduction, then what each stage has produced."""

    storage: Storage
    registry: Registry
    quick: bool
    seed: int                                     # the runs' noise and setpoints
    sim_params: SimParams
    real_data: Path | None                        # the group's ezloophw recordings, when given
    minutes: float                                # length of each campaign run
    tasks: Tasks = field(default_factory=Tasks)   # where the stages' runs go (this process, a pool, a cluster)
    coupling: CouplingParams | None = None        # how the pair's coils sit on its limb (a twin's; None: default)
    bench_seed: int | None = None                 # the bench's instrument errors (None: the seed's bench)
    stages: tuple[Stage, ...] = ()                # the pipeline this context runs (the sensitivity sweep reruns some)
    # what the stages make (each stage's ``makes``)
    knee_C: float | None = None                   # the resistance knee of the free cycle
    thermal_model: ThermalModel | None = None
    nc_ids: list[int] = field(default_factory=list)        # the no-contact babbling runs
    train: list[int] = field(default_factory=list)         # the 16-run plate campaign
    press_ids: list[int] = field(default_factory=list)     # finger-push runs
    sweep: dict | None = None                               # the T_max sweep
    pose: dict | None = None  # the pose model's document (theta from T and R), run live from the campaign on
    contact_docs: dict = field(default_factory=dict)   # contact models by angle source (camera, bend, estimate)
    findings: list[findings.Finding] = field(default_factory=list)   # the earlier stages' findings, as they came

    @property
    def bench(self) -> int:
        """The bench every stage's rigs share (their supplies' and thermocouples' calibration errors)."""
        return self.seed if self.bench_seed is None else self.bench_seed

    @property
    def knee(self) -> float:
        """The free cycle's resistance knee (degC), which the later findings are judged against."""
        if self.knee_C is None:
            raise RuntimeError("the free_cycle stage finds the resistance knee before the stages that use it")
        return self.knee_C

    @property
    def swept(self) -> dict:
        """The T_max sweep's result, for the stages after it."""
        if self.sweep is None:
            raise RuntimeError("the tmax_sweep stage runs before the stages that use it")
        return self.sweep


# the fields a stage may make: the context's own, after its inputs
MADE = ("knee_C", "thermal_model", "nc_ids", "train", "press_ids", "sweep", "pose", "contact_docs", "findings")


@dataclass(frozen=True)
class Stage:
    name: str
    title: Callable[[Context], str]               # the progress line, once earlier stages have run
    run: Callable[[Context], StageResult]
    needs: tuple[str, ...] = ()                   # the context's fields it reads, made by earlier stages
    makes: tuple[str, ...] = ()                   # the fields it sets
    after: tuple[str, ...] = ()                   # fields it reads when a stage made them, and does without

    def __post_init__(self) -> None:
        known = {f.name for f in fields(Context)}
        for what in (self.needs, self.makes, self.after):
            bad = [n for n in what if n not in MADE]
            if bad:
                raise ValueError(f"stage {self.name!r}: {bad} "
                                 f"{'are no fields of the context' if set(bad) - known else 'are inputs, not made'}")
        if "findings" in self.makes:
            raise ValueError(f"stage {self.name!r}: every stage makes findings; it need not say so")


def ordered(stages: tuple[Stage, ...]) -> tuple[Stage, ...]:
    """The stages in an order where each runs after the makers of what it needs and reads: the given order
    wherever it allows. ValueError for a need no stage makes, a field two stages make, or a cycle."""
    makers: dict[str, str] = {}
    for s in stages:
        for f in s.makes:
            if f in makers:
                raise ValueError(f"{f} is made by both {makers[f]!r} and {s.name!r}")
            makers[f] = s.name
    names = {s.name for s in stages}
    for s in stages:
        missing = [f for f in s.needs if f != "findings" and f not in makers]
        if missing:
            raise ValueError(f"stage {s.name!r} needs {missing}, which no stage makes")

    def before(s: Stage) -> set[str]:
        if "findings" in s.needs:                 # every other stage's findings
            return names - {s.name}
        return {makers[f] for f in (*s.needs, *s.after) if f in makers} - {s.name}

    done: list[Stage] = []
    left = list(stages)
    while left:
        ready = next((s for s in left if before(s) <= {d.name for d in done}), None)
        if ready is None:
            raise ValueError(f"the stages {[s.name for s in left]} wait on each other")
        done.append(ready)
        left.remove(ready)
    return tuple(done)


def closed(stages: tuple[Stage, ...], names: tuple[str, ...]) -> None:
    """ValueError unless the stages ``names`` make everything they need among themselves (a rerun of part of
    the pipeline on a database of its own, as the sensitivity sweep does)."""
    chosen = [s for s in stages if s.name in names]
    unknown = set(names) - {s.name for s in chosen}
    if unknown:
        raise ValueError(f"no stage {sorted(unknown)}")
    made = {f for s in chosen for f in s.makes}
    for s in chosen:
        missing = [f for f in s.needs if f not in made and f != "findings"]
        if missing:
            raise ValueError(f"stage {s.name!r} needs {missing}, which none of {list(names)} makes")
