"""TOML values as text, for the files smasense writes with comments in them (the twin's, the emulator's rig file):
``tomllib`` reads them back, and no writer in the standard library keeps comments."""

from __future__ import annotations

import json
import math


def value(v) -> str:
    """``v`` as a TOML value: a bool, a number (a non-finite one as the string ``"nan"``), a string (a JSON string
    is a TOML basic string), a list, or a dict as an inline table with quoted keys."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            return '"nan"'
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    return json.dumps(str(v))
