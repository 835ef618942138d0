"""``reproduce --seeds N`` on two local processes and on a two-worker Dask ``LocalCluster``: the wall time of
each, and whether the findings are the same.

    .venv/bin/python bench/benches_on_a_cluster.py [--seeds 4] [--full]

Both runs go through the command line, as a researcher would run them; the cluster is started here on
loopback (two single-threaded worker processes) and its address given as ``--scheduler``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from distributed import LocalCluster


def run(out: Path, seeds: int, full: bool, *extra: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "smasense.cli", "reproduce", "--out", str(out), "--seeds", str(seeds),
                    "--quiet", *([] if full else ["--quick"]), *extra], check=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--full", action="store_true", help="the full reproduction (default: --quick)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        here, there = Path(d) / "here", Path(d) / "there"
        local_s = run(here, args.seeds, args.full, "--workers", "2")
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None) as cluster:
            cluster_s = run(there, args.seeds, args.full, "--scheduler", cluster.scheduler_address)
        a, b = (json.loads((p / "summary.json").read_text()) for p in (here, there))
    print(json.dumps({"seeds": args.seeds, "mode": "full" if args.full else "quick",
                      "local_2_processes_s": round(local_s, 1), "local_cluster_2_workers_s": round(cluster_s, 1),
                      "same_findings": a["findings"] == b["findings"],
                      "verdicts": {f["claim"][:60]: f"{f['held']}/{f['benches']} {f['verdict']}"
                                   for f in a["findings"]}},
                     indent=1))


if __name__ == "__main__":
    main()
