"""/ws/stream against a real uvicorn server on a free loopback port."""

import time

import pytest

from smasense.columns import COLUMNS, UNITS
from tests.waiting import wait_for

from .wsclient import read_stream, rows


def test_stream_rate_sequence_and_columns(server):
    t0 = time.monotonic()
    hello, messages = read_stream(server.ws_url, 2.5)
    wall = time.monotonic() - t0
    assert hello["type"] == "hello" and hello["columns"] == list(COLUMNS) and hello["units"] == UNITS
    assert hello["layout"] == {"actuators": [{"name": "coil", "limb": "limb", "side": 1}],
                               "limbs": [{"name": "limb", "actuators": ["coil"], "angle": "camera"}]}
    assert hello["rate_hz"] == 20.0
    assert hello["contact_levels"] == ["none", "contact", "high"] and (hello["fault"], hello["output"]) == (
        None,
        "live",
    )
    samples = [m for m in messages if m["type"] == "samples"]
    seqs = [m["seq"] for m in samples]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "seq must increase by one per message"
    got = rows(messages)
    assert all(set(r) == set(COLUMNS) for r in got)
    ts = [r["t"] for r in got]
    assert all(b - a == pytest.approx(0.05, abs=1e-6) for a, b in zip(ts, ts[1:])), "no tick lost or doubled"
    assert len(got) >= 30, "rows flow (the loop's rate itself is measured in bench/, not asserted here)"
    assert len(samples) / wall <= 32, "at most about 30 messages a second"
    assert all(r["R"] is not None and r["i"] >= 0.19 for r in got[5:]), "current floor keeps R defined"
    assert all(r["F_sma"] is not None for r in got if r["theta"] is not None)


def test_fast_loop_is_batched_and_subscribe_thins(start_server):
    srv = start_server(args=["--rate-hz", "200", "--seed", "2"])
    _, messages = read_stream(srv.ws_url, 2.0)
    samples = [m for m in messages if m["type"] == "samples"]
    assert len(rows(messages)) > 300
    assert len(samples) < 2.0 * 32
    _, thinned = read_stream(srv.ws_url, 2.0, subscribe={"type": "subscribe", "max_hz": 10})
    late = rows(thinned[10:])
    span = late[-1]["t"] - late[0]["t"]
    assert len(late) / span == pytest.approx(10, rel=0.25)


def _stalled_viewer(port: int):
    """A WebSocket client that completes the handshake and then never reads (tiny receive window)."""
    import base64
    import os
    import socket

    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f"GET /ws/stream HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                  f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
    assert b" 101 " in sock.recv(1024)
    return sock


def _rss_kB(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))


def test_a_stalled_viewer_drops_its_own_oldest_and_others_keep_flowing(start_server):
    # a queue of 32 messages (the default holds 256: eight seconds of messages to turn over, in wall time)
    srv = start_server(args=["--rate-hz", "1000", "--seed", "4"], env={"SMASENSE_VIEWER_QUEUE_MESSAGES": "32"})
    stalled = _stalled_viewer(srv.port)
    try:
        with srv.client() as c:
            def stalled_stats():
                viewers = c.get("/api/rig").json()["viewers"]
                return max(viewers, key=lambda v: v["dropped_messages"])
            first = wait_for(lambda: (v := stalled_stats())["dropped_messages"] > 0 and v,   # kernel buffers fill
                             "the stalled viewer's first drop", timeout_s=40, poll_s=0.5)      # first (a few MB)
            rss_early = _rss_kB(srv.proc.pid)
            # its whole queue turns over at least once more
            later = wait_for(lambda: (v := stalled_stats())["dropped_messages"] >= first["dropped_messages"]
                             + first["max_messages"] and v, "a whole queue of drops more", timeout_s=40, poll_s=0.2)
            rss_late = _rss_kB(srv.proc.pid)
            _, healthy = read_stream(srv.ws_url, 20.0, until=lambda ms: len(rows(ms)) >= 600)
            state = c.get("/api/rig").json()
        assert later["dropped_messages"] > first["dropped_messages"] > 0, "the stalled viewer drops"
        assert later["queued"] <= later["max_messages"], "its queue stays bounded"
        assert rss_late - rss_early < 20_000, "server memory does not grow with the stall"
        seqs = [m["seq"] for m in healthy if m["type"] == "samples"]
        assert len(rows(healthy)) >= 600 and seqs == list(range(seqs[0], seqs[0] + len(seqs))), \
            "another viewer gets every message meanwhile"
        assert not any(m.get("event") == "dropped" for m in healthy)
        assert state["tick_errors"] == 0        # the loop's rate beside a stalled viewer: bench/reliability_bench.py
    finally:
        stalled.close()
