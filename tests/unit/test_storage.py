import csv
import io

from smasense.columns import COLUMNS
from smasense.storage import Storage
from smasense.storage.export import csv_lines


def test_samples_round_trip_and_csv_headers(tmp_path):
    st = Storage(f"sqlite:///{tmp_path / 'x.db'}")
    run = st.create_run("manual", {}, {"kind": "sim"})
    rows = [(run["id"], k, {"t": k * 0.05, "T": 25.0 + k, "R": 1.8, "contact": None}) for k in range(10)]
    st.insert_samples(rows)
    got = st.samples(run["id"])
    assert [g["T"] for g in got] == [25.0 + k for k in range(10)]
    assert got[3]["t"] == 0.15000000000000002 and got[0]["contact"] is None
    text = "".join(csv_lines(got))
    reader = csv.reader(io.StringIO(text))
    assert tuple(next(reader)) == COLUMNS
    assert float(next(reader)[COLUMNS.index("T")]) == 25.0
    st.close()


def test_active_runs_become_interrupted_keeping_their_samples(tmp_path):
    url = f"sqlite:///{tmp_path / 'x.db'}"
    st = Storage(url)
    run = st.create_run("manual", {}, {})
    st.insert_samples([(run["id"], k, {"t": float(k)}) for k in range(5)])
    st.close()
    st = Storage(url)   # the next start
    assert st.mark_interrupted() == [run["id"]]
    again = st.get_run(run["id"])
    assert again["status"] == "interrupted" and again["n_samples"] == 5
    st.close()


def test_recorder_retries_a_failing_write_and_loses_nothing(tmp_path):
    from smasense.storage.recorder import Recorder

    st = Storage(f"sqlite:///{tmp_path / 'x.db'}")
    run = st.create_run("manual", {}, {})
    real = st.insert_samples
    failures = {"left": 2}

    def flaky(rows):
        if failures["left"]:
            failures["left"] -= 1
            raise RuntimeError("database is locked")
        return real(rows)

    st.insert_samples = flaky
    rec = Recorder(st, batch_rows=10)
    rec.RETRIES_S = (0.01, 0.01, 0.01)
    for k in range(25):
        assert rec.submit(run["id"], k, {"t": k * 0.05})
    assert rec.flush(timeout_s=10)
    rec.close()
    assert st.count_samples(run["id"]) == 25 and rec.errors == 2 and rec.dropped == 0
    st.close()
