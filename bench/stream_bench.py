"""Loop rate and sample-to-viewer latency of a real server with many viewers (issue 2).

    python bench/stream_bench.py [--seconds 20]

Starts `smasense serve` on a free loopback port, connects viewers, and reports
(1) at 1 kHz with 10 viewers: the loop's achieved rate and the server's CPU use;
(2) at 100 Hz with 10 viewers: latency from acquisition to receipt in the viewer, p50/p99.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import Server, cpu_s, pct, viewers  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--viewers", type=int, default=10)
    args = ap.parse_args()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        srv = Server(tmp, "--rate-hz", "1000", "--seed", "1")
        proc, port = srv.proc, srv.port
        try:
            time.sleep(2)
            cpu0, wall0 = cpu_s(proc.pid), time.monotonic()
            ticks0 = httpx.get(f"http://127.0.0.1:{port}/api/rig").json()["ticks"]
            counts = asyncio.run(viewers(port, args.viewers, args.seconds))
            state = httpx.get(f"http://127.0.0.1:{port}/api/rig").json()
            wall = time.monotonic() - wall0
            results["1kHz"] = {
                "target_hz": 1000, "viewers": args.viewers, "seconds": round(wall, 1),
                "achieved_hz_mean": round((state["ticks"] - ticks0) / wall, 1),
                "achieved_hz_last_200_ticks": round(state["achieved_rate_hz"], 1),
                "overruns": state["overruns"],
                "server_cpu_percent_of_one_core": round(100 * (cpu_s(proc.pid) - cpu0) / wall, 1),
                "loop_thread_cpu_percent": round(100 * state["cpu_fraction"], 1),
                "rows_per_viewer_per_s": round(statistics.mean(counts) / args.seconds, 1),
            }
        finally:
            srv.close()
        srv = Server(tmp, "--rate-hz", "100", "--seed", "1")
        port = srv.port
        try:
            time.sleep(2)
            lat: list[float] = []
            asyncio.run(viewers(port, args.viewers, args.seconds, lat))
            results["100Hz_latency"] = {
                "target_hz": 100, "viewers": args.viewers, "rows_measured": len(lat),
                "p50_ms": round(1000 * pct(lat, 0.50), 1), "p99_ms": round(1000 * pct(lat, 0.99), 1),
                "max_ms": round(1000 * max(lat), 1),
            }
        finally:
            srv.close()
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
