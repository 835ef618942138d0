"""``serve --foxglove-port``: a client speaking the Foxglove protocol (``foxglove.sdk.v1``) gets the
channels advertised and sample messages equal to the dashboard stream's rows; events too; the
server stays on loopback unless allowed."""

from __future__ import annotations

import json
import struct
import subprocess
import sys

import pytest
from fastapi.testclient import TestClient
from websockets.sync.client import connect

from smasense.api import create_app
from smasense.config import Settings

MESSAGE_DATA = 0x01          # server binary opcode: subscription id (u32), log time (u64), payload


def recv_json(ws, op: str, timeout: float = 10.0) -> dict:
    while True:
        frame = ws.recv(timeout=timeout)
        if isinstance(frame, str) and json.loads(frame).get("op") == op:
            return json.loads(frame)


def recv_messages(ws, n: int, want: set[int], timeout: float = 20.0) -> list[tuple[int, int, dict]]:
    out = []
    while len(out) < n:
        frame = ws.recv(timeout=timeout)
        if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            if sub in want:
                out.append((sub, log_time, json.loads(frame[13:])))
    return out


@pytest.fixture(scope="module")
def app_with_foxglove(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("foxglove")
    settings = Settings(db_url=f"sqlite:///{tmp / 'lab.db'}", rate_hz=20.0, sim_speed=4.0, foxglove_port=0)
    with TestClient(create_app(settings)) as c:
        yield c


def test_a_foxglove_client_gets_the_channels_and_the_streams_samples(app_with_foxglove):
    c = app_with_foxglove
    url = c.get("/api/health").json()["foxglove_url"]
    assert url.startswith("ws://127.0.0.1:")
    with c.websocket_connect("/ws/stream") as stream, connect(url, subprotocols=["foxglove.sdk.v1"]) as fox:
        hello = stream.receive_json()
        assert fox.subprotocol == "foxglove.sdk.v1"
        assert recv_json(fox, "serverInfo")["name"] == "smasense"
        channels = {ch["topic"]: ch for ch in recv_json(fox, "advertise")["channels"]}
        assert set(channels) == {"/smasense/samples", "/smasense/events"}
        samples = channels["/smasense/samples"]
        assert samples["encoding"] == "json" and samples["schemaEncoding"] == "jsonschema"
        props = json.loads(samples["schema"])["properties"]
        assert list(props) == hello["columns"] + ["run_id"] and props["T"]["description"] == "degC"
        fox.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": samples["id"]}]}))
        got = recv_messages(fox, 30, {1})
        rows: dict[float, dict] = {}
        while max(rows, default=-1.0) < got[-1][2]["t"]:
            msg = stream.receive_json()
            if msg["type"] == "samples":
                rows |= {r["t"]: r for r in msg["rows"]}
    ts = [body["t"] for _, _, body in got]
    assert ts == sorted(ts) and len(set(ts)) == 30
    for _, log_time, body in got:
        assert log_time > 1_700_000_000 * 10**9                # Unix ns
        assert body.pop("run_id") is None and body == rows[body["t"]]       # the stream's row, every column


def test_events_reach_foxglove_with_the_run(app_with_foxglove):
    c = app_with_foxglove
    with connect(c.get("/api/health").json()["foxglove_url"], subprotocols=["foxglove.sdk.v1"]) as fox:
        channels = {ch["topic"]: ch["id"] for ch in recv_json(fox, "advertise")["channels"]}
        fox.send(
            json.dumps(
                {
                    "op": "subscribe",
                    "subscriptions": [
                        {"id": 5, "channelId": channels["/smasense/events"]},
                        {"id": 6, "channelId": channels["/smasense/samples"]},
                    ],
                }
            )
        )
        recv_messages(fox, 1, {6})                             # subscribed: samples are flowing
        run = c.post("/api/runs", json={"kind": "manual", "params": {}}).json()
        events, in_run = [], []
        while not (any(e.get("event") == "run_started" for e in events) and in_run):
            [(sub, _, body)] = recv_messages(fox, 1, {5, 6})
            if sub == 5:
                events.append(body)
            elif body["run_id"] == run["id"]:
                in_run.append(body)
        c.post(f"/api/runs/{run['id']}/stop")
    started = next(e for e in events if e["event"] == "run_started")
    assert started["run_id"] == run["id"] and in_run[0]["run_id"] == run["id"]


def test_a_non_loopback_bind_needs_the_explicit_flag():
    with pytest.raises(ValueError, match="no authentication"):
        Settings(foxglove_port=8765, foxglove_host="0.0.0.0")
    assert Settings(foxglove_port=8765, foxglove_host="0.0.0.0", foxglove_allow_remote=True).foxglove_host == "0.0.0.0"
    assert Settings(foxglove_port=8765, foxglove_host="::1").foxglove_port == 8765
    r = subprocess.run(
        [sys.executable, "-m", "smasense.cli", "serve", "--foxglove-port", "8765", "--foxglove-host", "0.0.0.0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "--foxglove-allow-remote" in r.stderr


def test_a_rig_with_several_actuators_advertises_its_layouts_columns():
    from smasense.layout import two_limbs
    from smasense.live.foxglove import FoxgloveLive

    layout = two_limbs()
    live = FoxgloveLive("127.0.0.1", 0, layout.columns(), layout.units())
    try:
        with connect(f"ws://127.0.0.1:{live.port}", subprotocols=["foxglove.sdk.v1"]) as fox:
            channels = {ch["topic"]: ch for ch in recv_json(fox, "advertise")["channels"]}
            props = json.loads(channels["/smasense/samples"]["schema"])["properties"]
            assert {"T.limb0_fwd", "R.limb1_rev", "theta.limb1", "F_hat.limb0"} <= set(props)
            assert props["T.limb1_rev"]["description"] == "degC"
            fox.send(
                json.dumps(
                    {"op": "subscribe", "subscriptions": [{"id": 2, "channelId": channels["/smasense/samples"]["id"]}]}
                )
            )
            row = {c: None for c in layout.columns()} | {"t": 1.0, "T.limb0_fwd": 31.5}
            got = []
            for _ in range(100):      # the subscription lands on the server's own time: log until it is seen
                live.samples(7, [row], [None])
                try:
                    got = recv_messages(fox, 1, {2}, timeout=0.2)
                    break
                except TimeoutError:
                    continue
    finally:
        live.stop()
    assert got[0][2]["T.limb0_fwd"] == 31.5 and got[0][2]["run_id"] == 7
