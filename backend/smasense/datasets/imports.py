"""Dataset import: CSV or Parquet recordings in the sample contract (and ezloophw logs) become runs
of kind ``imported``.

Everything is parsed and checked before anything is written, in the import worker process
(``datasets/worker.py``: the control loop never waits on a parser), and the run and its samples are
written in one transaction: a bad file gets an error naming the problem and leaves nothing behind.
"""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from smasense import limits
from smasense.columns import COLUMNS, UNITS
from smasense.errors import DatasetError
from smasense.storage import Storage, sample_table

MAX_BYTES = 512 * 1024 * 1024
MAX_ROWS = limits.MAX_UPLOAD_ROWS


def _number(text: str, column: str, line: int) -> float | None:
    text = text.strip()
    if text == "" or text.lower() in ("nan", "null", "none"):
        return None
    try:
        value = float(text)
    except ValueError:
        raise DatasetError(f"line {line}, column {column!r}: {text[:40]!r} is not a number") from None
    if not math.isfinite(value):
        raise DatasetError(f"line {line}, column {column!r}: {text!r} is not finite")
    return value


def parse_csv(data: bytes, max_rows: int = MAX_ROWS) -> dict[str, list[float | None]]:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"not UTF-8 text (byte {exc.start}); is this a Parquet file?") from None
    try:
        return _parse_csv_text(text, max_rows)
    except csv.Error as exc:               # a field over the csv module's limit, a NUL byte, ...
        raise DatasetError(f"not readable as CSV: {exc}") from None


def _parse_csv_text(text: str, max_rows: int) -> dict[str, list[float | None]]:
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise DatasetError("the file is empty") from None
    if len(set(header)) != len(header):
        raise DatasetError(f"duplicate column names in the header: {header}")
    wanted = [c for c in header if c in COLUMNS]
    cols: dict[str, list[float | None]] = {c: [] for c in wanted}
    index = {c: header.index(c) for c in wanted}
    for line, row in enumerate(reader, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise DatasetError(f"line {line}: {len(row)} fields, the header has {len(header)} (truncated or garbled?)")
        for c in wanted:
            cols[c].append(_number(row[index[c]], c, line))
        if line - 1 > max_rows:                # line 1 is the header
            raise DatasetError(f"more than {max_rows} rows")
    return cols


def parse_parquet(data: bytes, max_rows: int = MAX_ROWS) -> dict[str, list[float | None]]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        rows = pq.ParquetFile(io.BytesIO(data)).metadata.num_rows     # counted before the table is read
        if rows > max_rows:
            raise DatasetError(f"{rows} rows: at most {max_rows}")
        table = pq.read_table(io.BytesIO(data))
    except (pa.ArrowInvalid, OSError) as exc:
        raise DatasetError(f"not a readable Parquet file: {exc}") from None
    cols = {}
    for c in table.column_names:
        if c not in COLUMNS:
            continue
        try:
            arr = table.column(c).cast(pa.float64()).to_pylist()
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as exc:
            raise DatasetError(f"column {c!r} is not numeric: {exc}") from None
        cols[c] = [None if v is None or not math.isfinite(v) else v for v in arr]
    return cols


def to_rows(cols: dict[str, list[float | None]]) -> list[dict]:
    """Check the contract's minimum and derive R; rows in the contract's columns."""
    missing = [c for c in ("t", "T", "theta") if c not in cols]
    if missing:
        raise DatasetError(f"missing required column(s) {missing}; need t, T, theta and R (or V and i)")
    if "R" not in cols and not ("V" in cols and "i" in cols):
        raise DatasetError("need a resistance column R, or both V and i to compute R = V/i")
    n = len(cols["t"])
    if n < 2:
        raise DatasetError(f"{n} data rows: at least 2 are needed")
    t = cols["t"]
    if any(v is None for v in t):
        raise DatasetError(f"column 't' has an empty value on data row {t.index(None) + 1}")
    dt = np.diff(np.array(t))
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        raise DatasetError(f"column 't' must increase: data row {k + 2} ({t[k + 1]}) follows {t[k]}")
    rows = []
    for k in range(n):
        row = {c: cols[c][k] if c in cols else None for c in COLUMNS}
        V, i = row.get("V"), row.get("i")
        if row["R"] is None and V is not None and i:
            row["R"] = V / i if i > 1e-6 else None
        rows.append(row)
    return rows


def detect_format(data: bytes, filename: str) -> str:
    from smasense.datasets import ezloophw

    if data[:4] == b"PAR1" or filename.lower().endswith(".parquet"):
        return "parquet"
    if ezloophw.looks_like(data):
        return "ezloophw"
    return "csv"


@dataclass
class Parsed:
    """A recording parsed into the run it becomes: a table of samples and the run's record fields."""

    params: dict
    units: dict
    names: list[str]              # the table's columns
    data: np.ndarray              # (n, len(names)) float64, NaN where a value is empty
    rig: dict | None = None
    columns: list[str] | None = None   # the run's own columns (a layout's), None: the one-coil contract
    pid: int = 0                  # the process that parsed it


def parse_recording(data: bytes, filename: str, fmt: str | None = None, mapping: dict | None = None,
                    max_rows: int = MAX_ROWS) -> Parsed:
    """A recording's samples and run fields, checked; ``fmt`` None detects csv, parquet or ezloophw.
    Pure: :func:`import_dataset` runs it in the import worker (:func:`parse_file`)."""
    if len(data) > MAX_BYTES:
        raise DatasetError(f"file larger than {MAX_BYTES // 2**20} MiB")
    if not data:
        raise DatasetError("the file is empty")
    fmt = fmt or detect_format(data, filename)
    if fmt == "ezloophw":
        from smasense.datasets import ezloophw

        if mapping is None:           # the whole rig: every coil and limb, named by the layout
            names, table, params, units, layout = ezloophw.parse_whole_table(data, max_rows=max_rows)
            return Parsed({"source": filename, "format": fmt, **params}, units, names, table,
                          rig={"kind": "import", "name": "ezloophw logger", "layout": layout.public()}, columns=names)
        names, table, params, units = ezloophw.parse_table(data, mapping, max_rows=max_rows)
        return Parsed({"source": filename, "format": fmt, **params}, units, names, table,
                      rig={"kind": "import", "name": "ezloophw logger",
                           "layout": ezloophw.one_coil_layout(params["mapping"]["actuator"]).public()})
    if mapping is not None:
        raise DatasetError(f"a mapping applies to ezloophw files, not to {fmt}")
    cols = parse_parquet(data, max_rows) if fmt == "parquet" else parse_csv(data, max_rows)
    rows = to_rows(cols)
    params = {"source": filename, "format": fmt, "columns": sorted(cols)}
    return Parsed(params, dict(UNITS), list(COLUMNS), sample_table(rows, COLUMNS))


def _parse_path(path: str, filename: str, fmt: str | None, mapping: dict | None, max_rows: int) -> Parsed:
    """In the import worker: read the file, parse and check it."""
    parsed = parse_recording(Path(path).read_bytes(), filename, fmt, mapping, max_rows)
    parsed.pid = os.getpid()
    return parsed


def parse_file(path: str | Path, filename: str, fmt: str | None = None, mapping: dict | None = None, *,
               max_rows: int | None = None) -> Parsed:
    """:func:`parse_recording` of the file at ``path``, in the import worker process."""
    from smasense.datasets import worker

    rows = MAX_ROWS if max_rows is None else max_rows
    return worker.call(_parse_path, str(path), filename, fmt, mapping, rows, what=filename)


def import_dataset(storage: Storage, source: bytes | str | Path, filename: str, *, fmt: str | None = None,
                   mapping: dict | None = None, progress: Callable[[int, int], None] | None = None) -> dict:
    """Import a recording (its bytes, or the path of a file holding them) as a run of kind ``imported``;
    parsed in the import worker process. ``progress(rows_written, rows)`` is called as the samples are
    written."""
    if isinstance(source, bytes):
        with tempfile.NamedTemporaryFile(prefix="smasense-import-", delete=False) as tmp:
            tmp.write(source)
        try:
            parsed = parse_file(tmp.name, filename, fmt, mapping)
        finally:
            os.unlink(tmp.name)
    else:
        path = Path(source)
        if path.stat().st_size > MAX_BYTES:
            raise DatasetError(f"file larger than {MAX_BYTES // 2**20} MiB")
        parsed = parse_file(path, filename, fmt, mapping)
    return storage.import_table("imported", parsed.params, parsed.names, parsed.data, units=parsed.units,
                                rig=parsed.rig, columns=parsed.columns, progress=progress)
