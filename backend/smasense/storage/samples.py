"""A run's samples, stored in one of two layouts behind one interface (:class:`SampleStore`).

* :class:`RowTable`: the one-coil contract (:data:`smasense.columns.COLUMNS`), one SQL row per sample in
  ``samples``, each column its own SQL column (a run record without ``columns``).
* :class:`BlockTable`: a run with its own columns (several actuators or limbs, an import's), its samples
  as float64 blocks in ``sample_blocks``, consecutive indices each (the recorder writes one block per batch,
  an import one per :data:`BLOCK_ROWS`).

:func:`store_for` gives a run's store from the columns its record keeps; :class:`smasense.storage.Storage`
reads and writes every run through it and never asks which layout it is.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Iterator, Protocol

import numpy as np
from sqlalchemy import func, insert, select
from sqlalchemy.engine import Engine

from smasense.columns import COLUMNS, Sample
from smasense.storage.tables import BLOCK_TABLE, SAMPLE_TABLE

FETCH_ROWS = 1000        # samples read per block: the interpreter is free for the control loop between blocks
BLOCK_ROWS = 10_000      # an imported run's samples per stored block (the recorder writes one per batch)


def sample_table(rows: list[Sample], names) -> np.ndarray:
    """Samples as a float64 table: ``out[k, j]`` is row k's ``names[j]``, NaN where it is None."""
    return np.array([[np.nan if (v := r.get(c)) is None else v for c in names] for r in rows],
                    dtype="<f8").reshape(len(rows), len(names))


def _clean(value: Any) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


class SampleStore(Protocol):
    """What a layout does for one run (``conn``: a connection or session inside the caller's transaction)."""

    columns: tuple[str, ...]

    def count(self, conn, run_id: int) -> int: ...

    def insert(self, conn, run_id: int, items: list[tuple[int, Sample]]) -> None:
        """Rows ``(idx, sample)`` in index order."""

    def insert_table(self, conn, run_id: int, names: list[str], data: np.ndarray,
                     progress: Callable[[int, int], None] | None) -> None:
        """A whole table (``data[k, j]``: row k's ``names[j]``, NaN empty); ``progress(written, rows)``."""

    def iter(self, engine: Engine, run_id: int, chunk: int) -> Iterator[Sample]: ...

    def array(self, engine: Engine, run_id: int) -> np.ndarray:
        """Every sample as ``(n, len(columns))`` float64, NaN for missing, in index order."""


class RowTable:
    """The one-coil contract: a SQL column per sample column."""

    columns = COLUMNS

    def count(self, conn, run_id: int) -> int:
        return int(conn.scalar(select(func.count()).select_from(SAMPLE_TABLE)
                               .where(SAMPLE_TABLE.c.run_id == run_id)) or 0)

    def insert(self, conn, run_id: int, items: list[tuple[int, Sample]]) -> None:
        conn.execute(insert(SAMPLE_TABLE), [{"run_id": run_id, "idx": idx, **{c: _clean(s.get(c)) for c in COLUMNS}}
                                            for idx, s in items])

    def insert_table(self, conn, run_id, names, data, progress) -> None:
        where = {c: j for j, c in enumerate(names)}
        known = [(c, where[c]) for c in COLUMNS if c in where]
        n = int(data.shape[0])
        for start in range(0, n, 5000):
            part = data[start:start + 5000]
            conn.execute(insert(SAMPLE_TABLE), [{"run_id": run_id, "idx": start + k, **dict.fromkeys(COLUMNS),
                                                 **{c: _clean(values[j]) for c, j in known}}
                                                for k, values in enumerate(part.tolist())])
            if progress:
                progress(min(start + 5000, n), n)

    def iter(self, engine, run_id, chunk) -> Iterator[Sample]:
        cols = [SAMPLE_TABLE.c[c] for c in COLUMNS]
        last = -1
        while True:
            with engine.connect() as conn:
                rows = conn.execute(select(SAMPLE_TABLE.c.idx, *cols)
                                    .where(SAMPLE_TABLE.c.run_id == run_id, SAMPLE_TABLE.c.idx > last)
                                    .order_by(SAMPLE_TABLE.c.idx).limit(chunk)).all()
            if not rows:
                return
            for row in rows:
                yield dict(zip(COLUMNS, row[1:]))
            last = rows[-1][0]

    def array(self, engine, run_id) -> np.ndarray:
        cols = [SAMPLE_TABLE.c[c] for c in COLUMNS]
        blocks = []
        with engine.connect() as conn:
            result = conn.execution_options(stream_results=True).execute(
                select(*cols).where(SAMPLE_TABLE.c.run_id == run_id).order_by(SAMPLE_TABLE.c.idx))
            # in blocks: converting all rows at once held the interpreter for 330 ms on a 4-hour run,
            # and the control loop waited that long for its tick (bench/README.md)
            for part in result.partitions(FETCH_ROWS):
                blocks.append(np.array(part, dtype=float).reshape(len(part), len(COLUMNS)))   # None -> nan
        return np.concatenate(blocks) if blocks else np.zeros((0, len(COLUMNS)))


class BlockTable:
    """A run's own columns: float64 blocks of consecutive samples."""

    def __init__(self, columns: tuple[str, ...]) -> None:
        self.columns = columns

    def count(self, conn, run_id: int) -> int:
        return int(conn.scalar(select(func.coalesce(func.sum(BLOCK_TABLE.c.n_rows), 0))
                               .where(BLOCK_TABLE.c.run_id == run_id)) or 0)

    def _write(self, conn, run_id: int, first_idx: int, block: np.ndarray) -> None:
        block[~np.isfinite(block)] = np.nan
        conn.execute(insert(BLOCK_TABLE), {"run_id": run_id, "first_idx": first_idx, "n_rows": len(block),
                                           "data": block.tobytes()})

    def insert(self, conn, run_id: int, items: list[tuple[int, Sample]]) -> None:
        first = items[0][0]
        if items[-1][0] - first != len(items) - 1:
            raise ValueError(f"run {run_id}: a block needs consecutive sample indices")
        self._write(conn, run_id, first, sample_table([s for _, s in items], self.columns))

    def insert_table(self, conn, run_id, names, data, progress) -> None:
        where = {c: j for j, c in enumerate(names)}
        pick = [where.get(c) for c in self.columns]
        n = int(data.shape[0])
        for start in range(0, n, BLOCK_ROWS):
            part = data[start:start + BLOCK_ROWS]
            block = np.full((len(part), len(self.columns)), np.nan, dtype="<f8")
            for j, k in enumerate(pick):
                if k is not None:
                    block[:, j] = part[:, k]
            self._write(conn, run_id, start, block)
            if progress:
                progress(min(start + BLOCK_ROWS, n), n)

    def iter(self, engine, run_id, chunk) -> Iterator[Sample]:
        last = -1
        while True:
            with engine.connect() as conn:
                block = conn.execute(select(BLOCK_TABLE.c.first_idx, BLOCK_TABLE.c.n_rows, BLOCK_TABLE.c.data)
                                     .where(BLOCK_TABLE.c.run_id == run_id, BLOCK_TABLE.c.first_idx > last)
                                     .order_by(BLOCK_TABLE.c.first_idx).limit(1)).first()
            if block is None:
                return
            first, n, data = block
            a = np.frombuffer(data, dtype="<f8").reshape(n, len(self.columns))
            for row in a.tolist():
                yield {c: (v if v == v else None) for c, v in zip(self.columns, row)}
            last = first

    def array(self, engine, run_id) -> np.ndarray:
        parts = []
        with engine.connect() as conn:
            result = conn.execution_options(stream_results=True).execute(
                select(BLOCK_TABLE.c.n_rows, BLOCK_TABLE.c.data).where(BLOCK_TABLE.c.run_id == run_id)
                .order_by(BLOCK_TABLE.c.first_idx))
            for n, data in result:
                parts.append(np.frombuffer(data, dtype="<f8").reshape(n, len(self.columns)))
        return np.concatenate(parts) if parts else np.zeros((0, len(self.columns)))


ROWS = RowTable()


def store_for(columns) -> SampleStore:
    """The store of a run whose record keeps ``columns`` (None or empty: the one-coil contract)."""
    return BlockTable(tuple(columns)) if columns else ROWS
