"""Storage on both databases it supports (SQLite, and PostgreSQL for the multi-rig path): samples,
run states and their transitions, interrupted runs, the recorder, and schema migrations."""

import csv
import io

import pytest
from sqlalchemy import create_engine, inspect, text

from smasense.columns import COLUMNS
from smasense.datasets.exports import csv_lines
from smasense.lifecycle import IllegalTransition, RunStatus
from smasense.storage import Storage, migrate


def test_a_run_with_its_own_layout_keeps_every_named_column(storage_url):
    import numpy as np

    from smasense.layout import two_limbs

    st = Storage(storage_url)
    cols = two_limbs().columns()
    run = st.create_run("manual", {}, {"kind": "sim", "layout": two_limbs().public()}, columns=cols)
    assert run["columns"] == list(cols)

    def sample(k):
        return {"t": k * 0.01, "T.limb0_fwd": 25.0 + k, "T.limb1_rev": 30.0 - k, "theta.limb1": k / 10,
                "R.limb0_rev": None, "contact.limb0": float("nan")}

    for start, n in ((0, 100), (100, 150), (250, 33)):          # the recorder's batches, of any size
        assert st.insert_samples([(run["id"], k, sample(k)) for k in range(start, start + n)]) == n
    assert st.count_samples(run["id"]) == 283
    assert st.finish_run(run["id"], RunStatus.COMPLETED, None)["n_samples"] == 283
    a = st.sample_arrays(run["id"])
    assert set(a) == set(cols)
    assert np.array_equal(a["T.limb0_fwd"], 25.0 + np.arange(283)) and a["theta.limb1"][282] == 28.2
    assert np.isnan(a["R.limb0_rev"]).all() and np.isnan(a["contact.limb0"]).all()
    got = st.samples(run["id"])
    assert len(got) == 283 and list(got[5]) == list(cols) and got[5]["T.limb1_rev"] == 25.0
    assert got[5]["R.limb0_rev"] is None and got[5]["contact.limb0"] is None
    assert tuple(next(csv.reader(io.StringIO("".join(csv_lines(got, cols)))))) == cols
    # an import is one transaction, in blocks
    imported = st.import_run("imported", {}, [sample(k) for k in range(25_001)], columns=cols)
    assert imported["n_samples"] == 25_001 and len(st.sample_arrays(imported["id"])["t"]) == 25_001
    # a one-coil run still has the contract's columns, in the samples table
    plain = st.create_run("manual", {}, {"kind": "sim"}, columns=COLUMNS)
    assert plain["columns"] == list(COLUMNS) and st.columns_of(plain["id"]) is None
    with pytest.raises(ValueError, match="consecutive"):
        st.insert_samples([(run["id"], 400, sample(1)), (run["id"], 402, sample(2))])
    with pytest.raises(ValueError, match="start with t"):
        st.create_run("manual", {}, {}, columns=["T.a", "t"])
    st.close()


def test_samples_round_trip_and_csv_headers(storage_url):
    st = Storage(storage_url)
    run = st.create_run("manual", {}, {"kind": "sim"})
    rows = [(run["id"], k, {"t": k * 0.05, "T": 25.0 + k, "R": 1.8, "contact": None}) for k in range(2000)]
    st.insert_samples(rows)
    got = st.samples(run["id"])
    assert len(got) == 2000 and [g["T"] for g in got[:10]] == [25.0 + k for k in range(10)]
    assert got[3]["t"] == 0.15000000000000002 and got[0]["contact"] is None
    text_ = "".join(csv_lines(got))
    reader = csv.reader(io.StringIO(text_))
    assert tuple(next(reader)) == COLUMNS
    assert float(next(reader)[COLUMNS.index("T")]) == 25.0
    st.close()


def test_active_runs_become_interrupted_keeping_their_samples(storage_url):
    st = Storage(storage_url)
    run = st.create_run("manual", {}, {}, rig_id="a")
    other = st.create_run("manual", {}, {}, rig_id="b")
    st.insert_samples([(run["id"], k, {"t": float(k)}) for k in range(5)])
    st.close()
    st = Storage(storage_url)   # the next start of rig a
    assert st.mark_interrupted("a") == [run["id"]]
    again = st.get_run(run["id"])
    assert again["status"] == "interrupted" and again["n_samples"] == 5
    assert st.get_run(other["id"])["status"] == "running", "another rig's run is not touched"
    st.close()


def test_run_states_follow_their_transitions(storage_url):
    st = Storage(storage_url)
    run = st.create_run("manual", {}, {})
    st.insert_samples([(run["id"], k, {"t": float(k)}) for k in range(3)])
    done = st.finish_run(run["id"], RunStatus.STOPPED, "stopped by user")
    assert done["status"] == "stopped" and done["n_samples"] == 3
    with pytest.raises(IllegalTransition, match="stopped -> completed"):
        st.finish_run(run["id"], RunStatus.COMPLETED, "late plan")
    assert st.get_run(run["id"])["end_reason"] == "stopped by user", "a final state is never overwritten"
    with pytest.raises(ValueError):
        st.create_run("manual", {}, {}, status="aborted")
    assert st.mark_interrupted() == [], "ended runs are not interrupted"
    st.close()


def test_recorder_retries_a_failing_write_and_loses_nothing(storage_url):
    from smasense.storage.recorder import Recorder

    st = Storage(storage_url)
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


def _pre_migration_database(url: str) -> None:
    """A database as smasense made it before migrations: revision 0001's tables, no alembic_version."""
    engine = create_engine(url)
    with engine.begin() as conn:
        from alembic import command

        cfg = migrate._config(conn)
        command.upgrade(cfg, "0001")
        conn.execute(text("DROP TABLE alembic_version"))
        conn.execute(text("INSERT INTO runs (kind, status, created_at, params, rig, n_samples, rig_id) "
                          "VALUES ('manual', 'completed', '2026-01-01 00:00:00', '{}', '{}', 2, 'default')"))
        conn.execute(
            text("INSERT INTO samples (run_id, idx, t_s, temp_c) VALUES (1, 0, 0.0, 25.0), (1, 1, 0.05, 25.5)")
        )
        conn.execute(
            text(
                'INSERT INTO thermal_models (created_at, a1, a2, a3, dt_s, "rmse_C", n_pairs, run_ids, u_unit, extra) '
                "VALUES ('2026-01-01 00:00:00', 0.998, 0.1, 0.0, 0.05, 0.2, 100, '[1]', 'V', '{}')"
            )
        )
    engine.dispose()


def test_an_old_database_is_upgraded_in_place_keeping_its_data(storage_url):
    _pre_migration_database(storage_url)
    st = Storage(storage_url)
    assert migrate.current_revision(st.engine) == migrate.head_revision()
    assert st.get_run(1)["status"] == "completed" and [s["T"] for s in st.samples(1)] == [25.0, 25.5]
    model = st.get_thermal_model(1)
    assert model["input"] == "V" and model["a1"] == 0.998, "old thermal models were fitted in volts"
    assert st.set_supervisor("default", 1, 110.0, 0.8)["T_max"] == 110.0
    assert st.get_supervisor("default")["thermal_model_id"] == 1
    tables = set(inspect(st.engine).get_table_names())
    assert {"runs", "samples", "thermal_models", "models", "supervisors", "alembic_version"} <= tables
    st.close()
    again = Storage(storage_url)                 # a second start changes nothing
    assert again.get_supervisor("default")["gamma"] == 0.8
    again.close()


def test_a_one_coil_rigs_older_supervisor_key_is_moved_to_its_actuators_by_migration(tmp_path):
    """Revision 0007: ``<rig_id>`` becomes ``<rig_id>/coil``; where both were stored the per-actuator row (what
    start-up restored) stays; a per-actuator key of any layout is untouched; nothing else is lost."""
    from alembic import command

    url = f"sqlite:///{tmp_path / 'k.db'}"
    engine = create_engine(url)
    with engine.begin() as conn:
        command.upgrade(migrate._config(conn), "0006")
        conn.execute(text(
            'INSERT INTO thermal_models (created_at, a1, a2, a3, dt_s, "rmse_C", n_pairs, run_ids, u_unit, extra, '
            "input) VALUES ('2026-01-01 00:00:00', 0.998, 0.1, 0.0, 0.05, 0.2, 100, '[]', 'V', '{}', 'V')"))
        for key, T_max in (("default", 95.0), ("bench2", 90.0), ("bench2/coil", 85.0), ("pair/fwd", 80.0)):
            conn.execute(text('INSERT INTO supervisors (rig_id, thermal_model_id, "T_max", gamma, lead_s, '
                              f"activated_at) VALUES ('{key}', 1, {T_max}, 0.8, 0.0, '2026-01-01 00:00:00')"))
    engine.dispose()
    st = Storage(url)                            # upgraded to the head at start
    try:
        assert migrate.current_revision(st.engine) == migrate.head_revision()
        assert st.get_supervisor("default") is None and st.get_supervisor("default/coil")["T_max"] == 95.0
        assert st.get_supervisor("bench2") is None and st.get_supervisor("bench2/coil")["T_max"] == 85.0
        assert st.get_supervisor("pair/fwd")["T_max"] == 80.0
    finally:
        st.close()


def test_each_migration_states_its_own_columns(tmp_path, monkeypatch):
    """A revision is history: it must not read today's column list, or a new column would change what
    revision 0001 creates on a fresh database and collide with the revision that adds it."""
    import ast

    from alembic import command

    versions = migrate.SCRIPTS / "versions"
    for path in versions.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [node.module or ""] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]
                assert not any(n.startswith("smasense") for n in names), f"{path.name} imports {names}"
    # and it holds when the live list grows: 0001 makes the same samples table whatever COLUMNS says
    monkeypatch.setattr("smasense.columns.COLUMNS", (*COLUMNS, "a_column_of_the_future"))
    engine = create_engine(f"sqlite:///{tmp_path / 'r.db'}")
    with engine.begin() as conn:
        command.upgrade(migrate._config(conn), "0001")
    cols = {c["name"] for c in inspect(engine).get_columns("samples")}
    engine.dispose()
    assert cols == {"run_id", "idx", "t_s", "u_nom", "u", "V", "i", "R", "temp_c", "theta", "setpoint",
                    "F_ext", "F_sma", "F_sma_hat", "F_hat", "contact"}
