"""The multi-rig path: PostgreSQL shared by several servers, each with its own rig id."""

import time

import pytest

from smasense.storage import Storage


def test_storage_round_trip_on_postgres(postgres_url):
    st = Storage(postgres_url)
    run = st.create_run("manual", {"a": 1}, {"kind": "sim"}, rig_id="pg-unit")
    st.insert_samples([(run["id"], k, {"t": k * 0.05, "T": 25.0 + k, "R": 1.8}) for k in range(2000)])
    got = st.samples(run["id"])
    assert len(got) == 2000 and got[1999]["T"] == 25.0 + 1999 and got[10]["t"] == pytest.approx(0.5)
    assert st.mark_interrupted("someone-else") == []
    assert st.mark_interrupted("pg-unit") == [run["id"]]
    assert st.get_run(run["id"])["n_samples"] == 2000
    st.close()


def test_two_rigs_share_one_database(start_server, postgres_url):
    a = start_server(db_url=postgres_url, args=["--rig-id", "bench-a", "--seed", "1"])
    b = start_server(db_url=postgres_url, args=["--rig-id", "bench-b", "--seed", "2"])
    with a.client() as ca, b.client() as cb:
        ra = ca.post("/api/runs", json={"kind": "manual"}).json()
        rb = cb.post("/api/runs", json={"kind": "manual"}).json()
        assert ra["id"] != rb["id"] and ra["rig_id"] == "bench-a" and rb["rig_id"] == "bench-b"
        time.sleep(1.0)
        cb.post(f"/api/runs/{rb['id']}/stop")
        # restarting rig b must not touch rig a's running run
        b.stop()
        b.start()
        assert ca.get(f"/api/runs/{ra['id']}").json()["status"] == "running"
        ca.post(f"/api/runs/{ra['id']}/stop")
        mine = [r["id"] for r in ca.get("/api/runs", params={"rig_id": "bench-a"}).json()]
        everyone = [r["id"] for r in cb.get("/api/runs").json()]
        assert ra["id"] in mine and rb["id"] not in mine and {ra["id"], rb["id"]} <= set(everyone)
        text = cb.get(f"/api/runs/{ra['id']}/samples?format=csv").text
        assert len(text.splitlines()) - 1 == ca.get(f"/api/runs/{ra['id']}").json()["n_samples"] > 10
