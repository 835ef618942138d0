"""One run as its exports see it: the record, its columns and units, annotations, the estimator
models it ran with, and its samples as a lazy iterator (never all in memory)."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from typing import Iterable, Iterator

from smasense import limits
from smasense.columns import UNITS, Sample
from smasense.datasets.exports import EXPORT_FORMATS, csv_lines, write_run
from smasense.decimate import minmax, to_rows, window
from smasense.errors import ModelNotFound, ParamError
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


@dataclass
class SampleFile:
    """A run's samples as a file to send: its bytes (or text) in chunks, its media type and its name."""

    chunks: Iterator
    media: str
    filename: str


def sample_export(storage, run_id: int, fmt: str, *, t0: float | None = None, t1: float | None = None,
                  max_points: int | None = None) -> dict | SampleFile:
    """The run's samples in ``fmt`` (docs/exports.md): JSON as a document (refused past ``MAX_JSON_ROWS``
    without a window), any other format as a :class:`SampleFile`. With ``t0``/``t1``/``max_points``, that
    window, min/max-decimated (peaks survive). CSV of the whole run streams from the database; every other file
    is written whole to a spooled file (memory up to 64 MiB, then disk) before its first byte is sent, so one
    that cannot be made (a MATLAB field name) is an error with nothing sent."""
    run = storage.get_run(run_id)
    name = f"smasense-run-{run_id}"
    cols = tuple(run["columns"])        # the one-coil contract's, or the run's layout's
    rows = None
    if t0 is not None or t1 is not None or max_points is not None:
        arrays = window(storage.sample_arrays(run_id), t0, t1)
        rows = to_rows(minmax(arrays, max_points) if max_points is not None else arrays, cols)
        name += f"-{max_points}pts" if max_points else ""
    if fmt == "json":
        if rows is None and run["n_samples"] > limits.MAX_JSON_ROWS:
            raise ParamError(
                "max_points",
                f"the run has {run['n_samples']} samples: a JSON export holds at most "
                f"{limits.MAX_JSON_ROWS}; give max_points (or t0/t1), or ask for csv, parquet, mcap or mat",
            )
        return {"run_id": run_id, "columns": list(cols), "units": run["units"],
                "rows": storage.samples(run_id) if rows is None else rows,
                "annotations": storage.list_annotations(run_id)}
    media, suffix = EXPORT_FORMATS[fmt]
    if fmt == "csv" and rows is None:     # streamed straight from the database
        return SampleFile(csv_lines(storage.iter_samples(run_id), cols), media, name + suffix)
    out = tempfile.SpooledTemporaryFile(max_size=64 * 2**20)
    try:
        write_run(run_export(storage, run_id, run), fmt, out, rows)
    except BaseException:
        out.close()
        raise
    out.seek(0)
    return SampleFile(_chunks(out), media, name + suffix)


def _chunks(f, size: int = 2**20) -> Iterator[bytes]:
    try:
        while chunk := f.read(size):
            yield chunk
    finally:
        f.close()
