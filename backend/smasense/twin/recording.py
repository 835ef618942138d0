"""A recording of the group's two-limb rig, as the twin replays it: the command each coil received
(PWM duty), the thermocouples and the limbs' angles, on the recording's own clock.

Read from an ezloophw logger file (:mod:`smasense.datasets.ezloophw`, the whole rig). The twin's
conventions differ from the logger's in two ways, both fixed here and stated in docs/twin.md:

- **Sign of the angle.** On the logger's camera a ``fwd`` coil bends its limb toward negative angles;
  in the twin the ``fwd`` coil is on side +1. The twin's angle is ``-(theta - theta_rest)``.
- **Rest angle.** The tag chain is not straight at rest (limb 0 rests near -23 deg). Each limb's rest
  angle is the median of its angle before the file's first command (a file whose first frames come
  after it: its first frame): an offset of the camera, not a parameter of the rig, so it is measured
  per file and never fitted.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smasense.datasets import ezloophw
from smasense.errors import DatasetError
from smasense.layout import two_limbs

COILS = tuple(a.name for a in two_limbs().actuators)
LIMBS = tuple(limb.name for limb in two_limbs().limbs)


@dataclass(frozen=True)
class Recording:
    name: str                       # the file's name
    sha256: str                     # of the file's bytes (the identification's provenance)
    t: np.ndarray                   # s from the first row
    duty: dict[str, np.ndarray]     # per coil, 0..1, applied from its row to the next
    T: dict[str, np.ndarray]        # per coil, its thermocouple, degC (NaN: none)
    theta: dict[str, np.ndarray]    # per limb, the twin's sign, deg from the file's rest angle (NaN: no frame)
    theta_rest: dict[str, float]    # per limb, the logger's angle at rest, deg (what ``theta`` is measured from)

    @property
    def T_start(self) -> dict[str, float]:
        """Each coil's first thermocouple reading."""
        return {c: float(v[np.isfinite(v)][0]) for c, v in self.T.items()}

    @property
    def T_amb_C(self) -> float:
        """The room: the coldest coil's first reading (the coils a file starts warm are warmer than the room)."""
        return min(self.T_start.values())

    def driven(self) -> list[str]:
        """The coils this recording heats."""
        return [c for c, d in self.duty.items() if np.nanmax(d) > 0]


def load(path: str | Path) -> Recording:
    """The recording in ``path`` (an ezloophw file of the two-limb rig); DatasetError if it is not one."""
    path = Path(path)
    data = path.read_bytes()
    if not ezloophw.looks_like(data):
        raise DatasetError(f"{path.name}: not an ezloophw logger file")
    names, values, _params, _units, _layout = ezloophw.parse_whole_table(data)
    return of_columns(path.name, hashlib.sha256(data).hexdigest(), {n: values[:, i] for i, n in enumerate(names)})


def from_run(storage, run_id: int) -> Recording:
    """A stored run of the two-limb rig (an ezloophw file imported whole, or a run recorded on the rig), by
    its columns ``u.<coil>`` (duty), ``T.<coil>`` and ``theta.<limb>``. Its hash is of those columns' values."""
    from smasense.errors import ParamError

    run = storage.get_run(run_id)                  # RunNotFound -> 404
    arrays = storage.sample_arrays(run_id)
    needed = ["t", *(f"{b}.{c}" for c in COILS for b in ("u", "T")), *(f"theta.{limb}" for limb in LIMBS)]
    missing = [c for c in needed if c not in arrays]
    if missing:
        raise ParamError("run_ids", f"run {run_id} is not of the two-limb rig: it has no {missing[0]}")
    units = run.get("units") or {}
    if any(units.get(f"u.{c}") not in ("duty", None) for c in COILS):
        raise ParamError("run_ids", f"run {run_id}'s commands are not PWM duty (the twin's input is the logger's duty)")
    h = hashlib.sha256()
    for c in needed:
        h.update(np.ascontiguousarray(arrays[c], dtype=np.float64).tobytes())
    return of_columns(f"run {run_id}", h.hexdigest(), arrays)


def of_columns(name: str, sha256: str, col: dict[str, np.ndarray]) -> Recording:
    """A recording from the layout's columns (the logger's convention for the angle)."""
    t = np.asarray(col["t"], dtype=float)
    if len(t) < 10:
        raise DatasetError(f"{name}: {len(t)} rows; the twin needs at least 10")
    duty = {c: np.nan_to_num(col[f"u.{c}"], nan=0.0) for c in COILS}
    if any(np.any((d < 0) | (d > 1)) for d in duty.values()):
        raise DatasetError(f"{name}: a duty outside 0..1")
    on = np.flatnonzero(np.any(np.stack(list(duty.values())) > 0, axis=0))
    first = int(on[0]) if len(on) else len(t)
    theta, rest = {}, {}
    for limb in LIMBS:
        th = np.asarray(col[f"theta.{limb}"], dtype=float)
        seen = th[np.isfinite(th)]
        if not len(seen):
            raise DatasetError(f"{name}: {limb} has no camera frame")
        before = th[:first][np.isfinite(th[:first])]
        rest[limb] = float(np.median(before)) if len(before) else float(seen[0])
        theta[limb] = -(th - rest[limb])
    T = {c: np.asarray(col[f"T.{c}"], dtype=float) for c in COILS}
    if any(not np.isfinite(v).any() for v in T.values()):
        raise DatasetError(f"{name}: a coil without any thermocouple reading")
    return Recording(name, sha256, t, duty, T, theta, rest)
