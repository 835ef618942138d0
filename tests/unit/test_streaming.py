import asyncio

from smasense.streaming import Broadcaster, Viewer


async def test_viewer_queue_is_bounded_and_drops_oldest():
    v = Viewer(max_messages=4)
    for k in range(10):
        v.offer({"type": "samples", "run_id": None, "rows": [{"t": k}]})
    out = v.take()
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
    msgs = v.take()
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
    rows = v.take()[0]["rows"]
    assert 9 <= len(rows) <= 11


async def test_publish_from_another_thread_never_blocks():
    b = Broadcaster(buffer_rows=1000)
    def produce():
        for k in range(10_000):
            b.publish(None, {"t": k})
    await asyncio.to_thread(produce)
    assert len(b._pending) == 1000   # bounded even with nobody flushing
