"""What the bench scripts share: a server on a free loopback port, waiting on a condition, viewers of the live
stream, percentiles, a process's CPU time and a Markdown table. Each script imports it as ``bench.common``
(its first lines put the repository on ``sys.path``, since a script run as ``python bench/x.py`` has only
``bench/`` there); ``tests/unit/test_bench_scripts.py`` imports every script and asks it for ``--help``.
"""

from __future__ import annotations

import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

import httpx

from tests.loadharness import cpu_s

REPO = Path(__file__).resolve().parents[1]

__all__ = ["REPO", "Server", "best_of", "cpu_s", "free_port", "pct", "print_table", "viewer", "viewers", "wait_for",
           "watch"]


def best_of(fn, repeat: int = 5) -> float:
    """The shortest of ``repeat`` timings of ``fn()``, s."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``smasense serve`` on a free loopback port and a database in ``tmp``, with ``args``; started when made
    (its health answered), stopped by :meth:`close`."""

    def __init__(self, tmp: str, *args: str, env: dict | None = None) -> None:
        self.port = free_port()
        self.db = f"{tmp}/bench-{self.port}.db"
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "smasense.cli", "serve", "--port", str(self.port), "--db", f"sqlite:///{self.db}",
             "--log-level", "warning", *args],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={**os.environ, **(env or {})},
        )
        for _ in range(600):
            try:
                if httpx.get(self.url + "/api/health", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.05)
        self.close()
        raise RuntimeError("server did not start")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=20)


def wait_for(predicate, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError
        time.sleep(0.005)


def pct(values: list[float], q: float) -> float:
    """The ``q`` quantile (0-1) of ``values``, nearest rank."""
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] if ordered else float("nan")


async def viewer(port: int, seconds: float, latencies: list[float] | None, counts: list[int]) -> None:
    """One WebSocket viewer for ``seconds``: the rows it took (appended to ``counts``) and, with ``latencies``
    given, each row's acquisition-to-receipt time."""
    import websockets

    async with websockets.connect(f"ws://127.0.0.1:{port}/ws/stream", max_size=None) as ws:
        await ws.recv()
        await ws.send(json.dumps({"type": "subscribe", "max_hz": None, "timing": latencies is not None}))
        deadline = time.monotonic() + seconds
        n = 0
        while time.monotonic() < deadline:
            try:
                msg = json.loads(await asyncio.wait_for(ws.recv(), timeout=deadline - time.monotonic()))
            except asyncio.TimeoutError:
                break
            now = time.time()
            if msg["type"] == "samples":
                n += len(msg["rows"])
                if latencies is not None and msg.get("acquired_unix"):
                    latencies.extend(now - a for a in msg["acquired_unix"] if a is not None)
        counts.append(n)


async def viewers(port: int, n: int, seconds: float, latencies=None) -> list[int]:
    """``n`` viewers at once (each adding its latencies to ``latencies``, if given); the rows each took."""
    counts: list[int] = []
    await asyncio.gather(*(viewer(port, seconds, latencies, counts) for _ in range(n)))
    return counts


async def watch(ws_url: str, seconds: float) -> dict:
    """One viewer's view of the loop's timing: the acquisition intervals' quantiles and the longest silence."""
    import websockets

    acquired: list[float] = []
    arrivals: list[float] = []
    async with websockets.connect(ws_url, max_size=None) as ws:
        await ws.recv()                                            # hello
        await ws.send(json.dumps({"type": "subscribe", "timing": True}))
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                msg = json.loads(await asyncio.wait_for(ws.recv(), timeout=max(0.01, end - time.monotonic())))
            except asyncio.TimeoutError:
                break
            arrivals.append(time.monotonic())
            if msg.get("type") == "samples":
                acquired += [w for w in msg.get("acquired_unix") or [] if w is not None]
    ticks = [b - a for a, b in zip(acquired, acquired[1:])]
    silences = [b - a for a, b in zip(arrivals, arrivals[1:])]
    q = statistics.quantiles(ticks, n=1000) if len(ticks) > 10 else [float("nan")] * 999
    return {"rows": len(acquired), "tick_p50_ms": 1e3 * statistics.median(ticks), "tick_p99_ms": 1e3 * q[989],
            "tick_p999_ms": 1e3 * q[998], "tick_max_ms": 1e3 * max(ticks), "stream_silence_max_ms": 1e3 * max(silences)}


def print_table(rows: list[dict], keys: list[str]) -> None:
    """The rows as a Markdown table (floats to one decimal), as bench/README.md shows them."""
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for r in rows:
        print("| " + " | ".join(f"{r[k]:.1f}" if isinstance(r[k], float) else str(r[k]) for k in keys) + " |")
