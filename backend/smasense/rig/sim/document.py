"""A simulator parameters file (``--sim-params``), flat or a twin's (docs/twin.md), checked against one schema.

A flat file is :class:`~smasense.rig.sim.params.SimParams`' fields. A twin's TOML has the tables ``[params]``
(those fields), ``[coupling]`` (:class:`~smasense.rig.sim.kernel.CouplingParams`), ``[drive]`` (the supply
behind the logger's PWM) and ``[identification]`` (how the values were found: free-form, read by people and
``twin check``). Every table is checked whole before anything is built: an unknown key anywhere, a value that
is not a number, NaN, infinity or a number outside its physical range is one line naming the table and the
field (:class:`ParamsFileError`), never a traceback from the simulated rig.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any, NamedTuple

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from smasense.rig.sim.kernel import CouplingParams
from smasense.rig.sim.params import LOGGER_DUTY_MAX, MAX_SUPPLY_V, SimParams

TWIN_TABLES = ("params", "coupling", "drive", "identification")


class ParamsFileError(ValueError):
    """A parameters file that cannot be a rig's: the message names the table and the field."""


class DriveTable(BaseModel):
    """The supply behind the ezloophw logger's PWM: a duty d drives the coil as ``drive_V * sqrt(d)``."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    drive_V: float = Field(..., gt=0.0, le=MAX_SUPPLY_V, description="the supply's voltage, V (SELV: at most 60 V)")
    duty_max: float = Field(LOGGER_DUTY_MAX, gt=0.0, le=1.0, description="the largest duty the recordings used")


class TwinDocument(BaseModel):
    """A twin's TOML, every table typed; ``params`` and ``coupling`` are checked by their own models."""

    model_config = ConfigDict(extra="forbid")
    params: dict[str, Any] = Field(default_factory=dict)
    coupling: dict[str, Any] = Field(default_factory=dict)
    drive: DriveTable | None = None
    identification: dict[str, Any] = Field(default_factory=dict)


class ParamsFile(NamedTuple):
    params: dict[str, Any]          # SimParams' fields as the file gives them (checked)
    coupling: dict[str, Any] | None  # a twin's [coupling] (checked), None for a flat file
    drive: DriveTable | None
    identification: dict[str, Any]


def _where(table: str | None, exc: ValidationError) -> str:
    err = exc.errors()[0]
    parts = [str(x) for x in err["loc"]]
    if table is None and parts and parts[0] in TWIN_TABLES:     # the twin document's own error: its table first
        table, parts = parts[0], parts[1:]
    loc = ".".join(parts)
    field = f"[{table}] {loc}" if table and loc else f"[{table}]" if table else loc or "file"
    got = err.get("input")
    shown = "" if isinstance(got, dict) or got is None else f" (got {got!r})"
    return f"{field}: {err['msg']}{shown}"


def is_twin(doc: dict) -> bool:
    """A twin's document: it has one of the twin's tables (a flat file has none of these names)."""
    return any(k in doc for k in TWIN_TABLES)


def parse(doc: Any) -> ParamsFile:
    """The file's checked tables: :class:`ParamsFileError` naming the first field that cannot be a rig's."""
    if not isinstance(doc, dict):
        raise ParamsFileError(f"a parameters file is a table of names and values, not {type(doc).__name__}")
    if not is_twin(doc):
        _check(None, SimParams, doc)
        return ParamsFile(dict(doc), None, None, {})
    try:
        twin = TwinDocument(**doc)
    except ValidationError as exc:
        raise ParamsFileError(_where(None, exc)) from None
    _check("params", SimParams, twin.params)
    if twin.drive is not None:
        V_max = math.sqrt(twin.drive.duty_max) * twin.drive.drive_V
        if V_max > MAX_SUPPLY_V:            # cannot be: drive_V is at most 60 V and duty_max at most 1
            raise ParamsFileError(f"[drive] drive_V: the supply's {V_max:g} V is over {MAX_SUPPLY_V:g} V")
    _check("coupling", CouplingParams, twin.coupling)
    return ParamsFile(twin.params, twin.coupling, twin.drive, twin.identification)


def _check(table: str | None, model, values: dict) -> None:
    try:
        model(**values)
    except ValidationError as exc:
        raise ParamsFileError(_where(table, exc)) from None
    except ValueError as exc:                    # a model validator's own reason (a physical range)
        raise ParamsFileError(f"[{table}] {exc}" if table else str(exc)) from None


def loads(text: str, *, toml: bool = True) -> tuple[dict, ParamsFile]:
    """A parameters file's text (TOML, else JSON) parsed and checked whole: the document, and its tables
    checked (:class:`ParamsFileError` naming the table and the field). The one reader of these files: the
    simulator's parameters (:func:`load_params`), a twin's coupling (``rig.sim.rig.load_coupling``) and the
    twin itself (``twin.files``) are each read from what it returns."""
    doc = tomllib.loads(text) if toml else json.loads(text)
    return doc, parse(doc)


def read(path: str | Path) -> tuple[dict, ParamsFile]:
    """:func:`loads` of the file at ``path`` (TOML by its ``.toml`` suffix, else JSON)."""
    path = Path(path)
    return loads(path.read_bytes().decode(), toml=path.suffix == ".toml")


def load_params(path: str | Path | None = None, **overrides) -> SimParams:
    """Defaults, then a JSON/TOML file's values, then keyword overrides. A twin file (``smasense twin fit``,
    docs/twin.md) gives its ``[params]`` table, and its supply: the output limit is at least the steady voltage
    that heats as the lab's largest duty did, ``drive_V * sqrt(duty_max)`` (``[drive]``; its replay drives a
    duty d as ``drive_V * sqrt(d)``). Not ``drive_V`` itself: that is duty 1, which the lab never used, and a
    thermal calibration stepping to 0.75 of it put 6 A through the twin's coil."""
    values: dict = {}
    if path is not None:
        _, checked = read(path)                        # ParamsFileError (a ValueError) naming the field
        values = dict(checked.params)
        if checked.drive is not None:
            envelope = checked.drive.drive_V * math.sqrt(checked.drive.duty_max)
            values["V_max_V"] = max(float(values.get("V_max_V", SimParams().V_max_V)), envelope)
    values.update(overrides)
    return SimParams(**values)
