"""Proprioception and the contact reflex on the simulated rig (issue 21): the reflex's latencies and the
force's fall times, the tracking error per angle source, and what the live estimators cost a tick.

    python bench/proprioception_bench.py [--full]

Runs the reproduction's stages that these figures come from (``smasense reproduce``: the free cycle, thermal
calibration, no-contact babbling, the pose model, the campaign, then the issue's four stages) on a
scratch database, quick by default (5-min campaign runs, a 10-min tracking run; ``--full``: 25 and 30
min), and times the pose and contact models' live evaluation per tick. Prints JSON.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from smasense.estimation.live_estimator import LiveEstimator
from smasense.estimation.registry import Registry
from smasense.paper import campaign
from smasense.paper import proprioception as proprio
from smasense.paper.pipeline import Context
from smasense.rig.sim import SimParams
from smasense.storage import Storage
from smasense.tasks import Tasks


def live_cost_us(storage: Storage, run_id: int, docs: dict, n: int = 20000) -> dict:
    """Mean microseconds per tick of LiveEstimator.apply with these models, on a run's recorded samples."""
    samples = storage.samples(run_id)[:n]
    est = LiveEstimator(**docs)
    t0 = time.perf_counter()
    for s in samples:
        est.apply(dict(s))
    return {"us_per_tick": 1e6 * (time.perf_counter() - t0) / len(samples), "ticks": len(samples)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--real-data", type=Path, default=None, help="a directory of the group's ezloophw recordings")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        storage = Storage(f"sqlite:///{Path(d) / 'bench.db'}")
        ctx = Context(storage, Registry(storage), quick=not args.full, seed=0, sim_params=SimParams(),
                          tasks=Tasks(2),
                          real_data=args.real_data, minutes=25.0 if args.full else 5.0)
        out: dict = {"mode": "full" if args.full else "quick"}
        timings = {}
        for stage in (
            campaign.free_cycle,
            campaign.thermal_calibration,
            campaign.no_contact,
            proprio.pose_model,
            campaign.campaign,
            proprio.tracking,
            proprio.true_proprioception,
            proprio.reflex,
            proprio.contact_anywhere,
        ):
            t0 = time.perf_counter()
            result = stage(ctx)
            timings[stage.__name__] = round(time.perf_counter() - t0, 2)
            out |= {k: v for k, v in result.summary.items() if k != "stages"}
        pose, contact = ctx.pose, ctx.contact_docs["estimate"]
        tick_us = 1e6 / 20.0
        out["live_cost"] = {"pose (history)": live_cost_us(storage, ctx.train[0], {"pose": pose}),
                            "pose + contact on theta_hat": live_cost_us(storage, ctx.train[0],
                                                                        {"pose": pose, "contact_force": contact})}
        for v in out["live_cost"].values():
            v["share_of_a_20_Hz_tick"] = v["us_per_tick"] / tick_us
        out["stage_seconds"] = timings
        storage.close()
        ctx.tasks.close()
    print(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
