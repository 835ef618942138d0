"""The board's firmware in the loop (docs/firmware.md): its stream and its silence timeout, measured.

    .venv/bin/python bench/board_in_the_loop.py [--minutes 10] [--seed 1]

1. The group's rig (``sim:two-limbs``: four coils on the board's four channels) babbling under the loop at
   20 Hz for ``--minutes`` of rig time through the firmware's host build, the board streaming at 100 Hz:
   sample lines received, lost (gaps in the board's sequence numbers), garbled, and the run's end.
2. Host silence: the board at full duty on every channel, then no command; on the board's own clock, the
   time from the last command to every channel at its floor (the sensing pulse), against the timeout plus
   one PWM period (250 ms + 40 ms).
"""

from __future__ import annotations

import argparse
import json
import time

from smasense.control.babbling import BabblingParams, BabblingPlan
from smasense.control.batch import run_plan
from smasense.emulate.board import FirmwareInLoopRig, HostBoard, build
from smasense.rig.base import SimClock
from smasense.rig.factory import simulated_rig


def stream(minutes: float, seed: int) -> dict:
    sim = simulated_rig("sim:two-limbs", None, None, seed=seed, clock=SimClock(None), instrument_seed=0)
    rig = FirmwareInLoopRig(sim, HostBoard(build()), clock=SimClock(None))
    plan = BabblingPlan(BabblingParams(T_max=110.0, duration_s=60.0 * minutes, hold_s=30.0, seed=seed),
                        rig.describe().V_max_V, 0.05, rig.layout)
    t0 = time.perf_counter()
    samples, reason = run_plan(rig, plan, rate_hz=20.0)
    wall = time.perf_counter() - t0
    last = rig.driver.sample.seq if rig.driver.sample else None
    return {"minutes": minutes, "channels": len(rig.names), "ticks": len(samples), "end": reason,
            "wall_s": round(wall, 1), "board_lines_at_100_hz": int(minutes * 60 * 100), "last_seq": last,
            "lost": rig.driver.lost, "garbled_here": rig.driver.garbled, "garbled_at_board": rig.driver.board_garbled}


def silence() -> dict:
    b = HostBoard(build())
    for c in range(4):
        b.current_sensor(c, 3.2, 1.7)
        b.thermocouple(c, 25.0)
    b.load_cell(0)
    b.reset()
    b.run(0.1)
    b.send("ARM", 1000)
    for c in range(4):
        b.send("DUTY", c, 1000)
    t_last = b.now_s                             # the commands are taken in the board's next pass (50 us on)
    b.run(0.05)
    silent_at = floor_at = None
    while b.now_s - t_last < 1.0 and floor_at is None:
        b.run(0.0001)
        if silent_at is None and any(x.tag == "SILENT" for x in b.lines()):
            silent_at = b.now_s
        if silent_at is not None and not any(b.gate(c) for c in range(4)):
            floor_at = b.now_s                   # every gate down after its sensing pulse: at the floor
    on = b.on_time_s(0)
    b.run(0.4)
    return {"silent_after_ms": round((silent_at - t_last) * 1e3, 1),
            "every_channel_at_its_floor_after_ms": round((floor_at - t_last) * 1e3, 1),
            "bound_ms": 250 + 40 + 0.6, "duty_after": round((b.on_time_s(0) - on) / 0.4, 4),
            "sensing_pulse_share": 0.6 / 40}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    print(json.dumps({"stream": stream(args.minutes, args.seed), "silence": silence()}))


if __name__ == "__main__":
    main()
