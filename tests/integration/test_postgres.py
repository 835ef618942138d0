"""The multi-rig path: PostgreSQL shared by several servers, each with its own rig id.

(Storage itself runs on PostgreSQL too: tests/unit/test_storage.py is parametrised over both databases.)"""

from tests.waiting import wait_samples


def test_two_rigs_share_one_database(start_server, postgres_url):
    a = start_server(db_url=postgres_url, args=["--rig-id", "bench-a", "--seed", "1"])
    b = start_server(db_url=postgres_url, args=["--rig-id", "bench-b", "--seed", "2"])
    with a.client() as ca, b.client() as cb:
        ra = ca.post("/api/runs", json={"kind": "manual"}).json()
        rb = cb.post("/api/runs", json={"kind": "manual"}).json()
        assert ra["id"] != rb["id"] and ra["rig_id"] == "bench-a" and rb["rig_id"] == "bench-b"
        wait_samples(ca, 11)                                                      # rig a has recorded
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
