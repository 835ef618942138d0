"""Recording runs through a real server: start, stop, export; and bad input."""

import csv
import io

from smasense.columns import COLUMNS
from tests.waiting import wait_for, wait_samples, wait_ticks

from .wsclient import read_stream, rows


def test_recorded_csv_matches_the_streamed_samples(server):
    import threading

    result, connected = {}, threading.Event()
    reader = threading.Thread(target=lambda: result.update(zip(("hello", "messages"), read_stream(server.ws_url, 30.0,
                              until=lambda ms: any(m.get("event") == "run_ended" for m in ms), connected=connected))))
    reader.start()
    assert connected.wait(10), "the reader connected"
    with server.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        assert run["status"] == "running"
        c.post("/api/rig/output", json={"voltage": 2.0}).raise_for_status()
        wait_samples(c, 40)
        stopped = c.post(f"/api/runs/{run['id']}/stop").json()
        assert stopped["status"] == "stopped"
        reader.join(timeout=10)
        csv_text = c.get(f"/api/runs/{run['id']}/samples", params={"format": "csv"}).text
        listed = c.get("/api/runs").json()
    table = list(csv.reader(io.StringIO(csv_text)))
    assert tuple(table[0]) == COLUMNS
    recorded = [{k: (float(v) if v != "" else None) for k, v in zip(COLUMNS, line)} for line in table[1:]]
    streamed = rows(result["messages"], run["id"])
    assert len(recorded) == stopped["n_samples"] >= 35
    assert recorded == streamed, "every sample of the run recorded, bit for bit"
    assert recorded[0]["t"] == 0.0
    assert max(r["u_nom"] for r in recorded) == 2.0
    assert listed[0]["id"] == run["id"]


def test_parquet_and_json_exports(server):
    import pyarrow.parquet as pq

    with server.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        wait_samples(c, 10)
        c.post(f"/api/runs/{run['id']}/stop")
        table = pq.read_table(io.BytesIO(c.get(f"/api/runs/{run['id']}/samples?format=parquet").content))
        js = c.get(f"/api/runs/{run['id']}/samples?format=json").json()
    assert table.column_names == list(COLUMNS)
    assert table.num_rows == len(js["rows"]) > 5


def test_bad_input_gets_clear_errors_and_the_loop_survives(server):
    with server.client() as c:
        r = c.post("/api/rig/output", json={"voltage": 99})
        assert r.status_code == 422 and "3.2 V" in r.json()["detail"]
        assert c.post("/api/rig/output", json={"voltage": "hot"}).status_code == 422
        assert c.post("/api/rig/output", content=b"{not json").status_code == 422
        assert c.get("/api/runs/9999").status_code == 404
        assert c.post("/api/runs/9999/stop").status_code == 404
        assert c.get("/api/runs/9999/samples").status_code == 404
        assert c.post("/api/runs", json={"kind": "nonsense"}).status_code == 422
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        second = c.post("/api/runs", json={"kind": "manual"})
        assert second.status_code == 409
        c.post(f"/api/runs/{run['id']}/stop")
        after = wait_ticks(c, 5)
        assert after["tick_errors"] == 0


def test_emergency_stop_floors_the_output_and_aborts_the_run(server):
    with server.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post("/api/rig/output", json={"voltage": 2.5})
        wait_for(lambda: c.get("/api/rig").json()["last_sample"]["u_nom"] == 2.5, "the command in the loop")
        c.post("/api/rig/stop").raise_for_status()
        got = c.get(f"/api/runs/{run['id']}").json()
        assert got["status"] == "aborted" and got["end_reason"] == "emergency stop"
        last = wait_ticks(c, 2)["last_sample"]
    assert last["u_nom"] == 0.0 and last["u"] < 0.5 and last["i"] >= 0.19


def test_killed_server_leaves_an_interrupted_run_with_its_samples(start_server, tmp_path):
    import signal

    srv = start_server(args=["--seed", "5"])
    with srv.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        wait_for(lambda: len(c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]) >= 10,
                 "10 samples written to the database", poll_s=0.1)
    srv.stop(signal.SIGKILL)
    again = start_server(db_url=srv.db_url, args=["--seed", "5"])
    with again.client() as c:
        got = c.get(f"/api/runs/{run['id']}").json()
        assert got["status"] == "interrupted"
        assert got["n_samples"] >= 10
        text = c.get(f"/api/runs/{run['id']}/samples").text
    assert len(text.strip().splitlines()) - 1 == got["n_samples"]


def test_api_token_guards_state_changes(start_server):
    srv = start_server(env={"SMASENSE_API_TOKEN": "s3cret"})
    with srv.client() as c:
        assert c.get("/api/rig").status_code == 200
        assert c.post("/api/rig/output", json={"voltage": 1.0}).status_code == 401
        ok = c.post("/api/rig/output", json={"voltage": 1.0}, headers={"Authorization": "Bearer s3cret"})
        assert ok.status_code == 200


def test_page_and_plotly_are_served_locally(shared_server):
    with shared_server.client() as c:
        page = c.get("/")
        assert page.status_code == 200 and 'src="/vendor/plotly.min.js"' in page.text
        assert "http://" not in page.text and "https://" not in page.text
        js = c.head("/vendor/plotly.min.js")
        assert js.status_code == 200 and int(js.headers["content-length"]) > 1_000_000


def test_long_windows_come_decimated_with_their_peaks(start_server):
    """GET /api/runs/{id}/samples and /api/stream/history with t0/t1/max_points: bounded rows, extremes kept."""
    srv = start_server(args=["--sim-speed", "20", "--seed", "12"])
    with srv.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post("/api/rig/output", json={"voltage": 2.4})
        wait_samples(c, 2000)
        done = c.post(f"/api/runs/{run['id']}/stop").json()
        full = c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]
        small = c.get(f"/api/runs/{run['id']}/samples?format=json&max_points=200").json()["rows"]
        assert len(full) == done["n_samples"] and len(small) <= 200
        T_full = [r["T"] for r in full if r["T"] is not None]
        T_small = [r["T"] for r in small if r["T"] is not None]
        assert max(T_small) == max(T_full) and min(T_small) == min(T_full), "peaks survive"
        part = c.get(f"/api/runs/{run['id']}/samples?format=json&t0=10&t1=20").json()["rows"]
        assert part and all(10 <= r["t"] <= 20 for r in part)
        csv_small = c.get(f"/api/runs/{run['id']}/samples?format=csv&max_points=100").text
        assert len(csv_small.strip().splitlines()) - 1 <= 100
        hist = c.get("/api/stream/history?max_points=300").json()
        assert hist["held_rows"] >= len(full) and len(hist["rows"]) <= 300
        assert any(r["run_id"] == run["id"] for r in hist["rows"]) and any(r["run_id"] is None for r in hist["rows"])
        assert max(r["T"] for r in hist["rows"] if r["T"] is not None) >= max(T_full)
        assert c.get(f"/api/runs/{run['id']}/samples?max_points=1").status_code == 422


def test_annotations_automatic_and_by_the_operator_are_stored_and_exported(start_server):
    srv = start_server(args=["--sim-speed", "20", "--seed", "13"])
    with srv.client() as c:
        run = c.post("/api/runs", json={"kind": "manual", "params": {"plate_mm": 20}}).json()
        c.post("/api/rig/output", json={"voltage": 2.6})          # bends into the plate: contact onset
        wait_for(lambda: any(a["kind"] == "contact" for a in c.get(f"/api/runs/{run['id']}/annotations").json()),
                 "a contact marker", timeout_s=60, poll_s=0.2)
        note = c.post(f"/api/runs/{run['id']}/annotations", json={"t": 1.5, "t_end": 3.0, "text": "tapped the bench"})
        assert note.status_code == 201 and note.json()["kind"] == "note"
        assert c.post(f"/api/runs/{run['id']}/annotations", json={"t": 5, "t_end": 2, "text": "x"}).status_code == 422
        assert c.post("/api/runs/424242/annotations", json={"t": 1, "text": "x"}).status_code == 404
        c.post(f"/api/runs/{run['id']}/stop")
        items = c.get(f"/api/runs/{run['id']}/annotations").json()
        kinds = [a["kind"] for a in items]
        assert kinds[0] == "run_start" and kinds[-1] == "run_end" and "note" in kinds and "contact" in kinds
        assert items[-1]["text"].startswith("stopped")
        exported = c.get(f"/api/runs/{run['id']}/samples?format=json").json()
        assert exported["annotations"] == items
        csv_text = c.get(f"/api/runs/{run['id']}/annotations?format=csv").text
        assert csv_text.splitlines()[0] == "t,t_end,kind,text" and '"tapped the bench"' in csv_text
        import io

        import pyarrow.parquet as pq
        meta = pq.read_table(io.BytesIO(c.get(f"/api/runs/{run['id']}/samples?format=parquet").content)).schema.metadata
        assert b"tapped the bench" in meta[b"annotations"]
    srv.stop()
    srv.start()                                                   # found again after a restart
    with srv.client() as c:
        assert c.get(f"/api/runs/{run['id']}/annotations").json() == items


def test_runs_are_listed_by_kind_status_and_date(server):
    from datetime import datetime, timedelta, timezone

    with server.client() as c:
        a = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post(f"/api/runs/{a['id']}/stop")
        b = c.post("/api/runs", json={"kind": "contact_test", "params": {"plate_mm": 30}}).json()
        c.post("/api/rig/stop")                                        # aborts it
        ids = lambda **q: [r["id"] for r in c.get("/api/runs", params=q).json()]    # noqa: E731
        assert ids() == [b["id"], a["id"]]
        assert ids(kind="manual") == [a["id"]]
        assert ids(status="aborted") == [b["id"]] and ids(status="stopped") == [a["id"]]
        today = datetime.now(timezone.utc).date()
        assert ids(since=str(today)) == [b["id"], a["id"]]
        assert ids(until=str(today)) == [] and ids(since=str(today + timedelta(days=1))) == []
        assert ids(since=(datetime.now(timezone.utc) + timedelta(hours=1)).isoformat()) == []
        assert c.get("/api/runs", params={"kind": "nonsense"}).status_code == 422
        assert c.get("/api/runs", params={"since": "yesterday"}).status_code == 422


def test_each_run_kinds_params_schema_is_in_the_openapi_document(shared_server):
    from smasense.experiments.requests import RUN_PARAMS

    with shared_server.client() as c:
        doc = c.get("/openapi.json").json()
    schemas = doc["components"]["schemas"]
    by_kind = schemas["RunCreate"]["properties"]["params"]["x-params-by-kind"]
    assert set(by_kind) == set(RUN_PARAMS)
    babbling = schemas[by_kind["babbling"]["$ref"].split("/")[-1]]
    assert babbling["properties"]["hold_s"]["default"] == 60.0 and babbling["properties"]["hold_s"]["maximum"] == 3600.0
    assert "InlineThermalModel" in schemas, "nested models come along"
    assert schemas["CampaignCreate"]["properties"]["params"]["x-params"] == by_kind["babbling"]
