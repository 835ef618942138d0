"""One run as its exports see it: the record, its columns and units, annotations, the estimator
models it ran with, and its samples as a lazy iterator (never all in memory)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Iterator

from smasense.columns import UNITS, Sample
from smasense.errors import ModelNotFound
from smasense.layout import split_column


@dataclass(frozen=True)
class RunExport:
    run: dict
    columns: tuple[str, ...]
    units: dict[str, str]
    annotations: list[dict]
    models: list[dict]              # smasense-model/1 documents of the estimator the run recorded
    samples: Iterable[Sample]

    @property
    def n_samples(self) -> int:
        return int(self.run.get("n_samples") or 0)


def model_ids(estimator: dict | None) -> list[int]:
    """Model ids named anywhere in a run's ``estimator`` record (one coil, or ``limbs``), in order."""
    found: list[int] = []

    def walk(node) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                if k.endswith("_model_id") and isinstance(v, int) and v not in found:
                    found.append(v)
                else:
                    walk(v)

    walk(estimator)
    return found


def units_of(run: dict, columns: tuple[str, ...]) -> dict[str, str]:
    """Each column's unit: the run's own, else its bare column's (``T.fwd`` is in degC as ``T`` is)."""
    own = run.get("units") or {}
    return {c: own.get(c) or UNITS.get(split_column(c)[0], "") for c in columns}


def run_export(storage, run_id: int, run: dict | None = None) -> RunExport:
    """``run``: the run's record when the caller has already read it."""
    run = run or storage.get_run(run_id)
    columns = tuple(run["columns"])
    models = []
    for mid in model_ids(run.get("estimator")):
        try:
            models.append(storage.get_model(mid)["document"])
        except ModelNotFound:               # deleted since: the record still names it in the metadata
            continue
    return RunExport(
        run=run,
        columns=columns,
        units=units_of(run, columns),
        annotations=storage.list_annotations(run_id),
        models=models,
        samples=storage.iter_samples(run_id),
    )


def counted(samples: Iterable[Sample], bar) -> Iterator[Sample]:
    """``samples`` passed through, advancing the progress ``bar`` (tqdm) every 1000."""
    k = 0
    for k, s in enumerate(samples, 1):
        if k % 1000 == 0:
            bar.update(1000)
        yield s
    bar.update(k % 1000)
