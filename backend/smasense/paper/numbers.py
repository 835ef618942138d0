"""The paper's published figures (Jing et al., arXiv:2409.17111), printed beside the simulated rig's and never
fitted to."""

from __future__ import annotations

from typing import TypedDict


class PaperNumbers(TypedDict):
    """The paper's published figures, printed beside ours (never fitted to)."""

    no_contact: dict[str, float]
    table1: dict[str, float]
    table2: list[tuple[str, float, float, float, float]]     # signals, threshold N, precision, recall, F1 (%)
    limit_C: float
    thresholds_N: tuple[float, float]


PAPER: PaperNumbers = {
    "no_contact": {"mae_N": 0.118, "normalised": 0.1528},
    "table1": {"R,T,theta": 0.0247, "R,theta": 0.0250, "T,theta": 0.0620},
    "table2": [("T,theta", 0.04, 76.24, 60.73, 67.61), ("R,theta", 0.04, 73.79, 42.94, 54.29),
               ("T,theta", 0.08, 90.28, 54.92, 68.06), ("R,theta", 0.08, 93.15, 31.40, 46.97)],
    "limit_C": 90.0, "thresholds_N": (0.1, 0.5),
}
