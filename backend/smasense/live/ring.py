"""The live session's recent past: a fixed-size ring of every tick's sample, for long live windows.

One row per tick on the session's time axis (seconds since the session started, whatever run was
recording: a run's own ``t`` restarts at 0), with the run's id (NaN outside runs). The loop appends;
requests read a window (``GET /api/stream/history``), decimated by :mod:`smasense.decimate`.
Memory is fixed at start-up: ``capacity`` rows of float64.
"""

from __future__ import annotations

import threading

import numpy as np

from smasense.columns import COLUMNS, Sample


def fields_for(columns: tuple[str, ...]) -> tuple[str, ...]:
    """The ring's fields for a layout's sample columns: session time, run id, then the columns."""
    return ("t", "run_id", *(c for c in columns if c != "t"))


class SampleRing:
    def __init__(self, capacity: int, columns: tuple[str, ...] = COLUMNS) -> None:
        if capacity < 2:
            raise ValueError("capacity must be at least 2 rows")
        self.capacity = capacity
        self.fields = fields_for(columns)
        self._data = np.full((capacity, len(self.fields)), np.nan)
        self._n = 0                      # rows ever appended
        self._lock = threading.Lock()
        self._index = {c: j for j, c in enumerate(self.fields)}

    def append(self, t_session_s: float, run_id: int | None, sample: Sample) -> None:
        row = [t_session_s, np.nan if run_id is None else run_id]
        for c in self.fields[2:]:
            v = sample.get(c)
            row.append(np.nan if v is None else v)
        with self._lock:
            self._data[self._n % self.capacity] = row
            self._n += 1

    def __len__(self) -> int:
        return min(self._n, self.capacity)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every row held, oldest first, one array per field (a copy)."""
        with self._lock:
            n, cap = self._n, self.capacity
            if n <= cap:
                a = self._data[:n].copy()
            else:
                k = n % cap
                a = np.concatenate([self._data[k:], self._data[:k]])
        return {c: a[:, j] for c, j in self._index.items()}
