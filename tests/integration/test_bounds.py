"""Every request field that sizes work has an upper bound (smasense/limits.py), checked before any work
starts: each gets its limit (accepted: any answer but a 422 naming it) and its limit + 1 (a 422
naming it). The app runs in this process on the simulated rig, with its own database."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from smasense import limits
from smasense.api.app import create_app
from smasense.config import Settings
from tests.waiting import wait_samples

MISSING = list(range(900_001, 900_001 + limits.MAX_RUN_IDS + 1))      # run ids no database here holds


def ids(n: int) -> list[int]:
    return MISSING[:n]


# (name, method, path, request at the limit, request over it, the field the 422 must name)
CASES = [
    ("fit degree", "post", "/api/models", {"kind": "no_contact", "run_ids": [1], "degree": limits.MAX_DEGREE},
     {"kind": "no_contact", "run_ids": [1], "degree": limits.MAX_DEGREE + 1}, "degree"),
    ("fit folds", "post", "/api/models", {"kind": "no_contact", "run_ids": [1], "folds": limits.MAX_FOLDS},
     {"kind": "no_contact", "run_ids": [1], "folds": limits.MAX_FOLDS + 1}, "folds"),
    ("fit run_ids", "post", "/api/models", {"kind": "no_contact", "run_ids": ids(limits.MAX_RUN_IDS)},
     {"kind": "no_contact", "run_ids": ids(limits.MAX_RUN_IDS + 1)}, "run_ids"),
    ("fit run_ids twice", "post", "/api/models", {"kind": "no_contact", "run_ids": [1, 2]},
     {"kind": "no_contact", "run_ids": [1, 1]}, "run_ids"),
    ("fit T_max", "post", "/api/models", {"kind": "no_contact", "run_ids": [1], "T_max": limits.T_MAX_RANGE_C[1]},
     {"kind": "no_contact", "run_ids": [1], "T_max": limits.T_MAX_RANGE_C[1] + 0.1}, "T_max"),
    ("fit inputs", "post", "/api/models", {"kind": "no_contact", "run_ids": [1], "inputs": ["T", "R", "theta"]},
     {"kind": "no_contact", "run_ids": [1], "inputs": ["T", "R", "theta", "T"]}, "inputs"),
    ("sweep levels", "post", "/api/analysis/operating-limit",
     {"run_ids": [1], "T_max_from": 0, "T_max_to": limits.MAX_SWEEP_LEVELS - 1, "step": 1},
     {"run_ids": [1], "T_max_from": 0, "T_max_to": limits.MAX_SWEEP_LEVELS, "step": 1}, "step"),
    ("sweep T_max_to", "post", "/api/analysis/operating-limit", {"run_ids": [1], "T_max_to": limits.T_MAX_RANGE_C[1]},
     {"run_ids": [1], "T_max_to": limits.T_MAX_RANGE_C[1] + 0.1}, "T_max_to"),
    ("sweep degree", "post", "/api/analysis/operating-limit", {"run_ids": [1], "degree": limits.MAX_SWEEP_DEGREE},
     {"run_ids": [1], "degree": limits.MAX_SWEEP_DEGREE + 1}, "degree"),
    ("sweep folds", "post", "/api/analysis/operating-limit", {"run_ids": [1], "folds": limits.MAX_FOLDS},
     {"run_ids": [1], "folds": limits.MAX_FOLDS + 1}, "folds"),
    ("sweep run_ids", "post", "/api/analysis/operating-limit", {"run_ids": ids(limits.MAX_RUN_IDS)},
     {"run_ids": ids(limits.MAX_RUN_IDS + 1)}, "run_ids"),
    ("families", "post", "/api/analysis/families",
     {"kind": "no_contact", "run_ids": [1], "families": ["poly", "history", "gbm", "mlp"]},
     {"kind": "no_contact", "run_ids": [1], "families": ["poly", "history", "gbm", "mlp", "poly"]}, "families"),
    ("families degree", "post", "/api/analysis/families",
     {"kind": "no_contact", "run_ids": [1], "degree": limits.MAX_DEGREE},
     {"kind": "no_contact", "run_ids": [1], "degree": limits.MAX_DEGREE + 1}, "degree"),
    ("families max_samples", "post", "/api/analysis/families",
     {"kind": "no_contact", "run_ids": [1], "max_samples": 500_000},
     {"kind": "no_contact", "run_ids": [1], "max_samples": 500_001}, "max_samples"),
    ("thermal run_ids", "post", "/api/thermal-models", {"run_ids": ids(limits.MAX_RUN_IDS)},
     {"run_ids": ids(limits.MAX_RUN_IDS + 1)}, "run_ids"),
    ("threshold run_ids", "post", "/api/models/999/threshold", {"run_ids": ids(limits.MAX_RUN_IDS)},
     {"run_ids": ids(limits.MAX_RUN_IDS + 1)}, "run_ids"),
    ("threshold high force", "post", "/api/models/999/threshold", {"high_force_N": 100.0}, {"high_force_N": 100.1},
     "high_force_N"),
    ("campaign grid", "post", "/api/campaigns", {"plate_mm": list(range(1, 9)), "T_max": list(range(90, 98))},
     {"plate_mm": list(range(1, 14)), "T_max": list(range(90, 95))}, "T_max"),
    ("campaign plates twice", "post", "/api/campaigns", {"plate_mm": [20, 30]}, {"plate_mm": [20, 20]}, "plate_mm"),
    ("babbling setpoints drawn", "post", "/api/runs",
     {"kind": "babbling", "params": {"n_setpoints": limits.MAX_SETPOINTS}},
     {"kind": "babbling", "params": {"n_setpoints": limits.MAX_SETPOINTS + 1}}, "params.n_setpoints"),
    ("babbling setpoints given", "post", "/api/runs",
     {"kind": "babbling", "params": {"setpoints": [20.0] * limits.MAX_SETPOINTS, "hold_s": 1.0}},
     {"kind": "babbling", "params": {"setpoints": [20.0] * (limits.MAX_SETPOINTS + 1), "hold_s": 1.0}},
     "params.setpoints"),
    ("babbling duration", "post", "/api/runs", {"kind": "babbling", "params": {"duration_s": limits.MAX_RUN_S}},
     {"kind": "babbling", "params": {"duration_s": limits.MAX_RUN_S + 1}}, "params.duration_s"),
    ("babbling default duration", "post", "/api/runs",
     {"kind": "babbling", "params": {"n_setpoints": 168, "hold_s": 3600}},
     {"kind": "babbling", "params": {"n_setpoints": 169, "hold_s": 3600}}, "params.duration_s"),
    ("babbling seed", "post", "/api/runs", {"kind": "babbling", "params": {"seed": limits.MAX_SEED}},
     {"kind": "babbling", "params": {"seed": limits.MAX_SEED + 1}}, "params.seed"),
    ("samples max_points", "get", f"/api/runs/999/samples?format=json&max_points={limits.MAX_POINTS}", None,
     f"/api/runs/999/samples?format=json&max_points={limits.MAX_POINTS + 1}", "max_points"),
    ("samples window", "get", f"/api/runs/999/samples?format=json&t1={limits.MAX_ABS_T_S:.0f}", None,
     f"/api/runs/999/samples?format=json&t1={limits.MAX_ABS_T_S + 1:.0f}", "t1"),
    ("recent max_points", "get", f"/api/stream/history?max_points={limits.MAX_POINTS}", None,
     f"/api/stream/history?max_points={limits.MAX_POINTS + 1}", "max_points"),
    ("surface points", "get", f"/api/models/999/surface?n={limits.MAX_SURFACE_POINTS}", None,
     f"/api/models/999/surface?n={limits.MAX_SURFACE_POINTS + 1}", "n"),
]


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    db = tmp_path_factory.mktemp("bounds") / "b.db"
    with TestClient(create_app(Settings(db_url=f"sqlite:///{db}", rate_hz=20.0))) as c:
        yield c


def send(client, method: str, path: str, body):
    return client.get(path) if method == "get" else client.request(method.upper(), path, json=body)


def recorded_run(client, n: int) -> tuple[dict, int]:
    """A manual run of at least ``n`` samples, stopped: the run, and how many samples it holds."""
    run = client.post("/api/runs", json={"kind": "manual"}).json()
    wait_samples(client, n)
    return run, client.post(f"/api/runs/{run['id']}/stop").json()["n_samples"]


def named(r, field: str) -> bool:
    return r.status_code == 422 and r.json().get("field") == field


@pytest.mark.parametrize("name,method,path,at_limit,over,field", CASES, ids=[c[0] for c in CASES])
def test_a_bounded_field_takes_its_limit_and_refuses_one_more(client, name, method, path, at_limit, over, field):
    r = send(client, method, path, at_limit)
    assert r.status_code < 500 and not named(r, field), (name, "at the limit", r.status_code, r.text[:400])
    if r.status_code == 201 and path == "/api/runs":           # a run that started: stop it
        client.post(f"/api/runs/{r.json()['id']}/stop")
    over_path = over if method == "get" else path
    r = send(client, method, over_path, None if method == "get" else over)
    assert named(r, field), (name, "over the limit", r.status_code, r.text[:400])


def test_thermal_steps_take_their_limit_and_refuse_one_more(client):
    r = client.post("/api/runs", json={"kind": "thermal_calibration", "params": {"steps_V": [1.0] * limits.MAX_STEPS}})
    assert r.status_code == 201, r.text
    assert client.post(f"/api/runs/{r.json()['id']}/stop").json()["status"] == "stopped"
    too_many = {"steps_V": [1.0] * (limits.MAX_STEPS + 1)}
    r = client.post("/api/runs", json={"kind": "thermal_calibration", "params": too_many})
    assert named(r, "params.steps_V"), r.text


def test_pushes_in_progress_are_bounded(client):
    for _ in range(limits.MAX_ACTIVE_LOADS):
        assert client.post("/api/rig/sim/push", json={"force_N": 0.01, "duration_s": 30.0}).status_code == 200
    r = client.post("/api/rig/sim/push", json={"mode": "pad", "depth_mm": 1.0, "duration_s": 30.0})
    assert named(r, "mode") and "in progress" in r.json()["detail"], r.text


def test_the_rows_a_fit_would_load_are_counted_before_loading(client, monkeypatch):
    run, n = recorded_run(client, 10)
    monkeypatch.setattr(limits, "MAX_TRAINING_ROWS", n)
    r = client.post("/api/models", json={"kind": "no_contact", "run_ids": [run["id"]], "inputs": ["T", "R"]})
    assert not named(r, "run_ids") or "samples together" not in r.json()["detail"], r.text
    monkeypatch.setattr(limits, "MAX_TRAINING_ROWS", n - 1)
    r = client.post("/api/models", json={"kind": "no_contact", "run_ids": [run["id"]], "inputs": ["T", "R"]})
    assert named(r, "run_ids") and f"{n} samples together" in r.json()["detail"], r.text


def test_an_upload_takes_its_row_limit_and_refuses_one_more(client, monkeypatch):
    from smasense.datasets import imports

    monkeypatch.setattr(imports, "MAX_ROWS", 10)
    csv = lambda n: ("t,T,theta,R\n" + "".join(f"{k * 0.05},25,1,1.8\n" for k in range(n))).encode()   # noqa: E731
    assert client.post("/api/datasets", files={"file": ("a.csv", csv(10), "text/csv")}).status_code == 201
    r = client.post("/api/datasets", files={"file": ("a.csv", csv(11), "text/csv")})
    assert r.status_code == 422 and "more than 10 rows" in r.json()["detail"], r.text


def test_a_request_whose_fitting_would_take_too_long_is_refused_before_loading(client, monkeypatch):
    from smasense.estimation import training

    run, n = recorded_run(client, 10)
    body = {"run_ids": [run["id"]], "family": "gbm", "folds": 4, "T_max_from": 60, "T_max_to": 70, "step": 5}
    cost = training.fit_cost_s(n, 3 * 2 * 4, "gbm", 2, 3, 2)      # 3 levels x {T,theta},{R,theta} x 4 folds
    monkeypatch.setattr(limits, "MAX_FIT_WORK_S", cost * 1.001)
    r = client.post("/api/analysis/operating-limit", json=body)
    assert "would take" not in r.text, r.text
    monkeypatch.setattr(limits, "MAX_FIT_WORK_S", cost * 0.999)
    r = client.post("/api/analysis/operating-limit", json=body)
    assert named(r, "run_ids") and "would take about" in r.json()["detail"], r.text


def test_a_whole_run_as_json_is_bounded_and_parquet_streams_in_row_groups(client, monkeypatch):
    import io

    import pyarrow.parquet as pq

    from smasense.datasets import exports

    run, n = recorded_run(client, 12)
    monkeypatch.setattr(limits, "MAX_JSON_ROWS", n)
    assert len(client.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]) == n
    monkeypatch.setattr(limits, "MAX_JSON_ROWS", n - 1)
    r = client.get(f"/api/runs/{run['id']}/samples?format=json")
    assert named(r, "max_points") and "csv, parquet, mcap or mat" in r.json()["detail"], r.text
    assert len(client.get(f"/api/runs/{run['id']}/samples?format=json&max_points=4").json()["rows"]) <= 4
    monkeypatch.setattr(exports, "ROW_GROUP", 5)
    f = pq.ParquetFile(io.BytesIO(client.get(f"/api/runs/{run['id']}/samples?format=parquet").content))
    assert f.metadata.num_rows == n and f.num_row_groups == -(-n // 5)


def test_an_id_in_a_per_actuator_dict_is_bounded_like_any_id(tmp_path):
    """Issue 35: the one-coil thermal_model_id was bounded, the per-actuator dict's values were not
    (2^63 reached the database: a 500). One RecordId type bounds every id a body carries."""
    with TestClient(create_app(Settings(db_url=f"sqlite:///{tmp_path / 'm.db'}", rig="sim:two-limbs"))) as c:
        for bad in (2**63, 0, -1):
            r = c.post("/api/runs", json={"kind": "babbling", "params": {"thermal_model_ids": {"limb0_fwd": bad}}})
            assert r.status_code == 422, (bad, r.status_code, r.text)
        r = c.post("/api/runs", json={"kind": "babbling", "params": {"thermal_model_ids": {"limb0_fwd": 7}}})
        assert r.status_code == 422 and "thermal model 7 not found" in r.text, r.text
        r = c.post("/api/runs", json={"kind": "babbling", "params": {"setpoints": [10, 20]}})   # two limbs: which?
        assert named(r, "params.setpoints") and "per limb" in r.text, r.text
        assert c.get("/api/rig").json()["run"] is None


def test_a_csv_field_over_the_csv_limit_is_a_clear_refusal(client):
    wide = b"t,T,theta,R\n0,25,1,1.8\n0.05,25,1," + b"1" * 200_000 + b"\n"
    r = client.post("/api/datasets", files={"file": ("w.csv", wide, "text/csv")})
    assert r.status_code == 422 and "not readable as CSV" in r.json()["detail"], r.text
    mapping = '{"actuator": "limb0_rev", "temperature": "MCPtemp_0", "tags": [1e400, 2, 3]}'
    r = client.post("/api/datasets", data={"mapping": mapping},
                    files={"file": ("e.csv", b"ezloophw-py logger started on:,x\nctrl_params:,{}\na\n1\n", "text/csv")})
    assert r.status_code == 422 and "not an integer" in r.json()["detail"], r.text
