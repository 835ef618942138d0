"""Importer for the ezloophw-py logger files of SMA soft-limb rigs (two header lines, then a table).

Line 1: ``ezloophw-py logger started on:,<date>``; line 2: ``ctrl_params:,{python dict literal}``;
line 3: column names; then one row per control period. The user's mapping picks one actuator:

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
import io
import math
import re
from dataclasses import dataclass

from smasense.columns import COLUMNS, UNITS
from smasense.errors import DatasetError
from smasense.geometry import link_angle_deg

# the group's two-limb rig (../shared/data/ezloophw/README.md): the thermocouple each coil heats, the
# tags along each limb, and which coil each recording moves (the files that have motion)
COIL_THERMOCOUPLES = {"limb0_rev": "MCPtemp_0", "limb0_fwd": "MCPtemp_1", "limb1_fwd": "MCPtemp_2",
                      "limb1_rev": "MCPtemp_3"}
LIMB_TAGS = {"limb0": [101, 102, 103, 104, 105], "limb1": [105, 106, 107, 108, 109]}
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
            tags = tuple(int(t) for t in raw["tags"])
            m = cls(str(raw["actuator"]), str(raw["temperature"]), tags, int(raw.get("theta_sign", 1)))
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"mapping: needs actuator, temperature and a list of integer tags ({exc})") from None
        if len(tags) < 3 or len(set(tags)) != len(tags):
            raise DatasetError("mapping.tags: give at least three distinct tag ids, in order along the limb")
        if m.theta_sign not in (1, -1):
            raise DatasetError("mapping.theta_sign must be 1 or -1")
        return m


def _actuator_columns(actuator: str) -> tuple[str, str]:
    m = re.fullmatch(r"limb(\d+)_(fwd|rev)", actuator)
    if not m:
        raise DatasetError(f"mapping.actuator {actuator!r}: expected limb<k>_fwd or limb<k>_rev")
    # the logger spells the nominal column 'lim<k>' (sic)
    return f"pwm_duty_{actuator}", f"unconstrained_pwm_duty_lim{m.group(1)}_{m.group(2)}"


def parse(data: bytes, raw_mapping: dict | None) -> tuple[list[dict], dict, dict]:
    """Rows in the sample contract, the run parameters, and the units; DatasetError on any problem."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"not UTF-8 text (byte {exc.start})") from None
    lines = text.splitlines()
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
    available = {
        "actuators": sorted(h.removeprefix("pwm_duty_") for h in header if h.startswith("pwm_duty_")),
        "temperatures": [h for h in header if h.startswith("MCPtemp_")],
        "tags": sorted({int(h.rsplit("_", 1)[1]) for h in header if h.startswith("tagid_x_")}),
    }
    mapping = Mapping.parse(raw_mapping) if raw_mapping is not None else None
    if mapping is None:
        raise DatasetError(f"an ezloophw file needs a mapping; this file has actuators {available['actuators']}, "
                           f"thermocouples {available['temperatures']}, tags {available['tags']}")
    duty, nominal = _actuator_columns(mapping.actuator)
    needed = [TIMESTAMP, duty, nominal, mapping.temperature]
    needed += [f"tagid_{a}_{t}" for t in mapping.tags for a in ("x", "y")]
    missing = [c for c in needed if c not in header]
    if missing:
        raise DatasetError(f"mapping names columns this file does not have: {missing[:6]}"
                           f"{' ...' if len(missing) > 6 else ''}; available: {available}")
    idx = {c: header.index(c) for c in needed}
    first_tags, last_tags = mapping.tags[:2], mapping.tags[-2:]
    rows: list[dict] = []
    t0 = None
    lost = 0
    for lineno, row in enumerate(csv.reader(io.StringIO("\n".join(lines[3:]))), start=4):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise DatasetError(f"line {lineno}: {len(row)} fields, the header has {len(header)} (truncated or garbled?)")
        try:
            values = {c: float(row[i]) for c, i in idx.items()}
        except ValueError:
            bad = next(c for c, i in idx.items() if not _is_number(row[i]))
            raise DatasetError(f"line {lineno}, column {bad!r}: {row[idx[bad]][:40]!r} is not a number") from None
        if not all(math.isfinite(v) for v in values.values()):
            raise DatasetError(f"line {lineno}: a value is not finite")
        ms = values[TIMESTAMP]
        t0 = ms if t0 is None else t0
        t = (ms - t0) / 1000.0
        if rows and t <= rows[-1]["t"]:
            raise DatasetError(f"line {lineno}: timestamp {ms:.0f} ms does not increase")
        pts = {tag: (values[f"tagid_x_{tag}"], values[f"tagid_y_{tag}"]) for tag in (*first_tags, *last_tags)}
        if any(p == (0.0, 0.0) for p in pts.values()):
            theta = None
            lost += 1
        else:
            theta = mapping.theta_sign * link_angle_deg(pts[first_tags[0]], pts[first_tags[1]],
                                                        pts[last_tags[0]], pts[last_tags[1]])
        sample = dict.fromkeys(COLUMNS)
        sample.update(t=t, u=values[duty], u_nom=values[nominal], T=values[mapping.temperature], theta=theta)
        rows.append(sample)
    if len(rows) < 2:
        raise DatasetError(f"{len(rows)} data rows: at least 2 are needed")
    limb = int(re.fullmatch(r"limb(\d+)_(?:fwd|rev)", mapping.actuator).group(1))

    def per_limb(key):
        v = ctrl.get(key)
        return v[limb] if isinstance(v, (list, tuple)) and len(v) > limb else v

    params = {
        "source_format": "ezloophw", "logger_started": first[1].strip(),
        "mapping": {"actuator": mapping.actuator, "temperature": mapping.temperature, "tags": list(mapping.tags),
                    "theta_sign": mapping.theta_sign},
        "gamma": per_limb("supervisor_gamma"), "T_max": per_limb("temp_constraint"),
        "ctrl_period_s": (ctrl["ctrl_period"] / 1000.0) if isinstance(ctrl.get("ctrl_period"), (int, float)) else None,
        "ctrl_params": {k: (v if isinstance(v, (int, float, str, bool, list, type(None))) else repr(v))
                        for k, v in ctrl.items()},
        "theta_convention": "deg, first to last link, counter-clockwise as viewed positive, times theta_sign",
        "theta_lost_rows": lost,
    }
    units = dict(UNITS) | {"u": "duty", "u_nom": "duty"}
    return rows, params, units


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False
