import asyncio
import json

from smasense.live.broadcast import Broadcaster, Viewer


async def test_viewer_queue_is_bounded_and_drops_oldest():
    v = Viewer(max_messages=4)
    for k in range(10):
        v.offer({"type": "samples", "run_id": None, "rows": [{"t": k}]})
    out = [json.loads(m) for m in v.take()]
    assert out[0]["event"] == "dropped" and out[0]["messages"] == 6
    assert [m["seq"] for m in out[1:]] == [7, 8, 9, 10]
    assert len(v.queue) == 0


async def test_one_message_per_flush_per_run_whatever_the_row_count():
    b = Broadcaster(max_hz=30)
    v = b.add_viewer()
    for k in range(500):
        b.publish(None, {"t": k * 0.001})
    b.publish(7, {"t": 0.0})
    b.event("run_started", run_id=7)
    b.publish(7, {"t": 0.001})
    assert b.flush_once() == 4
    msgs = [json.loads(m) for m in v.take()]
    assert [m["type"] for m in msgs] == ["samples", "samples", "event", "samples"]
    assert len(msgs[0]["rows"]) == 500 and msgs[1]["run_id"] == 7
    assert "acquired_unix" not in msgs[0], "timing only on request"
    assert [m["seq"] for m in msgs if m["type"] == "samples"] == [1, 2, 3]


async def test_subscribe_max_hz_thins_rows_by_sample_time():
    b = Broadcaster()
    v = b.add_viewer()
    v.max_hz = 10
    for k in range(100):     # 1 s at 100 Hz
        b.publish(None, {"t": k * 0.01})
    b.flush_once()
    rows = json.loads(v.take()[0])["rows"]
    assert 9 <= len(rows) <= 11


async def test_publish_from_another_thread_never_blocks():
    b = Broadcaster(buffer_rows=1000)
    def produce():
        for k in range(10_000):
            b.publish(None, {"t": k})
    await asyncio.to_thread(produce)
    assert len(b._pending) == 1000   # bounded even with nobody flushing


async def test_non_finite_values_go_out_as_null_and_are_counted():
    b = Broadcaster()
    v = b.add_viewer()
    b.publish(None, {"t": 0.0, "T": float("nan"), "R": float("inf"), "theta": 12.5})
    b.publish(None, {"t": 0.05, "T": 30.0, "R": -float("inf"), "theta": None})
    b.event("fault", reason="x", value=float("nan"))
    b.flush_once()
    frames = v.take()
    msgs = [json.loads(f) for f in frames]      # strict JSON: no NaN tokens
    assert all("NaN" not in f and "Infinity" not in f for f in frames)
    rows = msgs[0]["rows"]
    assert rows[0]["T"] is None and rows[0]["R"] is None and rows[0]["theta"] == 12.5
    assert rows[1]["R"] is None and rows[1]["T"] == 30.0
    assert msgs[1]["value"] is None
    assert b.nonfinite_values == 4          # three in the rows, one in the event


async def test_each_message_is_encoded_once_whatever_the_number_of_viewers():
    b = Broadcaster()
    viewers = [b.add_viewer() for _ in range(50)]
    thin = viewers[0]
    thin.max_hz = 5
    for k in range(10):
        b.publish(None, {"t": k * 0.01})
    b.event("progress", run_id=1)
    b.flush_once()
    # one encoding per message, plus one for the single distinct thinned subset
    assert b.messages == 2 and b.encodings == 3
    seqs = {json.loads(v.take()[0])["seq"] for v in viewers}
    assert seqs == {1}
