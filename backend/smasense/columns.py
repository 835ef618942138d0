"""The sample contract: column names, units and meanings of one control tick (DESIGN.md)."""

from __future__ import annotations

COLUMNS: tuple[str, ...] = (
    "t", "u_nom", "u", "V", "i", "R", "T", "theta", "setpoint",
    "F_ext", "F_sma", "F_sma_hat", "F_hat", "contact",
    # after the contract's fourteen (DESIGN.md: "extra columns may follow"): proprioception
    "theta_hat", "bend",
)

UNITS: dict[str, str] = {
    "t": "s", "u_nom": "V", "u": "V", "V": "V", "i": "A", "R": "ohm", "T": "degC",
    "theta": "deg", "setpoint": "deg", "F_ext": "N", "F_sma": "N", "F_sma_hat": "N",
    "F_hat": "N", "contact": "-", "theta_hat": "deg", "bend": "deg",
}

CONTACT_LEVELS: tuple[str, ...] = ("none", "contact", "high")

Sample = dict[str, float | int | None]


def sample_columns(samples: list[Sample], columns: tuple[str, ...] = COLUMNS) -> dict:
    """Samples (dicts) as one float array per column, NaN where a value is missing.

    The in-memory twin of ``Storage.sample_arrays``, for samples that never went to a database.
    """
    import numpy as np

    a = np.array([[s.get(c) for c in columns] for s in samples], dtype=float).reshape(len(samples), len(columns))
    return {c: a[:, j] for j, c in enumerate(columns)}
