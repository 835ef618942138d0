"""A run as a MATLAB v5 ``.mat`` file (``scipy.io.savemat``), for labs whose analysis is in MATLAB.

The file holds one variable, ``smasense_run``, a struct with

- one field per column: an n x 1 double column vector, NaN where a value is missing;
- ``units``: a struct with the same field names, each the column's unit as a char array;
- ``columns`` and ``fields``: cell arrays (1 x m) of the column names and their field names, in the
  same order, so a script can map either way;
- ``annotations``: a struct of ``t``, ``t_end`` (double, NaN for a point) and ``kind``, ``text``
  (cell arrays of char), one entry per annotation;
- ``meta``: the run's ``id``, ``kind``, ``status``, ``started_at``, ``end_reason``, and its
  parameters, rig description, thermal model and estimator as JSON text (``params_json``, ...).

Field names (the rule, :func:`field_name`): MATLAB names are a letter followed by letters, digits
and underscores, at most 63 characters. A layout's ``<column>.<name>`` becomes
``<column>__<name>`` (the dot as a double underscore: ``T.limb0_fwd`` is ``T__limb0_fwd``, and
splitting at the first ``__`` gives both parts back, since no bare column has one); any other
character becomes ``_``; a name that does not start with a letter gets an ``x`` in front. Two
columns that would share a field, or a field longer than 63 characters, are refused by name.

Memory: the columns are read from the sample iterator into packed arrays (8 bytes a value) and
``savemat`` writes them in one go: about 16 columns x 8 B = 128 B a sample, 220 MB for 24 hours at
20 Hz. So a ``.mat`` export is bounded twice: at most ``limits.MAX_MAT_CELLS`` samples x columns
(refused by name beyond, before a sample is read: use MCAP or Parquet, which stream), and at most
``limits.MAT_BUILDS_AT_ONCE`` built at once in this process, the others waiting their turn (a 503 after
``limits.MAT_WAIT_S``): four concurrent exports of a long run cost the memory of one, not four.
"""

from __future__ import annotations

import json
import re
import threading
from array import array
from typing import IO, Iterable

import numpy as np

from smasense import limits
from smasense.columns import Sample
from smasense.datasets.run_export import RunExport
from smasense.errors import Busy, ParamError

VARIABLE = "smasense_run"
MAX_NAME = 63                   # MATLAB's namelengthmax
RESERVED = ("units", "columns", "fields", "annotations", "meta")
_BUILDING = threading.BoundedSemaphore(limits.MAT_BUILDS_AT_ONCE)


def _too_large(n: int, columns: int) -> ParamError:
    return ParamError("format", f"{n} samples x {columns} columns: a .mat export holds at most "
                                f"{limits.MAX_MAT_CELLS} values in memory; ask for t0/t1 or max_points, or for "
                                f"mcap or parquet, which stream any length")


def field_name(column: str) -> str:
    """The MATLAB field name for a column (the module's rule): ``T.limb0_fwd`` -> ``T__limb0_fwd``."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", column.replace(".", "__"))
    if not name or not name[0].isalpha():
        name = "x" + name
    if len(name) > MAX_NAME:
        raise ParamError("format", f"column {column!r} makes a MATLAB field of {len(name)} characters "
                                   f"(at most {MAX_NAME})")
    return name


def field_names(columns: tuple[str, ...]) -> list[str]:
    names: dict[str, str] = {}
    for c in columns:
        f = field_name(c)
        if f in names or f in RESERVED:
            other = names.get(f, "the struct's own field")
            raise ParamError("format", f"columns {other!r} and {c!r} both make the MATLAB field {f!r}")
        names[f] = c
    return list(names)


def _cell(items: list[str]) -> np.ndarray:
    out = np.empty((1, len(items)), dtype=object)
    for k, s in enumerate(items):
        out[0, k] = s
    return out


def write_mat(export: RunExport, out: IO[bytes], samples: Iterable[Sample] | None = None) -> int:
    """Write ``export`` (or ``samples`` in place of its own: a window) to the binary file ``out``;
    returns the number of samples."""
    columns = export.columns
    fields = field_names(columns)
    cap = limits.MAX_MAT_CELLS // max(1, len(columns))
    if samples is None and (export.run.get("n_samples") or 0) > cap:
        raise _too_large(export.run["n_samples"], len(columns))
    if not _BUILDING.acquire(timeout=limits.MAT_WAIT_S):
        raise Busy(f"{limits.MAT_BUILDS_AT_ONCE} .mat export(s) are being built; try again, or ask for mcap or parquet")
    try:
        return _write(export, out, samples, columns, fields, cap)
    finally:
        _BUILDING.release()


def _write(export: RunExport, out: IO[bytes], samples, columns, fields, cap: int) -> int:
    from scipy.io import savemat

    packed = {c: array("d") for c in columns}
    nan = float("nan")
    n = 0
    for s in export.samples if samples is None else samples:
        if n >= cap:
            raise _too_large(n + 1, len(columns))
        for c in columns:
            v = s.get(c)
            packed[c].append(nan if v is None else float(v))
        n += 1
    struct: dict = {f: np.frombuffer(packed[c], dtype=float).reshape(n, 1) for f, c in zip(fields, columns)}
    struct["units"] = {f: export.units.get(c, "") for f, c in zip(fields, columns)}
    struct["columns"] = _cell(list(columns))
    struct["fields"] = _cell(fields)
    notes = export.annotations
    struct["annotations"] = {
        "t": np.array([[a["t"]] for a in notes], dtype=float).reshape(len(notes), 1),
        "t_end": np.array([[nan if a.get("t_end") is None else a["t_end"]] for a in notes], dtype=float).reshape(
            len(notes), 1
        ),
        "kind": _cell([a["kind"] for a in notes]),
        "text": _cell([a["text"] for a in notes]),
    }
    run = export.run
    struct["meta"] = {"id": float(run["id"]), "kind": run["kind"], "status": run["status"],
                      "started_at": run.get("started_at") or "", "end_reason": run.get("end_reason") or "",
                      "params_json": json.dumps(run.get("params") or {}), "rig_json": json.dumps(run.get("rig") or {}),
                      "thermal_model_json": json.dumps(run.get("thermal_model")),
                      "estimator_json": json.dumps(run.get("estimator"))}
    savemat(out, {VARIABLE: struct}, format="5", long_field_names=True, do_compression=True, oned_as="column")
    return n
