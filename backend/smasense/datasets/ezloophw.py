"""Importer for the ezloophw-py logger files of SMA soft-limb rigs (two header lines, then a table).

Line 1: ``ezloophw-py logger started on:,<date>``; line 2: ``ctrl_params:,{python dict literal}``;
line 3: column names; then one row per control period. Without a mapping the whole rig imports as one
run (:func:`parse_whole`: four coils, two limbs, columns named by the layout). A mapping picks one
actuator, as a one-coil run:

- ``actuator`` (e.g. ``"limb0_rev"``): its ``pwm_duty_<actuator>`` column becomes ``u`` and the matching
  ``unconstrained_pwm_duty_lim<k>_<dir>`` column ``u_nom``, both in units of PWM duty (0-1), not volts;
- ``temperature``: the thermocouple column that becomes ``T`` (degC);
- ``tags``: the ordered AprilTag ids along the limb; ``theta`` is the angle from the first link
  (first two tags) to the last link (last two tags), in degrees, positive when the last link is
  turned counter-clockwise from the first as the image is viewed (pixel x right, y down), times
  ``theta_sign``. A tag reported at (0, 0) was not detected: that row's ``theta`` is empty.

``t`` comes from the millisecond timestamp, relative to the first row.
"""

from __future__ import annotations

import ast
import csv
import math
import re
from array import array
from dataclasses import dataclass

import numpy as np

from smasense.columns import COLUMNS, UNITS
from smasense.errors import DatasetError
from smasense.geometry import GROUP_CHAIN, chain_angle_deg
from smasense.layout import Actuator, Layout, Limb, split_column, two_limbs
from smasense.limits import MAX_HEADER_LINE_BYTES
from smasense.limits import MAX_UPLOAD_ROWS as MAX_ROWS

# the group's two-limb rig (docs/real-data.md): the thermocouple each coil heats, the
# tags along each limb (the halves of its one camera's chain, GROUP_CHAIN: 101-109, the base 105 shared),
# and which coil each recording moves (the files that have motion)
COIL_THERMOCOUPLES = {"limb0_rev": "MCPtemp_0", "limb0_fwd": "MCPtemp_1", "limb1_fwd": "MCPtemp_2",
                      "limb1_rev": "MCPtemp_3"}
LIMB_TAGS = {limb: list(tags) for limb, tags in GROUP_CHAIN.segments().items()}
RECORDINGS = {"2023-4-5_103045": "limb0_rev", "2023-4-5_103831": "limb0_fwd", "2023-4-5_105056": "limb1_fwd"}


def group_rig_mapping(actuator: str) -> dict:
    """The import mapping of one coil of the group's rig."""
    return {"actuator": actuator, "temperature": COIL_THERMOCOUPLES[actuator], "tags": LIMB_TAGS[actuator[:5]]}


MAGIC = "ezloophw-py logger started on:"
TIMESTAMP = "Timestamp (millisec since midnight today)"


def looks_like(data: bytes) -> bool:
    return data.lstrip()[:len(MAGIC)].decode("utf-8", "replace") == MAGIC


@dataclass(frozen=True)
class Mapping:
    actuator: str
    temperature: str
    tags: tuple[int, ...]
    theta_sign: int = 1

    @classmethod
    def parse(cls, raw: dict | None) -> "Mapping":
        if not isinstance(raw, dict):
            raise DatasetError("an ezloophw file needs a mapping: {\"actuator\": \"limb0_rev\", "
                               "\"temperature\": \"MCPtemp_0\", \"tags\": [101, 102, 103, 104, 105]}")
        unknown = set(raw) - {"actuator", "temperature", "tags", "theta_sign"}
        if unknown:
            raise DatasetError(f"mapping: unknown keys {sorted(unknown)}")
        try:
            tags = tuple(_integer(t, "mapping.tags") for t in raw["tags"])
            m = cls(str(raw["actuator"]), str(raw["temperature"]), tags,
                    _integer(raw.get("theta_sign", 1), "mapping.theta_sign"))
        except (KeyError, TypeError) as exc:
            raise DatasetError(f"mapping: needs actuator, temperature and a list of integer tags ({exc})") from None
        if len(tags) > 64:
            raise DatasetError(f"mapping.tags: {len(tags)} tags; a limb's chain has at most 64")
        if len(tags) < 3 or len(set(tags)) != len(tags):
            raise DatasetError("mapping.tags: give at least three distinct tag ids, in order along the limb")
        if m.theta_sign not in (1, -1):
            raise DatasetError("mapping.theta_sign must be 1 or -1")
        return m


def _integer(value, field: str) -> int:
    """A JSON integer, as a mapping's tags and sign must be (1e400 parses to infinity, 101.5 is no tag)."""
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and math.isfinite(value) and value.is_integer():
            return int(value)
        raise DatasetError(f"{field}: {value!r} is not an integer")
    if abs(value) > 2**31:
        raise DatasetError(f"{field}: {value} is out of range")
    return value


PLAUSIBLE_T_C = (-40.0, 400.0)      # a thermocouple on an SMA coil reads within this, or it is not one
DAY_MS = 86_400_000.0               # the logger's timestamp counts from midnight: it wraps to 0 once a day


def _actuator_columns(actuator: str) -> tuple[str, str]:
    m = re.fullmatch(r"limb(\d+)_(fwd|rev)", actuator)
    if not m:
        raise DatasetError(f"mapping.actuator {actuator!r}: expected limb<k>_fwd or limb<k>_rev")
    # the logger spells the nominal column 'lim<k>' (sic)
    return f"pwm_duty_{actuator}", f"unconstrained_pwm_duty_lim{m.group(1)}_{m.group(2)}"


@dataclass
class _File:
    started: str
    ctrl: dict
    header: list[str]
    lines: list[str]
    max_rows: int = MAX_ROWS

    @property
    def available(self) -> dict:
        h = self.header
        return {"actuators": sorted(c.removeprefix("pwm_duty_") for c in h if c.startswith("pwm_duty_")),
                "temperatures": [c for c in h if c.startswith("MCPtemp_")],
                "tags": sorted({int(c.rsplit("_", 1)[1]) for c in h if c.startswith("tagid_x_")})}

    def rows(self, needed: list[str]):
        """``(t, values)`` per data row for the ``needed`` columns: numbers, finite, time increasing."""
        missing = [c for c in needed if c not in self.header]
        if missing:
            raise DatasetError(
                f"this file does not have the columns {missing[:6]}{' ...' if len(missing) > 6 else ''}; "
                f"available: {self.available}"
            )
        idx = {c: self.header.index(c) for c in needed}
        t0 = t_last = None
        wraps, ms_last, n = 0.0, None, 0
        for lineno, row in enumerate(_csv_rows(self.lines), start=4):
            if not row or all(not c.strip() for c in row):
                continue
            n += 1
            if n > self.max_rows:
                raise DatasetError(f"more than {self.max_rows} rows")
            if len(row) != len(self.header):
                raise DatasetError(f"line {lineno}: {len(row)} fields, the header has {len(self.header)} "
                                   "(truncated or garbled?)")
            try:
                values = {c: float(row[i]) for c, i in idx.items()}
            except ValueError:
                bad = next(c for c, i in idx.items() if not _is_number(row[i]))
                raise DatasetError(f"line {lineno}, column {bad!r}: {row[idx[bad]][:40]!r} is not a number") from None
            if not all(math.isfinite(v) for v in values.values()):
                raise DatasetError(f"line {lineno}: a value is not finite")
            ms = values[TIMESTAMP]
            if not 0.0 <= ms < DAY_MS:      # milliseconds since midnight: a day's worth, never negative
                raise DatasetError(f"line {lineno}: timestamp {ms:.0f} ms is not a time of day (the logger counts "
                                   f"0..{DAY_MS:.0f} ms from midnight)")
            if ms_last is not None and ms < ms_last - DAY_MS / 2:     # past midnight: the clock wrapped
                wraps += DAY_MS
            ms_last = ms
            ms += wraps
            t0 = ms if t0 is None else t0
            t = (ms - t0) / 1000.0
            if t_last is not None and t <= t_last:
                raise DatasetError(f"line {lineno}: timestamp {ms:.0f} ms does not increase")
            t_last = t
            yield t, values


BEND = {"limb0": "Bendlabs_0", "limb1": "Bendlabs_1"}     # each limb's Bend Labs sensor, in degrees


def _bend_columns(f: _File, limbs: list[str]) -> tuple[dict[str, str], dict[str, str]]:
    """The Bend Labs columns this file has, by limb, and the ones it has but never logged: a column that
    is exactly zero on every row is a sensor that was not logging (the 2023 files), imported empty, not
    as a limb held straight."""
    present = {limb: BEND[limb] for limb in limbs if BEND.get(limb) in f.header}
    silent = {}
    for limb, col in present.items():
        i = f.header.index(col)
        if all(_is_number(row[i]) and float(row[i]) == 0.0 for row in _csv_rows(f.lines)
               if len(row) == len(f.header)):
            silent[limb] = col
    return {k: v for k, v in present.items() if k not in silent}, silent


def _read(data: bytes, max_rows: int | None = None) -> _File:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"not UTF-8 text (byte {exc.start})") from None
    lines = text.splitlines()
    for k, line in enumerate(lines[:3]):
        if len(line) > MAX_HEADER_LINE_BYTES:
            raise DatasetError(f"line {k + 1}: {len(line)} characters; an ezloophw header line has at most "
                               f"{MAX_HEADER_LINE_BYTES} (is this a logger file?)")
    if len(lines) < 4:
        raise DatasetError(f"{len(lines)} lines: an ezloophw file has two header lines, column names and data")
    first = next(csv.reader([lines[0]]))
    if first[0].strip() != MAGIC or len(first) < 2:
        raise DatasetError(f"line 1: expected '{MAGIC},<date>'")
    second = lines[1].split(",", 1)
    if second[0].strip() != "ctrl_params:" or len(second) < 2:
        raise DatasetError("line 2: expected 'ctrl_params:,{...}'")
    try:
        ctrl = ast.literal_eval(second[1].strip())
        if not isinstance(ctrl, dict):
            raise ValueError("not a dict")
    except (ValueError, SyntaxError) as exc:
        raise DatasetError(f"line 2: ctrl_params is not a Python dict literal ({exc})") from None
    header = [h.strip() for h in next(csv.reader([lines[2]]))]
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise DatasetError(f"line 3: the columns {dup[:6]} appear more than once; which one is meant?")
    del lines[:3]
    return _File(first[1].strip(), ctrl, header, lines, MAX_ROWS if max_rows is None else max_rows)


def _csv_rows(lines: list[str]):
    """The data lines as CSV rows; a line the csv module cannot read (a field over its 128 KiB limit)
    is a DatasetError naming it."""
    reader = csv.reader(lines)
    while True:
        try:
            yield next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            raise DatasetError(f"line {reader.line_num + 3}: not readable as CSV ({exc})") from None


def _detected(values: dict, tags) -> dict[int, tuple[float, float]]:
    """The centres of ``tags`` the row has (a tag reported at 0, 0 was not detected)."""
    return {tag: xy for tag in tags if (xy := (values[f"tagid_x_{tag}"], values[f"tagid_y_{tag}"])) != (0.0, 0.0)}


def _theta(values: dict, tags: tuple[int, ...], sign: int) -> float | None:
    """The angle from the first link to the last (None when a tag it needs was not detected)."""
    theta = chain_angle_deg(_detected(values, tags), list(tags))
    return None if theta is None else sign * theta


def _ctrl_params(f: _File) -> dict:
    ctrl = f.ctrl
    return {
        "source_format": "ezloophw",
        "logger_started": f.started,
        "ctrl_period_s": (ctrl["ctrl_period"] / 1000.0) if isinstance(ctrl.get("ctrl_period"), (int, float)) else None,
        "ctrl_params": {
            k: (v if isinstance(v, (int, float, str, bool, list, type(None))) else repr(v)) for k, v in ctrl.items()
        },
        "theta_convention": "deg, first to last link, counter-clockwise as viewed positive, times theta_sign",
    }


class _Table:
    """Rows gathered as packed doubles (8 bytes a value, NaN where empty), not as a dict a row: a
    10^6-row log fits the import worker's memory."""

    def __init__(self, names) -> None:
        self.names = list(names)
        self.index = {c: j for j, c in enumerate(self.names)}
        self._blank = [math.nan] * len(self.names)
        self._data = array("d")
        self.n = 0

    def add(self, values: dict) -> None:
        row = self._blank.copy()
        for c, v in values.items():
            if v is not None:
                row[self.index[c]] = v
        self._data.extend(row)
        self.n += 1

    def array(self) -> np.ndarray:
        return np.frombuffer(self._data, dtype="<f8").reshape(self.n, len(self.names))

    def column(self, name: str) -> np.ndarray:
        return self.array()[:, self.index[name]]


def _as_rows(names: list[str], values: np.ndarray) -> list[dict]:
    """A table as rows, a dict each, None where a value is empty (NaN)."""
    return [{c: (None if v != v else v) for c, v in zip(names, row)} for row in values.tolist()]


def _enough(table: _Table) -> None:
    if table.n < 2:
        raise DatasetError(f"{table.n} data rows: at least 2 are needed")


def _check_temperatures(column: str, values: np.ndarray) -> None:
    lo, hi = PLAUSIBLE_T_C
    bad = values[np.isfinite(values) & ((values < lo) | (values > hi))]
    if bad.size:
        raise DatasetError(f"column {column!r} reads {bad[0]:.4g}: not a temperature in degC ({lo:g}..{hi:g}); "
                           "map a thermocouple column")


def parse_table(data: bytes, raw_mapping: dict | None, *,
                max_rows: int | None = None) -> tuple[list[str], np.ndarray, dict, dict]:
    """One actuator of the file (``raw_mapping``) in the one-coil contract: the columns, the samples as
    a float64 table (NaN: empty), the run parameters and the units; DatasetError on any problem.
    :func:`parse_whole_table` takes the whole rig."""
    f = _read(data, max_rows)
    if raw_mapping is None:
        raise DatasetError(f"one actuator needs a mapping; this file has actuators {f.available['actuators']}, "
                           f"thermocouples {f.available['temperatures']}, tags {f.available['tags']}")
    mapping = Mapping.parse(raw_mapping)
    if mapping.temperature not in f.available["temperatures"]:
        raise DatasetError(f"mapping.temperature {mapping.temperature[:60]!r} is not one of this file's thermocouple "
                           f"columns {f.available['temperatures']}")
    duty, nominal = _actuator_columns(mapping.actuator)
    limb_name = mapping.actuator.split("_")[0]
    bend, silent = _bend_columns(f, [limb_name])
    needed = [
        TIMESTAMP,
        duty,
        nominal,
        mapping.temperature,
        *(f"tagid_{a}_{t}" for t in mapping.tags for a in ("x", "y")),
        *bend.values(),
    ]
    table = _Table(COLUMNS)
    for t, values in f.rows(needed):
        table.add({"t": t, "u": values[duty], "u_nom": values[nominal], "T": values[mapping.temperature],
                   "theta": _theta(values, mapping.tags, mapping.theta_sign),
                   "bend": mapping.theta_sign * values[bend[limb_name]] if limb_name in bend else None})
    _enough(table)
    _check_temperatures(mapping.temperature, table.column("T"))
    named = re.fullmatch(r"limb(\d+)_(?:fwd|rev)", mapping.actuator)
    if named is None:                          # the mapping's validator admits only the group's four coils
        raise DatasetError(f"actuator {mapping.actuator!r} is not one of the group's coils")
    limb = int(named.group(1))

    def per_limb(key):
        v = f.ctrl.get(key)
        return v[limb] if isinstance(v, (list, tuple)) and len(v) > limb else v

    params = _ctrl_params(f) | {
        "mapping": {"actuator": mapping.actuator, "temperature": mapping.temperature, "tags": list(mapping.tags),
                    "theta_sign": mapping.theta_sign},
        "gamma": per_limb("supervisor_gamma"), "T_max": per_limb("temp_constraint"),
        "theta_lost_rows": int(np.isnan(table.column("theta")).sum()),
        "bend": {"imported": list(bend.values()), "not_logged": list(silent.values())},
    }
    units = dict(UNITS) | {"u": "duty", "u_nom": "duty"}
    return table.names, table.array(), params, units


def parse(data: bytes, raw_mapping: dict | None, *, max_rows: int | None = None) -> tuple[list[dict], dict, dict]:
    """:func:`parse_table` as rows (a dict each, None where empty)."""
    names, values, params, units = parse_table(data, raw_mapping, max_rows=max_rows)
    return _as_rows(names, values), params, units


def one_coil_layout(actuator: str) -> Layout:
    """The layout of a one-actuator import: that coil on its limb (every column bare)."""
    _actuator_columns(actuator)
    limb = actuator.split("_")[0]
    return Layout((Actuator(actuator, limb, 1 if actuator.endswith("_fwd") else -1),), (Limb(limb, (actuator,)),))


def parse_whole_table(data: bytes, *, max_rows: int | None = None) -> tuple[list[str], np.ndarray, dict, dict, Layout]:
    """The whole group rig of the file (``layout.two_limbs``: four coils, two limbs): the layout's
    columns (``u.limb0_fwd``, ``T.limb1_rev``, ``theta.limb1``...), the samples as a float64 table, the
    run parameters, the units and the layout. Each coil's duty is its ``u`` (nominal: ``u_nom``), its
    thermocouple its ``T``; each limb's ``theta`` is measured from the first link of its own tag chain
    (the tangent at its base) to its last. The files log no voltage or current: ``V``, ``i`` and ``R``
    are empty."""
    f = _read(data, max_rows)
    layout = two_limbs()
    coils = [a.name for a in layout.actuators]
    needed = [
        TIMESTAMP,
        *(c for a in coils for c in _actuator_columns(a)),
        *(COIL_THERMOCOUPLES[a] for a in coils),
        *(f"tagid_{x}_{tag}" for tag in GROUP_CHAIN.tags for x in ("x", "y")),
    ]
    columns = layout.columns()
    bend, silent = _bend_columns(f, list(LIMB_TAGS))
    needed += list(bend.values())
    table = _Table(columns)
    spelled = {a: _actuator_columns(a) for a in coils}
    for t, values in f.rows(needed):
        sample = {"t": t}
        for a in coils:
            duty, nominal = spelled[a]
            sample[f"u.{a}"], sample[f"u_nom.{a}"] = values[duty], values[nominal]
            sample[f"T.{a}"] = values[COIL_THERMOCOUPLES[a]]
        for limb, theta in GROUP_CHAIN.angles(_detected(values, GROUP_CHAIN.tags)).items():   # both, one frame
            sample[f"theta.{limb}"] = theta
        for limb, col in bend.items():
            sample[f"bend.{limb}"] = values[col]
        table.add(sample)
    _enough(table)
    for a in coils:
        _check_temperatures(COIL_THERMOCOUPLES[a], table.column(f"T.{a}"))
    params = _ctrl_params(f) | {
        "mapping": {"layout": "two-limbs", "thermocouples": dict(COIL_THERMOCOUPLES),
                    "tags": {k: list(v) for k, v in LIMB_TAGS.items()}, "theta_sign": 1,
                    "chain": {"tags": list(GROUP_CHAIN.tags), "base": GROUP_CHAIN.base,
                              "limbs": list(GROUP_CHAIN.limbs)}},
        "gamma": f.ctrl.get("supervisor_gamma"), "T_max": f.ctrl.get("temp_constraint"),
        "theta_lost_rows": {limb: int(np.isnan(table.column(f"theta.{limb}")).sum()) for limb in LIMB_TAGS},
        "bend": {"imported": {k: v for k, v in bend.items()}, "not_logged": {k: v for k, v in silent.items()}},
    }
    units = layout.units() | {c: "duty" for c in columns if split_column(c)[0] in ("u", "u_nom")}
    return table.names, table.array(), params, units, layout


def parse_whole(data: bytes, *, max_rows: int | None = None) -> tuple[list[dict], dict, dict, Layout]:
    """:func:`parse_whole_table` as rows (a dict each, None where empty)."""
    names, values, params, units, layout = parse_whole_table(data, max_rows=max_rows)
    return _as_rows(names, values), params, units, layout


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False
