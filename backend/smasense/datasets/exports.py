"""Sample exports: CSV with exactly the contract's headers, Parquet, JSON."""

from __future__ import annotations

import io
from typing import Iterable, Iterator

from smasense.columns import COLUMNS, Sample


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


def parquet_bytes(samples: Iterable[Sample], columns: tuple[str, ...] = COLUMNS, metadata: dict | None = None) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = list(samples)
    table = pa.table({c: pa.array([r.get(c) for r in rows], type=pa.float64()) for c in columns})
    if metadata:
        table = table.replace_schema_metadata({k: str(v) for k, v in metadata.items()})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()


def write_samples(samples: list[Sample], path, columns: tuple[str, ...] = COLUMNS) -> None:
    """Write samples to ``path`` as CSV or Parquet, by its suffix."""
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".parquet":
        path.write_bytes(parquet_bytes(samples, columns))
    else:
        with open(path, "w", newline="") as f:
            for chunk in csv_lines(samples, columns):
                f.write(chunk)
