"""Synthetic ezloophw logger files of any size, in the format of the group's logger (the header, the
columns and plausible values), for the hostile-upload tests and bench/reliability_bench.py --attack."""

from __future__ import annotations

from pathlib import Path

TAGS = range(101, 110)
HEADER = ["Timestamp (millisec since midnight today)", "Test time",
          *(f"pwm_duty_limb{k}_{d}" for k in (0, 1) for d in ("fwd", "rev")),
          *(f"unconstrained_pwm_duty_lim{k}_{d}" for k in (0, 1) for d in ("fwd", "rev")),
          "Bendlabs_0", "Bendlabs_1", *(f"MCPtemp_{k}" for k in range(4)),
          *(f"tagid_{a}_{t}" for t in TAGS for a in ("x", "y"))]


def write(path: Path, rows: int, *, ctrl_params: str = "{'ctrl_period': 200, 'supervisor_gamma': [0.2, 0.2]}") -> Path:
    """``rows`` data rows at 5 Hz (a tag chain bending slowly); ``ctrl_params`` as the line's dict text."""
    with open(path, "w") as f:
        f.write("ezloophw-py logger started on:,2023-4-5_103045\n")
        f.write(f"ctrl_params:,{ctrl_params}\n")
        f.write(",".join(HEADER) + "\n")
        for k in range(rows):
            duty = 0.3 if (k // 50) % 2 else 0.0
            tags = ",".join(f"{30 + 60 * j:.3f},{50 + (k % 40) * j * j * 0.1:.3f}" for j in range(len(TAGS)))
            f.write(f"{37_848_949 + 200 * k},{0.2 * k:.6f},{duty},0,0,0,{duty},0,0,0,0.0,0.0,"
                    f"{25 + k % 60 * 0.5:.2f},25.0,25.0,25.0,{tags}\n")
    return path
