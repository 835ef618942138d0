"""Speed of the simulator on every layout: ``sim:two-limbs`` (four coils, two limbs in series) stepped as fast
as one core allows, read at 20 Hz with every coil commanded in turn (an open-loop duty pattern like
the group's logger: one coil of each limb on at a time, 20 s each).

    python bench/multi_coil_bench.py [--minutes 60] [--rig sim:two-limbs]

Prints the simulated time over the wall time (the issue asks at least 1,000x for four coils on one
core) with the compile time separate, and the same for ``sim:pair`` and the one-coil ``sim``.
"""

from __future__ import annotations

import argparse
import json
import time

from smasense.rig.base import SimClock
from smasense.rig.sim.rig import SimulatedRig, built_in

RATE_HZ = 20.0


def rig_named(name: str) -> SimulatedRig:
    return built_in(name, seed=0, clock=SimClock(None))


def run(name: str, minutes: float) -> dict:
    t_build = time.perf_counter()
    rig = rig_named(name)
    rig.clock.sleep_until(0.1)
    rig.read()                         # compiles (or loads the cache) on the first advance
    compile_s = time.perf_counter() - t_build
    names = rig.names
    limbs = {}
    for a in rig.layout.actuators:
        limbs.setdefault(a.limb, []).append(a.name)
    n = int(minutes * 60 * RATE_HZ)
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        t = 0.1 + k / RATE_HZ
        if k % int(20 * RATE_HZ) == 0:
            phase = (k // int(20 * RATE_HZ)) % 3            # fwd, rev, rest
            volts = {}
            for coils in limbs.values():
                for j, c in enumerate(coils):
                    volts[c] = 2.1 if phase == j else 0.0
            rig.apply(volts)
        rig.clock.sleep_until(t)
        rig.read()
    wall = time.perf_counter() - t0
    return {"rig": name, "coils": len(names), "simulated_s": minutes * 60, "wall_s": round(wall, 3),
            "x_real_time": round(minutes * 60 / wall), "first_read_s": round(compile_s, 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--rig", action="append", help="sim, sim:pair or sim:two-limbs (default: all three)")
    args = ap.parse_args()
    for name in args.rig or ["sim:two-limbs", "sim:pair", "sim"]:
        print(json.dumps(run(name, args.minutes)))


if __name__ == "__main__":
    main()
