"""Dataset import: CSV or Parquet recordings in the sample contract become runs of kind ``imported``.

Everything is parsed and checked before anything is written, and the run and its samples are
written in one transaction: a bad file gets an error naming the problem and leaves nothing behind.
"""

from __future__ import annotations

import csv
import io
import math
from typing import Callable

import numpy as np

from smasense import limits
from smasense.columns import COLUMNS, UNITS
from smasense.errors import DatasetError
from smasense.storage import Storage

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


def parse_csv(data: bytes) -> dict[str, list[float | None]]:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"not UTF-8 text (byte {exc.start}); is this a Parquet file?") from None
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
        if line - 1 > MAX_ROWS:                # line 1 is the header
            raise DatasetError(f"more than {MAX_ROWS} rows")
    return cols


def parse_parquet(data: bytes) -> dict[str, list[float | None]]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        rows = pq.ParquetFile(io.BytesIO(data)).metadata.num_rows     # counted before the table is read
        if rows > MAX_ROWS:
            raise DatasetError(f"{rows} rows: at most {MAX_ROWS}")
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
        if row["R"] is None and row.get("V") is not None and row.get("i"):
            row["R"] = row["V"] / row["i"] if row["i"] > 1e-6 else None
        rows.append(row)
    return rows


def detect_format(data: bytes, filename: str) -> str:
    from smasense.datasets import ezloophw

    if data[:4] == b"PAR1" or filename.lower().endswith(".parquet"):
        return "parquet"
    if ezloophw.looks_like(data):
        return "ezloophw"
    return "csv"


def import_dataset(storage: Storage, data: bytes, filename: str, *, fmt: str | None = None,
                   mapping: dict | None = None, progress: Callable[[int, int], None] | None = None) -> dict:
    """Import a recording as a run of kind ``imported``; ``fmt`` None detects csv, parquet or ezloophw.
    ``progress(rows_written, rows)`` is called as the samples are written."""
    if len(data) > MAX_BYTES:
        raise DatasetError(f"file larger than {MAX_BYTES // 2**20} MiB")
    if not data:
        raise DatasetError("the file is empty")
    fmt = fmt or detect_format(data, filename)
    if fmt == "ezloophw":
        from smasense.datasets import ezloophw

        if mapping is None:           # the whole rig: every coil and limb, named by the layout
            rows, params, units, layout = ezloophw.parse_whole(data)
            return storage.import_run("imported", {"source": filename, "format": fmt, **params}, rows, units=units,
                                      rig={"kind": "import", "name": "ezloophw logger", "layout": layout.public()},
                                      columns=layout.columns(), progress=progress)
        rows, params, units = ezloophw.parse(data, mapping)
        return storage.import_run("imported", {"source": filename, "format": fmt, **params}, rows, units=units,
                                  rig={"kind": "import", "name": "ezloophw logger",
                                       "layout": ezloophw.one_coil_layout(params["mapping"]["actuator"]).public()},
                                  progress=progress)
    if mapping is not None:
        raise DatasetError(f"a mapping applies to ezloophw files, not to {fmt}")
    cols = parse_parquet(data) if fmt == "parquet" else parse_csv(data)
    rows = to_rows(cols)
    params = {"source": filename, "format": fmt, "columns": sorted(cols)}
    return storage.import_run("imported", params, rows, units=dict(UNITS), progress=progress)
