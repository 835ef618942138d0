"""The identified twin as a TOML file (docs/twin.md): the simulator parameters it sets, the coupling, the
drive gain, and the identification's record (every fitted value with its uncertainty, bounds and their
source, the residuals per file, the files and their hashes, the code's version).

``[params]`` is what ``--sim-params`` reads (:func:`smasense.rig.sim.document.load_params` takes a twin
file as well as a flat one); :func:`read` gives the whole twin back.
"""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

from smasense.rig.sim import SimParams, document
from smasense.rig.sim.rig import coupling_of
from smasense.tomltext import value
from smasense.twin.identify import FREE, NEAR_BEST, Fit, code_version
from smasense.twin.replay import RIG, Twin


def _table(name: str, values: dict, *, array: bool = False) -> str:
    """A TOML table of ``values`` (None left out); ``array``: one entry of the array of tables ``name``."""
    lines = [f"[[{name}]]" if array else f"[{name}]"]
    lines += [f"{json.dumps(k)} = {value(v)}" for k, v in values.items() if v is not None]
    return "\n".join(lines)


def write(path: str | Path, fit: Fit) -> Path:
    """Write the fitted twin to ``path``."""
    path = Path(path)
    path.write_text(dumps(fit))
    return path


def dumps(fit: Fit, *, datasheet: Twin | None = None) -> str:
    """The fitted twin's TOML."""
    twin = fit.twin()
    base = (datasheet or Twin()).params
    params = {k: v for k, v in twin.params.model_dump().items() if v != getattr(base, k)}
    coupling = {k: v for k, v in twin.coupling.model_dump().items() if v is not None}
    parts = [
        "# The twin of the group's two-limb rig, identified by `smasense twin fit` (docs/twin.md).\n"
        "# [params] is what --sim-params reads; [identification] is how the values were found.",
        _table("params", params),
        _table("coupling", coupling),
        _table("drive", {"drive_V": twin.drive_V, "duty_max": fit.duty_max}),
        _table("identification", {"rig": RIG, "code": code_version(),
                                   "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                                   "method": fit.method, "starts": fit.starts, "evaluations": fit.nfev,
                                   "cost": fit.cost,
                                   "at_bound": fit.at_bound,
                                   "converged_starts": sum(s.converged for s in fit.runs),
                                   "best_starts": len(fit.best_starts), "near_best": NEAR_BEST}),
    ]
    spread = fit.spread()
    for f in FREE:
        lo_hi = spread.get(f.name)
        parts.append(_table(f"identification.values.{json.dumps(f.name)}",
                            {"value": fit.values[f.name], "std": fit.std[f.name], "lo": f.lo, "hi": f.hi,
                             "best_starts_lo": lo_hi[0] if lo_hi else None,
                             "best_starts_hi": lo_hi[1] if lo_hi else None, "source": f.source}))
    for s in fit.runs:
        parts.append(_table("identification.by_start", s.public(), array=True))
    for name, rms in fit.rms.items():
        parts.append(_table(f"identification.residuals.{json.dumps(name)}", rms))
    for file in fit.files:
        parts.append(f"[[identification.files]]\nname = {json.dumps(file['name'])}\n"
                     f"sha256 = {json.dumps(file['sha256'])}")
    return "\n\n".join(parts) + "\n"


def fit_reply(fit: Fit, run_ids: list[int]) -> dict:
    """A fit as ``POST /api/twin/fit``'s job gives it: each value, its uncertainty, the residuals per run, the
    runs (their ids and hashes), and the twin's TOML."""
    return {"values": fit.values, "std": fit.std, "at_bound": fit.at_bound, "residuals": fit.rms,
            "runs": [{"run_id": rid, **f} for rid, f in zip(run_ids, fit.files)],
            "evaluations": fit.nfev, "starts": fit.starts, "by_start": [s.public() for s in fit.runs],
            "best_starts_spread": {k: list(v) for k, v in fit.spread().items()}, "toml": dumps(fit)}


def read(path: str | Path) -> tuple[Twin, dict]:
    """The twin a file holds and its identification record ({} for a flat parameters file)."""
    return loads(Path(path).read_text())


def loads(text: str) -> tuple[Twin, dict]:
    """The twin a TOML text holds and its identification record."""
    doc, checked = document.loads(text)                   # the whole file's schema: ParamsFileError names the field
    if checked.coupling is None:
        return Twin(SimParams(**checked.params)), {}
    base = Twin()
    params = SimParams(**checked.params)
    coupling = coupling_of(doc, RIG) or base.coupling      # as serve and emulate read it for the rig it names
    drive_V = checked.drive.drive_V if checked.drive is not None else base.drive_V
    return Twin(params, coupling, drive_V), checked.identification
