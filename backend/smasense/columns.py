"""The sample contract: column names, units and meanings of one control tick (docs/contracts.md)."""

from __future__ import annotations

COLUMNS: tuple[str, ...] = (
    "t", "u_nom", "u", "V", "i", "R", "T", "theta", "setpoint",
    "F_ext", "F_sma", "F_sma_hat", "F_hat", "contact",
    # after the contract's fourteen (docs/contracts.md: "extra columns may follow"): proprioception
    "theta_hat", "bend",
    # the wire's temperature: the two-node model's estimate (with such a model active) and, on the
    # simulator, the truth (docs/thermal.md)
    "T_wire_hat", "T_wire",
)

UNITS: dict[str, str] = {
    "t": "s", "u_nom": "V", "u": "V", "V": "V", "i": "A", "R": "ohm", "T": "degC",
    "theta": "deg", "setpoint": "deg", "F_ext": "N", "F_sma": "N", "F_sma_hat": "N",
    "F_hat": "N", "contact": "-", "theta_hat": "deg", "bend": "deg",
    "T_wire_hat": "degC", "T_wire": "degC",
}

CONTACT_LEVELS: tuple[str, ...] = ("none", "contact", "high")

Sample = dict[str, float | int | None]

# a sample as a JSON message: the MCAP export's channel and the Foxglove live view's (one schema, one topic)
SAMPLES_TOPIC = "/smasense/samples"
EVENTS_TOPIC = "/smasense/events"
SAMPLE_SCHEMA = "smasense.Sample"


def sample_json_schema(columns: tuple[str, ...], units: dict[str, str]) -> dict:
    """The JSON schema of one sample with these columns: each a number or null, its unit as the description."""
    return {"title": SAMPLE_SCHEMA, "type": "object",
            "properties": {c: {"type": ["number", "null"], "description": units.get(c, "")} for c in columns},
            "required": list(columns)}


def sample_columns(samples: list[Sample], columns: tuple[str, ...] = COLUMNS) -> dict:
    """Samples (dicts) as one float array per column, NaN where a value is missing.

    The in-memory twin of ``Storage.sample_arrays``, for samples that never went to a database.
    """
    import numpy as np

    a = np.array([[s.get(c) for c in columns] for s in samples], dtype=float).reshape(len(samples), len(columns))
    return {c: a[:, j] for j, c in enumerate(columns)}
