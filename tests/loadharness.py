"""Many WebSocket viewers on a real server, plus viewers that never read: what each received, what
was dropped, the loop's rate and the server's memory. Used by tests/integration/test_load.py (short,
structural checks) and bench/reliability_bench.py (60 s, the figures)."""

from __future__ import annotations

import asyncio
import json
import socket
import time

import httpx
import websockets


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far."""
    import os

    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS")


async def _reader(url: str, seconds: float, out: list[dict]) -> None:
    stats = {"messages": 0, "rows": 0, "seq_gaps": 0, "dropped_notices": 0, "dropped_messages": 0,
             "disconnected": False, "nulls": 0}
    try:
        async with websockets.connect(url, max_size=None) as ws:
            await ws.recv()
            await ws.send(json.dumps({"type": "subscribe", "max_hz": None}))
            deadline = time.monotonic() + seconds
            last_seq = None
            while time.monotonic() < deadline:
                try:
                    msg = json.loads(await asyncio.wait_for(ws.recv(), timeout=max(0.01, deadline - time.monotonic())))
                except asyncio.TimeoutError:
                    break
                if msg["type"] == "samples":
                    stats["messages"] += 1
                    stats["rows"] += len(msg["rows"])
                    if last_seq is not None and msg["seq"] != last_seq + 1:
                        stats["seq_gaps"] += 1
                    last_seq = msg["seq"]
                elif msg.get("event") == "dropped":
                    stats["dropped_notices"] += 1
                    stats["dropped_messages"] += msg["messages"]
    except websockets.ConnectionClosed:
        stats["disconnected"] = True
    out.append(stats)


async def _stalled(host: str, port: int, path: str, hold: asyncio.Event) -> None:
    """A viewer that connects and never reads: a tiny receive buffer so the server's sends back up."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((host, port))
    sock.setblocking(False)
    async with websockets.connect(f"ws://{host}:{port}{path}", sock=sock, max_queue=1, max_size=None):
        await hold.wait()


async def _load(base: str, ws_url: str, viewers: int, stalled: int, seconds: float, pid: int | None) -> dict:
    host, port = base.split("//")[1].split(":")
    results: list[dict] = []
    hold = asyncio.Event()
    stall_tasks = [asyncio.create_task(_stalled(host, int(port), "/ws/stream", hold)) for _ in range(stalled)]
    await asyncio.sleep(0)
    async with httpx.AsyncClient(base_url=base, timeout=10) as c:
        s0 = (await c.get("/api/rig")).json()
        w0, rss0 = time.monotonic(), rss_mib(pid) if pid else None
        rss_peak = rss0
        readers = asyncio.gather(*(_reader(ws_url, seconds + 2.0, results) for _ in range(viewers)))
        s1 = w1 = rss1 = None
        while time.monotonic() - w0 < seconds:          # the last snapshot is taken with every viewer still on
            await asyncio.sleep(min(1.0, max(0.0, seconds - (time.monotonic() - w0))))
            s1, w1 = (await c.get("/api/rig")).json(), time.monotonic()
            if pid:
                rss1 = rss_mib(pid)
                rss_peak = max(rss_peak, rss1)
        await readers
    hold.set()
    for t in stall_tasks:
        t.cancel()
    await asyncio.gather(*stall_tasks, return_exceptions=True)
    rate = (s1["ticks"] - s0["ticks"]) / (w1 - w0)
    return {"viewers": results, "server_viewers": s1["viewers"], "stream": s1["stream"],
            "rate_hz_set": s1["rate_hz"], "rate_hz_achieved": rate, "overruns": s1["overruns"] - s0["overruns"],
            "tick_errors": s1["tick_errors"], "rss_mib": {"start": rss0, "end": rss1, "peak": rss_peak},
            "seconds": w1 - w0}


def run_load(base: str, ws_url: str, *, viewers: int = 50, stalled: int = 1, seconds: float = 60.0,
             pid: int | None = None) -> dict:
    return asyncio.run(_load(base, ws_url, viewers, stalled, seconds, pid))
