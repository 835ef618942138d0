"""The twin checked by leaving one file out (docs/twin.md): for each recording, the twin fitted on the others
and judged on it, beside the datasheet twin judged on the same file. With one file there is nothing to fit on:
only the datasheet twin is judged (``identified`` None)."""

from __future__ import annotations

import math
from typing import Callable, Iterator

from smasense.twin import identify, replay
from smasense.twin.recording import Recording


def folds(recs: list[Recording], on_fold: Callable[[int, Recording, list[Recording]], None] | None = None,
          **fit_kw) -> Iterator[dict]:
    """Each fold's row as it ends (a stopped check keeps the folds it finished): the file held out, the files
    fitted on, and :func:`identify.metrics` of the datasheet twin and of the twin fitted without the file;
    every NaN as None, so a row is JSON a browser or jq reads. ``on_fold(k, held, train)`` as fold ``k``'s
    fit starts; ``fit_kw`` goes to :func:`identify.fit`."""
    for k, held in enumerate(recs):
        train = recs[:k] + recs[k + 1:]
        if train and on_fold is not None:
            on_fold(k, held, train)
        held_fit = identify.fit(train, **fit_kw) if train else None
        yield finite({"held_out": held.name, "fitted_on": [r.name for r in train],
                      "datasheet": identify.metrics(held, replay.Twin()),
                      "identified": identify.metrics(held, held_fit.twin()) if held_fit else None})


def finite(value):
    """``value`` with every NaN or infinity as None: JSON has no NaN (jq and a browser refuse the file)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value
