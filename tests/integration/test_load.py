"""Load, bounded in time on loopback: 50 viewers on a 100 Hz loop plus one viewer that never reads.

Structural checks only (the rate and memory figures over 60 s are in bench/reliability_bench.py):
every reading viewer gets every message in order or is told what it lost, none is disconnected,
the stalled viewer's queue stays at its bound with its drops counted, and each message is encoded
once however many viewers there are.
"""

from tests.loadharness import run_load

VIEWERS = 50


def test_fifty_viewers_and_a_stalled_one(start_server):
    srv = start_server(args=["--rate-hz", "100", "--seed", "2"], env={"SMASENSE_VIEWER_QUEUE_MESSAGES": "16"})
    out = run_load(srv.url, srv.ws_url, viewers=VIEWERS, stalled=1, seconds=6.0, pid=srv.proc.pid)
    readers = out["viewers"]
    assert len(readers) == VIEWERS and not any(v["disconnected"] for v in readers)
    for v in readers:
        assert v["rows"] > 250, v                               # 6 s at 100 Hz, whatever the batching
        assert v["seq_gaps"] <= v["dropped_notices"], "every gap in seq is announced by a drop notice"
    server_side = out["server_viewers"]
    assert len(server_side) >= VIEWERS + 1
    assert all(v["queued"] <= v["max_messages"] == 16 for v in server_side), "per-viewer memory is bounded"
    stream = out["stream"]
    assert stream["encodings"] <= stream["messages"] * 1.05 + 5, "one encoding per message, not per viewer"
    assert out["tick_errors"] == 0
