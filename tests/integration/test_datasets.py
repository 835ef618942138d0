"""POST /api/datasets: recordings in, runs of kind 'imported' out; bad files leave nothing behind."""

import io

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from smasense.columns import COLUMNS
from tests.waiting import wait_samples

GOOD = "t,T,theta,V,i,F_ext\n0.0,25.0,0.1,0.4,0.2,0.0\n0.05,25.25,0.2,0.4,0.21,0.001\n0.1,25.5,,0.4,0.2,\n"


def post(c, name, data, **form):
    return c.post("/api/datasets", files={"file": (name, data)}, data=form)


def test_csv_with_V_and_i_imports_and_R_is_derived(server):
    with server.client() as c:
        r = post(c, "bench.csv", GOOD.encode())
        assert r.status_code == 201, r.text
        run = r.json()
        assert run["kind"] == "imported" and run["status"] == "completed" and run["n_samples"] == 3
        got = c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]
    assert got[0]["R"] == pytest.approx(2.0) and got[1]["R"] == pytest.approx(0.4 / 0.21)
    assert got[2]["theta"] is None and got[2]["F_ext"] is None
    assert list(got[0]) == list(COLUMNS)


def test_parquet_imports(server):
    table = pa.table({"t": [0.0, 0.1, 0.2], "T": [30.0, 31.0, 32.0], "theta": [1.0, 2.0, 3.0], "R": [1.8, 1.79, 1.78]})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    with server.client() as c:
        r = post(c, "x.parquet", buf.getvalue())
        assert r.status_code == 201, r.text
        rows = c.get(f"/api/runs/{r.json()['id']}/samples?format=json").json()["rows"]
    assert [x["R"] for x in rows] == [1.8, 1.79, 1.78]


@pytest.mark.parametrize("name,data,needle", [
    ("a.csv", b"t,T,R\n0,25,1.8\n0.1,25,1.8\n", "theta"),
    ("a.csv", b"t,T,theta\n0,25,1\n0.1,25,1\n", "R"),
    ("a.csv", b"t,T,theta,R\n0,25,1,1.8\n0.1,hot,1,1.8\n", "line 3, column 'T'"),
    ("a.csv", b"t,T,theta,R\n0,25,1,1.8\n0.1,25,1\n", "line 3"),
    ("a.csv", b"t,T,theta,R\n0,25,1,1.8\n0,25,1,1.8\n", "must increase"),
    ("a.csv", b"t,T,theta,R\n0,25,1,1.8\n", "at least 2"),
    ("a.csv", b"", "empty"),
    ("a.csv", b"t,T,theta,R\n0,25,1,1.8\n0.1,inf,1,1.8\n", "not finite"),
    ("a.csv", b"\xff\xfe\x00garbage", "UTF-8"),
    ("a.parquet", b"PAR1 not really", "Parquet"),
])
def test_bad_files_get_a_4xx_naming_the_problem_and_leave_nothing(shared_server, name, data, needle):
    with shared_server.client() as c:
        before = len(c.get("/api/runs").json())
        r = post(c, name, data)
        assert r.status_code == 422, r.text
        assert needle in r.json()["detail"], r.json()
        assert len(c.get("/api/runs").json()) == before


def test_an_exported_run_reimports_identically(server):
    with server.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post("/api/rig/output", json={"voltage": 1.5})
        wait_samples(c, 20)
        c.post(f"/api/runs/{run['id']}/stop")
        csv_text = c.get(f"/api/runs/{run['id']}/samples?format=csv").content
        back = post(c, "again.csv", csv_text).json()
        a = c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]
        b = c.get(f"/api/runs/{back['id']}/samples?format=json").json()["rows"]
    for ra, rb in zip(a, b):
        for k in ("t", "T", "theta", "R", "u"):
            assert ra[k] == rb[k]


def test_the_emergency_stop_answers_while_a_large_file_is_parsed(shared_server, tmp_path):
    """Issue 35: one upload stalled the loop, its watchdog and POST /api/rig/stop for 6.5 s. The file is
    now parsed in the import worker process: during the parse the stop answers, the run it aborts ends
    at the floor, and the hostile header line is refused without being evaluated."""
    import threading

    from tests.ezloophw_synth import write

    big = write(tmp_path / "big.csv", 60_000)
    hostile = write(tmp_path / "hostile.csv", 10, ctrl_params="{'kp': [" + ",".join(["0.008"] * 2_000_000) + "]}")
    with shared_server.client(timeout=120) as c:
        r = c.post("/api/datasets", files={"file": ("hostile.csv", hostile.read_bytes(), "text/csv")})
        assert r.status_code == 422 and "line 2" in r.json()["detail"], r.text
        answers: dict = {}

        def upload():
            with shared_server.client(timeout=300) as up:
                answers["upload"] = up.post("/api/datasets", files={"file": ("big.csv", big.read_bytes(), "text/csv")})

        run = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post("/api/rig/output", json={"voltage": 1.5})
        uploading = threading.Thread(target=upload)
        uploading.start()
        stops = []
        while uploading.is_alive() and len(stops) < 3:
            stop = c.post("/api/rig/stop")
            assert stop.status_code == 200, stop.text
            stops.append((stop.json(), uploading.is_alive()))
            c.post("/api/rig/output", json={"voltage": 1.5})
        uploading.join(timeout=300)
        assert any(alive for _, alive in stops), "a stop answered while the upload was being parsed"
        assert stops[0][0]["aborted_run_id"] == run["id"]
        assert answers["upload"].status_code == 201, answers["upload"].text
        assert answers["upload"].json()["n_samples"] == 60_000
        c.post("/api/rig/output", json={"voltage": 0.0})
