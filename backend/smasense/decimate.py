"""Min/max decimation of sample columns for long windows: peaks survive, the row count is bounded.

The time range is cut into ``max_points // 2`` equal buckets. Each bucket with samples becomes two rows,
at its first and its last sample time; in them, each column's minimum and maximum over the bucket,
in the order they occurred. So a one-sample spike anywhere in a day of data is still in the
answer, at most one bucket width away from where it happened. Pure functions over column arrays.
"""

from __future__ import annotations

import numpy as np


def window(arrays: dict[str, np.ndarray], t0: float | None = None, t1: float | None = None,
           t_key: str = "t") -> dict[str, np.ndarray]:
    """The rows with ``t0 <= t <= t1`` (either bound optional); ``t`` must be non-decreasing."""
    t = arrays[t_key]
    lo = 0 if t0 is None else int(np.searchsorted(t, t0, side="left"))
    hi = len(t) if t1 is None else int(np.searchsorted(t, t1, side="right"))
    return {k: v[lo:hi] for k, v in arrays.items()}


def minmax(arrays: dict[str, np.ndarray], max_points: int, t_key: str = "t") -> dict[str, np.ndarray]:
    """At most ``max_points`` rows (>= 2) keeping every column's extremes per time bucket."""
    if max_points < 2:
        raise ValueError("max_points must be at least 2")
    t = arrays[t_key]
    n = len(t)
    if n <= max_points:
        return arrays
    n_buckets = max_points // 2
    span = t[-1] - t[0]
    b = np.zeros(n, dtype=np.int64) if span <= 0 else np.minimum(((t - t[0]) / span * n_buckets).astype(np.int64),
                                                                  n_buckets - 1)
    starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])       # t is sorted: each bucket is one segment
    ends = np.r_[starts[1:], n]
    lengths = ends - starts
    pos = np.arange(n)
    out = {t_key: np.empty(2 * len(starts))}
    out[t_key][0::2], out[t_key][1::2] = t[starts], t[ends - 1]
    for key, v in arrays.items():
        if key == t_key:
            continue
        v = np.asarray(v, dtype=float)
        nan = np.isnan(v)
        lo_v = np.where(nan, np.inf, v)
        hi_v = np.where(nan, -np.inf, v)
        mins = np.minimum.reduceat(lo_v, starts)
        maxs = np.maximum.reduceat(hi_v, starts)
        first_min = np.minimum.reduceat(np.where(lo_v == np.repeat(mins, lengths), pos, n), starts)
        first_max = np.minimum.reduceat(np.where(hi_v == np.repeat(maxs, lengths), pos, n), starts)
        empty = np.isinf(mins) & (mins > 0)                     # the column has no value in the bucket
        mins[empty] = maxs[empty] = np.nan
        min_first = first_min <= first_max
        col = np.empty(2 * len(starts))
        col[0::2] = np.where(min_first, mins, maxs)
        col[1::2] = np.where(min_first, maxs, mins)
        out[key] = col
    return out


def to_rows(arrays: dict[str, np.ndarray], columns) -> list[dict]:
    """Arrays back to JSON-ready rows (NaN -> None)."""
    n = len(next(iter(arrays.values()))) if arrays else 0
    cols = {c: arrays[c].tolist() for c in columns if c in arrays}
    return [{c: (None if v[k] != v[k] else v[k]) for c, v in cols.items()} for k in range(n)]
