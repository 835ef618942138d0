"""Exports a researcher opens elsewhere: MCAP (Foxglove, PlotJuggler) read back with the ``mcap``
reader and a MATLAB file read back with ``scipy.io.loadmat``, both against the CSV export of the
same run; the field-name rule for a layout's columns; ``smasense export`` and the REST route."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest
from mcap.reader import make_reader
from scipy.io import loadmat

from smasense.datasets.exports import csv_lines, write_run
from smasense.datasets.matlab import field_name, field_names
from smasense.datasets.mcap_export import SAMPLES_TOPIC, run_start_ns
from smasense.datasets.run_export import run_export
from smasense.errors import ParamError
from smasense.experiments.requests import start_experiment
from smasense.live.broadcast import Broadcaster
from smasense.live.session import Session
from smasense.rig.base import SimClock
from smasense.rig.sim import SimulatedRig
from smasense.storage import Storage
from tests.fitting import calibrated_contact_model
from tests.forkserver import run_cli


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A database with a live babbling run on a plate that ran an active, calibrated contact model,
    and an operator's note over a range of it."""
    tmp = tmp_path_factory.mktemp("exports")
    url = f"sqlite:///{tmp / 'lab.db'}"
    storage = Storage(url)
    model = calibrated_contact_model(
        storage, T_max=110.0, duration_s=150.0, hold_s=25.0, seed=2, degree=2, shuffle=False
    )
    session = Session(SimulatedRig(seed=3, clock=SimClock(None)), storage, Broadcaster())
    run = start_experiment(session, "babbling", {"T_max": 110.0, "plate_mm": 20.0, "duration_s": 60.0, "hold_s": 15.0,
                                                 "seed": 3})
    session.start()
    assert session.runs.wait_closed(run["id"], 120)
    session.close()
    storage.add_annotations(run["id"], [{"t": 10.0, "t_end": 20.0, "kind": "note", "text": 'pressed "gently", twice'}])
    yield {"url": url, "storage": storage, "run_id": run["id"], "model_id": model["id"], "tmp": tmp}
    storage.close()


def csv_rows(storage, run_id) -> tuple[list[str], list[list[float | None]]]:
    text = "".join(csv_lines(storage.iter_samples(run_id), tuple(storage.get_run(run_id)["columns"])))
    header, *rows = list(csv.reader(io.StringIO(text)))
    return header, [[float(v) if v else None for v in row] for row in rows]


def export_bytes(storage, run_id, fmt) -> bytes:
    out = io.BytesIO()
    write_run(run_export(storage, run_id), fmt, out)
    return out.getvalue()


def test_mcap_holds_every_sample_in_order_as_the_csv_and_the_annotations_as_events(lab):
    storage, run_id = lab["storage"], lab["run_id"]
    header, rows = csv_rows(storage, run_id)
    run = storage.get_run(run_id)
    notes = storage.list_annotations(run_id)
    assert len(rows) == run["n_samples"] > 1000 and {a["kind"] for a in notes} >= {"note", "setpoint"}

    data = export_bytes(storage, run_id, "mcap")
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    samples, events = [], []
    for schema, channel, message in reader.iter_messages(log_time_order=False):   # file order
        body = json.loads(message.data)
        assert message.publish_time == message.log_time
        (samples if channel.topic == SAMPLES_TOPIC else events).append((message, body, schema))
    start = run_start_ns(run)
    assert [m.sequence for m, _, _ in samples] == list(range(len(rows)))
    for (message, body, schema), row in zip(samples, rows, strict=True):
        assert list(body) == header and [body[c] for c in header] == row       # bit for bit, None for missing
        assert message.log_time == start + round(body["t"] * 1e9)
    assert samples[0][2].encoding == "jsonschema"
    props = json.loads(samples[0][2].data)["properties"]
    assert list(props) == header and props["T"]["description"] == "degC" and props["F_ext"]["description"] == "N"
    assert [(b["t"], b["t_end"], b["kind"], b["text"]) for _, b, _ in events] == \
        [(a["t"], a["t_end"], a["kind"], a["text"]) for a in notes]
    # events interleaved with the samples in time order: in the file's own order log times never go back
    note = next(m for m, b, _ in events if b["kind"] == "note")
    assert note.log_time == start + 10 * 10**9
    file_order = [m.log_time for _, _, m in make_reader(io.BytesIO(data)).iter_messages(log_time_order=False)]
    assert file_order == sorted(file_order)
    # read front to back as a stream (no seeking, no summary), every CRC checked, as a streaming reader would
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    streamed = [
        r
        for r in StreamReader(io.BytesIO(data), skip_magic=False, emit_chunks=False, validate_crcs=True).records
        if isinstance(r, Message)
    ]
    assert len(streamed) == len(samples) + len(events)


def test_mcap_metadata_attachment_and_zstd_chunks(lab):
    storage, run_id = lab["storage"], lab["run_id"]
    reader = make_reader(io.BytesIO(export_bytes(storage, run_id, "mcap")))
    meta = {m.name: m.metadata for m in reader.iter_metadata()}
    run = storage.get_run(run_id)
    assert json.loads(meta["run"]["params"]) == run["params"] and meta["run"]["kind"] == "babbling"
    assert json.loads(meta["rig"]["description"]) == run["rig"]
    assert json.loads(meta["thermal_model"]["json"]) == run["thermal_model"]
    assert json.loads(meta["estimator"]["json"])["limbs"]["limb"]["contact_force_model_id"] == lab["model_id"]
    assert meta["units"]["R"] == "ohm"
    attachments = list(reader.iter_attachments())
    assert [a.name for a in attachments] == [f"smasense_model_{lab['model_id']}.json"]
    doc = json.loads(attachments[0].data)
    assert doc == storage.get_model(lab["model_id"])["document"] and doc["format"] == "smasense-model/1"
    summary = reader.get_summary()
    assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert summary.statistics.message_count == run["n_samples"] + len(storage.list_annotations(run_id))


def test_mat_round_trip_against_the_csv(lab):
    storage, run_id = lab["storage"], lab["run_id"]
    header, rows = csv_rows(storage, run_id)
    mat = loadmat(io.BytesIO(export_bytes(storage, run_id, "mat")), simplify_cells=True)
    s = mat["smasense_run"]
    assert list(s["columns"]) == header == list(s["fields"])        # one coil: bare names are legal already
    for j, c in enumerate(header):
        want = np.array([math.nan if r[j] is None else r[j] for r in rows])
        np.testing.assert_array_equal(s[c], want)                   # exact, NaN where missing
    assert s["units"]["T"] == "degC" and s["units"]["contact"] == "-"
    notes = storage.list_annotations(run_id)
    assert list(s["annotations"]["text"]) == [a["text"] for a in notes]
    assert np.isnan(s["annotations"]["t_end"]).sum() == sum(a["t_end"] is None for a in notes)
    assert json.loads(s["meta"]["params_json"]) == storage.get_run(run_id)["params"]


def test_matlab_field_names_follow_the_stated_rule_and_a_clash_is_refused():
    assert field_name("T.limb0_fwd") == "T__limb0_fwd" and field_name("theta.limb1") == "theta__limb1"
    assert field_name("F_sma_hat") == "F_sma_hat" and field_name("2nd-coil") == "x2nd_coil"
    with pytest.raises(ParamError, match="both make the MATLAB field 'T__a'"):
        field_names(("T.a", "T__a"))
    with pytest.raises(ParamError, match="at most 63"):
        field_name("T." + "x" * 70)


def test_a_layout_run_exports_its_dotted_columns_to_mcap_and_mat(tmp_path):
    storage = Storage(f"sqlite:///{tmp_path / 'pair.db'}")
    cols = ("t", "T.fwd", "T.rev", "theta")
    rows = [
        {"t": k * 0.05, "T.fwd": 25.0 + k, "T.rev": None if k == 1 else 30.0 - k, "theta": 0.5 * k} for k in range(5)
    ]
    run = storage.import_run(
        "imported", {}, rows, columns=cols, units={"t": "s", "T.fwd": "degC", "T.rev": "degC", "theta": "deg"}
    )
    mat = loadmat(io.BytesIO(export_bytes(storage, run["id"], "mat")), simplify_cells=True)["smasense_run"]
    assert list(mat["fields"]) == ["t", "T__fwd", "T__rev", "theta"] and list(mat["columns"]) == list(cols)
    np.testing.assert_array_equal(mat["T__rev"], [30.0, math.nan, 28.0, 27.0, 26.0])
    assert mat["units"]["T__fwd"] == "degC"
    bodies = [
        json.loads(m.data)
        for _, _, m in make_reader(io.BytesIO(export_bytes(storage, run["id"], "mcap"))).iter_messages()
    ]
    assert bodies == [{c: r.get(c) for c in cols} for r in rows]
    storage.close()


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    """``smasense ARGV`` in this process (its exit code, stdout, stderr): what the console script runs."""
    from smasense.cli import main

    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_the_cli_writes_each_format_and_an_unknown_run_leaves_no_file(lab, capsys):
    tmp, url, run_id = lab["tmp"], lab["url"], lab["run_id"]
    for suffix in ("mcap", "mat", "csv", "parquet"):
        code, out, err = cli(capsys, "export", str(run_id), "--out", str(tmp / f"run.{suffix}"), "--db", url)
        assert code == 0, err
        assert f"{lab['storage'].get_run(run_id)['n_samples']} samples, {suffix}" in out
    header, rows = csv_rows(lab["storage"], run_id)
    assert (tmp / "run.csv").read_text().splitlines()[0] == ",".join(header)
    n = sum(1 for _, c, _ in make_reader(open(tmp / "run.mcap", "rb")).iter_messages() if c.topic == SAMPLES_TOPIC)
    assert n == len(rows)
    bad = tmp / "nothing.mcap"
    code, _, err = cli(capsys, "export", "999", "--out", str(bad), "--db", url)
    assert code == 2 and "999" in err and not bad.exists() and not list(tmp.glob("*.partial"))
    code, _, err = cli(capsys, "export", str(run_id), "--out", str(tmp / "x.txt"), "--db", url)
    assert code == 2 and "--format" in err
    # the console script itself, once
    r = run_cli(["export", str(run_id), "--out", str(tmp / "once.mat"), "--db", url], timeout=120)
    assert r.returncode == 0 and "samples, mat" in r.stdout, r.stderr


def test_the_rest_route_serves_mcap_and_mat_and_a_window(lab):
    from fastapi.testclient import TestClient

    from smasense.api import create_app
    from smasense.config import Settings

    run_id = lab["run_id"]
    with TestClient(create_app(Settings(db_url=lab["url"], rate_hz=20.0))) as c:
        r = c.get(f"/api/runs/{run_id}/samples?format=mcap")
        assert r.status_code == 200 and r.headers["content-type"] == "application/x-mcap"
        assert f'smasense-run-{run_id}.mcap' in r.headers["content-disposition"]
        assert r.content == export_bytes(lab["storage"], run_id, "mcap")
        r = c.get(f"/api/runs/{run_id}/samples?format=mat&t0=10&t1=20")
        s = loadmat(io.BytesIO(r.content), simplify_cells=True)["smasense_run"]
        assert s["t"].min() >= 10.0 and s["t"].max() <= 20.0 and len(s["t"]) == 201
        r = c.get(f"/api/runs/{run_id}/samples?format=mcap&max_points=100")
        n = sum(1 for _, ch, _ in make_reader(io.BytesIO(r.content)).iter_messages() if ch.topic == SAMPLES_TOPIC)
        assert 50 <= n <= 100


def test_export_and_import_show_progress_when_asked_and_never_with_quiet(lab, capsys):
    tmp, url, run_id = lab["tmp"], lab["url"], lab["run_id"]
    n = lab["storage"].get_run(run_id)["n_samples"]
    code, _, err = cli(capsys, "export", str(run_id), "--out", str(tmp / "p.csv"), "--db", url, "--progress")
    assert code == 0 and "100%" in err and f"{n}/{n}" in err
    code, _, err = cli(capsys, "export", str(run_id), "--out", str(tmp / "q.csv"), "--db", url, "--progress", "--quiet")
    assert code == 0 and err == ""
    code, _, err = cli(capsys, "export", str(run_id), "--out", str(tmp / "r.csv"), "--db", url)   # not a terminal
    assert code == 0 and err == ""
    code, _, err = cli(capsys, "import", str(tmp / "p.csv"), "--db", url, "--progress")
    assert code == 0 and "importing p.csv" in err and "100%" in err
    (tmp / "wide.csv").write_text("t,T,theta,R\n0,25,1,1.8\n0.05,25,1," + "1" * 200_000 + "\n")
    code, _, err = cli(capsys, "import", str(tmp / "wide.csv"), "--db", url, "--quiet")
    assert code == 2 and "not readable as CSV" in err and "Traceback" not in err, err   # issue 35: was a traceback


def test_mcap_is_written_chunk_by_chunk_while_the_samples_are_read():
    """Bounded memory: the file grows as the iterator is consumed (bench/export_bench.py measures a 24-h run)."""
    from smasense.datasets.run_export import RunExport

    n, consumed, seen_at_write = 60_000, 0, []

    def samples():
        nonlocal consumed
        for k in range(n):
            consumed += 1
            yield {"t": k * 0.05, "T": 25.0 + (k % 1000) * 0.01, "R": 1.8 - (k % 777) * 1e-4, "theta": (k % 400) * 0.1}

    class Out(io.BytesIO):
        def write(self, b):
            seen_at_write.append(consumed)
            return super().write(b)

    run = {
        "id": 1,
        "kind": "babbling",
        "status": "completed",
        "started_at": "2026-12-15T10:00:00Z",
        "params": {},
        "rig": {},
    }
    export = RunExport(run=run, columns=("t", "T", "R", "theta"), units={"t": "s"}, annotations=[], models=[],
                       samples=samples())
    assert write_run(export, "mcap", Out()) == n
    during = sorted({c for c in seen_at_write if 0 < c < n})
    assert len(during) >= 3 and during[0] < n / 2, during      # several chunks flushed before the end


def test_a_mat_export_is_bounded_in_size_and_built_one_at_a_time(lab, monkeypatch):
    """Issue 35: four concurrent .mat exports of a long run took the server from 478 to 2,075 MiB. A .mat
    export now holds at most MAX_MAT_CELLS values, and at most one is built at once."""
    from smasense import limits
    from smasense.datasets import matlab
    from smasense.errors import Busy

    storage, run_id = lab["storage"], lab["run_id"]
    n, cols = storage.get_run(run_id)["n_samples"], len(storage.get_run(run_id)["columns"])
    monkeypatch.setattr(limits, "MAX_MAT_CELLS", n * cols - 1)
    with pytest.raises(ParamError, match="holds at most"):
        export_bytes(storage, run_id, "mat")
    assert export_bytes(storage, run_id, "mcap"), "MCAP streams any length"
    monkeypatch.setattr(limits, "MAX_MAT_CELLS", n * cols)
    monkeypatch.setattr(limits, "MAT_WAIT_S", 0.0)
    assert matlab._BUILDING.acquire(blocking=False), "no other build holds the turn"
    try:                                        # a build in progress: the next one waits, here not at all
        with pytest.raises(Busy):
            export_bytes(storage, run_id, "mat")
    finally:
        matlab._BUILDING.release()
    assert loadmat(io.BytesIO(export_bytes(storage, run_id, "mat")))["smasense_run"] is not None
