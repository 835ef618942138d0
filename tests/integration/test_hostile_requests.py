"""What an attack on the REST surface found beside the big faults (issue 45, part 10): loose types on
commands, unbounded run params listed in every GET /api/runs, formulas in the annotation CSV."""

import csv
import io

import pytest
from fastapi.testclient import TestClient

from smasense.api import create_app
from smasense.config import Settings


@pytest.fixture(scope="module")
def c(tmp_path_factory):
    db = tmp_path_factory.mktemp("hostile") / "h.db"
    with TestClient(create_app(Settings(db_url=f"sqlite:///{db}", sim_speed=50.0))) as client:
        yield client


@pytest.mark.parametrize("body", [{"voltage": True}, {"voltage": "3.2"}, {"voltage": {"coil": "1"}},
                                  {"voltage": {"coil": False}}])
def test_a_command_of_the_wrong_json_type_is_refused_not_coerced(c, body):
    before = c.get("/api/rig").json()["manual_V"]
    r = c.post("/api/rig/output", json=body)
    assert r.status_code == 422 and r.json()["field"] == "voltage", r.text
    assert c.get("/api/rig").json()["manual_V"] == before
    assert c.post("/api/rig/output", json={"voltage": 0}).status_code == 200, "an integer is a number"


def test_a_duty_on_a_rig_of_supplies_or_no_output_at_all_is_refused(c):
    before = c.get("/api/rig").json()["manual_V"]
    r = c.post("/api/rig/output", json={"duty": 0.5})
    assert r.status_code == 422 and "command a voltage" in r.json()["detail"], r.text
    assert c.post("/api/rig/output", json={}).status_code == 422
    assert c.get("/api/rig").json()["manual_V"] == before


def test_run_params_are_bounded_and_listed_without_a_notes_body(c):
    r = c.post("/api/runs", json={"kind": "manual", "params": {"note": "x" * 2_000_000}})
    assert r.status_code == 422 and r.json()["field"] == "params" and "bytes" in r.json()["detail"], r.text[:300]
    assert c.post("/api/runs", json={"kind": "manual", "params": {"plate_mm": "far"}}).status_code == 422
    note = "clamp slipped " * 700                                  # 9,800 characters: a long note, allowed
    run = c.post("/api/runs", json={"kind": "manual", "params": {"note": note}})
    assert run.status_code == 201, run.text
    run = run.json()
    c.post(f"/api/runs/{run['id']}/stop")
    listed = next(r for r in c.get("/api/runs").json() if r["id"] == run["id"])
    assert len(listed["params"]["note"]) < 300 and f"GET /api/runs/{run['id']}" in listed["params"]["note"]
    assert c.get(f"/api/runs/{run['id']}").json()["params"]["note"] == note, "the run itself keeps it whole"


def test_the_annotation_csv_carries_no_spreadsheet_formula(c):
    run = c.post("/api/runs", json={"kind": "manual"}).json()
    c.post(f"/api/runs/{run['id']}/stop")
    texts = ['=HYPERLINK("http://evil.example","x")', "+1+1", "-2+3", "@SUM(A1)", 'a "quoted", note']
    for k, text in enumerate(texts):
        assert c.post(f"/api/runs/{run['id']}/annotations", json={"t": float(k), "text": text}).status_code == 201
    rows = list(csv.DictReader(io.StringIO(c.get(f"/api/runs/{run['id']}/annotations?format=csv").text)))
    notes = [r["text"] for r in rows if r["kind"] == "note"]
    assert notes == ["'" + t for t in texts[:4]] + [texts[4]], notes
