"""What the Foxglove live view costs the server (`serve --foxglove-port`, issue 22).

    python bench/foxglove_bench.py [--seconds 15] [--rate-hz 1000]

Three `smasense serve` processes in turn on the simulated rig at ``--rate-hz``: without Foxglove;
with the Foxglove server and no client; with one Foxglove client subscribed to every sample. Each
reports the loop's achieved rate (from ``GET /api/rig``), the server's CPU over the window (user +
system, in cores), and for the subscribed client the samples it received a second and the lag from
a sample's log time (its acquisition) to its arrival.
"""

from __future__ import annotations

import argparse
import json
import statistics
import struct
import sys
import tempfile
import time
from pathlib import Path

import httpx
from websockets.sync.client import connect

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import Server, free_port  # noqa: E402
from tests.loadharness import cpu_s  # noqa: E402


def window(proc, port: int, seconds: float, client_url: str | None) -> dict:
    received, lags = 0, []
    c0, t0 = cpu_s(proc.pid), time.monotonic()
    if client_url is None:
        time.sleep(seconds)
        elapsed, c1 = time.monotonic() - t0, cpu_s(proc.pid)
    else:
        with connect(client_url, subprotocols=["foxglove.sdk.v1"], max_size=None) as fox:
            channels = None
            while channels is None:
                msg = json.loads(fox.recv(timeout=10))
                if msg.get("op") == "advertise":
                    channels = {ch["topic"]: ch["id"] for ch in msg["channels"]}
            fox.send(
                json.dumps(
                    {"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channels["/smasense/samples"]}]}
                )
            )
            c0, t0 = cpu_s(proc.pid), time.monotonic()
            while time.monotonic() - t0 < seconds:
                frame = fox.recv(timeout=5)
                if isinstance(frame, bytes) and frame[0] == 1:
                    _, log_ns = struct.unpack_from("<IQ", frame, 1)
                    received += 1
                    lags.append(time.time() - log_ns / 1e9)
            elapsed, c1 = time.monotonic() - t0, cpu_s(proc.pid)     # before the close handshake
    rig = httpx.get(f"http://127.0.0.1:{port}/api/rig", timeout=5).json()
    out = {"loop_hz": round(rig["achieved_rate_hz"], 1), "server_cores": round((c1 - c0) / elapsed, 2)}
    if client_url is not None:
        lags.sort()
        out |= {"received_per_s": round(received / elapsed, 1),
                "lag_p50_ms": round(1000 * statistics.median(lags), 1),
                "lag_p99_ms": round(1000 * lags[int(0.99 * (len(lags) - 1))], 1)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--rate-hz", type=float, default=1000.0)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, with_fox, with_client in (("no Foxglove", False, False), ("Foxglove server, no client", True, False),
                                            ("Foxglove server, 1 client on every sample", True, True)):
            fox_port = free_port() if with_fox else None
            srv = Server(tmp, "--rate-hz", str(args.rate_hz), "--seed", "1",
                         *(["--foxglove-port", str(fox_port)] if with_fox else []))
            try:
                time.sleep(3)                         # past start-up
                url = f"ws://127.0.0.1:{fox_port}" if with_client else None
                rows.append({"scenario": name} | window(srv.proc, srv.port, args.seconds, url))
                print(json.dumps(rows[-1]), file=sys.stderr)
            finally:
                srv.close()
    print(
        f"| scenario ({args.rate_hz:g} Hz loop, {args.seconds:g} s) | loop (Hz) | server CPU (cores) | received (/s) | lag p50 (ms) | lag p99 (ms) |"  # noqa: E501
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scenario']} | {r['loop_hz']} | {r['server_cores']} | {r.get('received_per_s', '')} | "
              f"{r.get('lag_p50_ms', '')} | {r.get('lag_p99_ms', '')} |")


if __name__ == "__main__":
    main()
