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
import os
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import time

import httpx
from websockets.sync.client import connect

CLK_TCK = os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def serve(rate_hz: float, tmp: str, foxglove_port: int | None) -> tuple[subprocess.Popen, int]:
    port = free_port()
    cmd = [sys.executable, "-m", "smasense.cli", "serve", "--port", str(port), "--rate-hz", str(rate_hz),
           "--db", f"sqlite:///{tmp}/bench-{port}.db", "--log-level", "warning", "--seed", "1"]
    if foxglove_port is not None:
        cmd += ["--foxglove-port", str(foxglove_port)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(300):
        try:
            if httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1).status_code == 200:
                return proc, port
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise RuntimeError("server did not start")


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
            fox.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channels["/smasense/samples"]}]}))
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
            proc, port = serve(args.rate_hz, tmp, fox_port)
            try:
                time.sleep(3)                         # past start-up
                url = f"ws://127.0.0.1:{fox_port}" if with_client else None
                rows.append({"scenario": name} | window(proc, port, args.seconds, url))
                print(json.dumps(rows[-1]), file=sys.stderr)
            finally:
                proc.terminate()
                proc.wait(timeout=30)
    print(f"| scenario ({args.rate_hz:g} Hz loop, {args.seconds:g} s) | loop (Hz) | server CPU (cores) | received (/s) | lag p50 (ms) | lag p99 (ms) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scenario']} | {r['loop_hz']} | {r['server_cores']} | {r.get('received_per_s', '')} | "
              f"{r.get('lag_p50_ms', '')} | {r.get('lag_p99_ms', '')} |")


if __name__ == "__main__":
    main()
