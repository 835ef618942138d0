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
    col = {n: values[:, i] for i, n in enumerate(names)}
    t = col["t"]
    duty = {c: np.nan_to_num(col[f"u.{c}"], nan=0.0) for c in COILS}
    if any(np.any((d < 0) | (d > 1)) for d in duty.values()):
        raise DatasetError(f"{path.name}: a duty outside 0..1")
    on = np.flatnonzero(np.any(np.stack(list(duty.values())) > 0, axis=0))
    first = int(on[0]) if len(on) else len(t)
    theta, rest = {}, {}
    for limb in LIMBS:
        th = col[f"theta.{limb}"]
        seen = th[np.isfinite(th)]
        if not len(seen):
            raise DatasetError(f"{path.name}: {limb} has no camera frame")
        before = th[:first][np.isfinite(th[:first])]
        rest[limb] = float(np.median(before)) if len(before) else float(seen[0])
        theta[limb] = -(th - rest[limb])
    return Recording(path.name, hashlib.sha256(data).hexdigest(), t, duty,
                     {c: col[f"T.{c}"] for c in COILS}, theta, rest)
