"""``smasense prepare``: compile the simulator's kernels now, once (make run and make test do it at install)."""

from __future__ import annotations

import argparse
import time

from smasense.cli import common


def add(sub) -> None:
    p = sub.add_parser("prepare", help="compile the simulator's kernels now, once, so the first serve starts "
                                       "in seconds (make run and make test do it at install)")
    common.log_level(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from smasense.jit import cache_dir, cache_is_warm
    from smasense.rig.base import SimClock
    from smasense.rig.sim.rig import SimulatedRig

    if cache_is_warm():
        print(f"smasense prepare: the simulator's kernels are compiled ({cache_dir()})")
        return 0
    print("smasense prepare: compiling the simulator's kernels (about a minute, once)...", flush=True)
    t0 = time.monotonic()
    SimulatedRig(seed=0, clock=SimClock(None)).close()       # builds, and so compiles, every kernel a read calls
    print(f"smasense prepare: compiled in {time.monotonic() - t0:.0f} s into {cache_dir()}")
    return 0
