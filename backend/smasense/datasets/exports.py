"""Sample exports: CSV with exactly the contract's headers, Parquet with its metadata, the annotations' CSV, the
dispatcher that writes a run in the format asked (MCAP and MATLAB in their own modules), and a run's samples as
the API sends them, whole or windowed (:func:`sample_export`)."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from typing import Iterable, Iterator

from smasense import limits
from smasense.columns import COLUMNS, Sample
from smasense.datasets.run_export import run_export
from smasense.decimate import minmax, to_rows, window
from smasense.errors import ParamError


def _fmt(value) -> str:
    if value is None:
        return ""
    return repr(value) if isinstance(value, float) else str(value)


def csv_lines(samples: Iterable[Sample], columns: tuple[str, ...] = COLUMNS) -> Iterator[str]:
    """CSV text in chunks; floats written with ``repr`` so they read back bit-identical."""
    yield ",".join(columns) + "\n"
    chunk: list[str] = []
    for s in samples:
        chunk.append(",".join(_fmt(s.get(c)) for c in columns))
        if len(chunk) >= 2000:
            yield "\n".join(chunk) + "\n"
            chunk = []
    if chunk:
        yield "\n".join(chunk) + "\n"


# a cell a spreadsheet would run as a formula (CSV injection; OWASP's advice: a leading quote neutralises it)
FORMULA_LEADS = ("=", "+", "-", "@", "\t", "\r")


def spreadsheet_text(text: str) -> str:
    """``text`` as a CSV cell that Excel, LibreOffice and Sheets show as text, never evaluate."""
    return "'" + text if text.startswith(FORMULA_LEADS) else text


def annotations_csv(items: Iterable[dict]) -> str:
    """A run's annotations as CSV (t, t_end, kind, text): times written with ``repr``, text quoted and
    neutralised (:func:`spreadsheet_text`)."""
    lines = ["t,t_end,kind,text"]
    for a in items:
        text = spreadsheet_text(a["text"]).replace('"', '""')
        lines.append(",".join([repr(a["t"]), "" if a["t_end"] is None else repr(a["t_end"]),
                               spreadsheet_text(a["kind"]), f'"{text}"']))
    return "\n".join(lines) + "\n"


ROW_GROUP = 10_000          # rows held in memory at once while a Parquet file is written


def write_parquet(samples: Iterable[Sample], out, columns: tuple[str, ...] = COLUMNS,
                  metadata: dict | None = None) -> None:
    """Parquet to the file object ``out``, one row group of ``ROW_GROUP`` rows at a time, so a run of
    any length is written in bounded memory."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = pa.schema([(c, pa.float64()) for c in columns],
                       metadata={k: str(v) for k, v in (metadata or {}).items()} or None)
    with pq.ParquetWriter(out, schema) as writer:
        group: list[Sample] = []
        for s in samples:
            group.append(s)
            if len(group) >= ROW_GROUP:
                writer.write_table(_table(group, schema))
                group = []
        if group:
            writer.write_table(_table(group, schema))


def _table(rows: list[Sample], schema):
    """One row group: every schema column of each sample (a column a sample lacks, or holds None, is null;
    a column the schema lacks is not written), converted by Arrow itself, about twice as fast as a list
    per column."""
    import pyarrow as pa

    return pa.Table.from_pylist(rows, schema=schema)


def write_samples(samples: list[Sample], path, columns: tuple[str, ...] = COLUMNS) -> None:
    """Write samples to ``path`` as CSV or Parquet, by its suffix."""
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".parquet":
        with open(path, "wb") as f:
            write_parquet(samples, f, columns)
    else:
        with open(path, "w", newline="") as f:
            for chunk in csv_lines(samples, columns):
                f.write(chunk)


# --- a whole run, in any export format ------------------------------------------------------------
EXPORT_FORMATS: dict[str, tuple[str, str]] = {        # format -> (media type, file suffix)
    "csv": ("text/csv", ".csv"),
    "parquet": ("application/vnd.apache.parquet", ".parquet"),
    "mcap": ("application/x-mcap", ".mcap"),
    "mat": ("application/x-matlab-data", ".mat"),
}


def parquet_metadata(export) -> dict:
    """Parquet key-value metadata: the run id, its kind, and its annotations as JSON."""
    import json

    return {"run_id": export.run["id"], "kind": export.run["kind"], "annotations": json.dumps(export.annotations)}


def write_run(export, fmt: str, out, samples: Iterable[Sample] | None = None) -> int:
    """Write a :class:`~smasense.datasets.run_export.RunExport` as ``fmt`` to the seekable binary file
    ``out`` (``samples``, when given, in place of the run's own: a window); returns the samples written.
    Every format reads the samples from an iterator; only ``mat`` holds the columns in memory."""
    rows = export.samples if samples is None else samples
    n = 0

    def count(it):
        nonlocal n
        for n, s in enumerate(it, 1):
            yield s

    if fmt == "csv":
        for chunk in csv_lines(count(rows), export.columns):
            out.write(chunk.encode())
        return n
    if fmt == "parquet":
        write_parquet(count(rows), out, export.columns, metadata=parquet_metadata(export))
        return n
    if fmt == "mcap":
        from smasense.datasets.mcap_export import write_mcap

        return write_mcap(export, out, rows)
    if fmt == "mat":
        from smasense.datasets.matlab import write_mat

        return write_mat(export, out, rows)
    raise ValueError(f"unknown export format {fmt!r}: one of {', '.join(EXPORT_FORMATS)}")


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
