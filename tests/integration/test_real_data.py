"""The lab's ezloophw recordings through a real server and the CLI."""

import csv
import io
import json

import numpy as np
import pytest

from tests.forkserver import run_cli
from tests.waiting import job_result

from ..conftest import ez_mapping

DRIVES = {"172244": "limb1_rev", "103045": "limb0_rev", "103831": "limb0_fwd", "105056": "limb1_fwd"}


def upload(c, f, mapping, **form):
    return c.post("/api/datasets", files={"file": (f.name, f.read_bytes())},
                  data={"mapping": json.dumps(mapping), **form} if mapping is not None else form)


def test_import_every_file_fit_the_thermal_model_and_see_the_hysteresis(server, ezloophw_files):
    with server.client() as c:
        runs = {}
        for f in ezloophw_files:
            actuator = DRIVES[f.stem.rsplit("_", 1)[1]]
            r = upload(c, f, ez_mapping(actuator))
            assert r.status_code == 201, r.text
            run = r.json()
            assert run["params"]["format"] == "ezloophw" and run["units"]["u"] == "duty"
            runs[actuator] = run
        whole = upload(c, ezloophw_files[1], None)        # no mapping: the whole rig, as one run
        assert whole.status_code == 201, whole.text
        whole = whole.json()
        assert whole["rig"]["layout"]["limbs"][1] == {"name": "limb1", "actuators": ["limb1_fwd", "limb1_rev"],
                                                       "angle": "camera"}
        assert whole["columns"][:5] == ["t", "u_nom.limb0_fwd", "u_nom.limb0_rev", "u_nom.limb1_fwd", "u_nom.limb1_rev"]
        head = c.get(f"/api/runs/{whole['id']}/samples?format=csv").text.splitlines()
        assert head[0].split(",") == whole["columns"] and len(head) == whole["n_samples"] + 1
        dec = c.get(f"/api/runs/{whole['id']}/samples?format=json&max_points=200").json()
        assert dec["columns"] == whole["columns"] and 2 <= len(dec["rows"]) <= 200
        assert {"T.limb0_rev", "theta.limb1"} <= set(dec["rows"][0])
        pq = c.get(f"/api/runs/{whole['id']}/samples?format=parquet")
        import pyarrow.parquet as papq

        assert papq.read_table(io.BytesIO(pq.content)).column_names == whole["columns"]
        # a one-coil analysis asked of it names the columns it has
        fit = c.post("/api/models", json={"kind": "no_contact", "target": "theta", "run_ids": [whole["id"]],
                                          "inputs": ["T"]})
        assert fit.status_code == 422 and "T.limb0_fwd" in fit.json()["detail"], fit.text
        hy = c.get(f"/api/runs/{whole['id']}/hysteresis?x=T&y=theta")
        assert hy.status_code == 422 and "<column>.<name>" in hy.json()["detail"], hy.text
        # a pose model per limb from named columns: limb 0's angle from both of its coils' temperatures, on
        # the recording that drives all four coils
        allfour = upload(c, next(p for p in ezloophw_files if p.name.endswith("172244.csv")), None).json()["id"]
        pose0 = c.post("/api/models", json={"kind": "no_contact", "target": "theta.limb0", "run_ids": [allfour],
                                            "inputs": ["T.limb0_fwd", "T.limb0_rev"], "degree": 1, "family": "history"})
        assert pose0.status_code == 201, pose0.text
        doc = c.get(f"/api/models/{pose0.json()['id']}/download?format=json").json()
        assert doc["inputs"] == ["T.limb0_fwd", "T.limb0_rev"] and doc["target"] == "theta.limb0"
        assert doc["units"]["T.limb0_rev"] == "degC" and doc["history"]["driver"] == "T.limb0_fwd"
        assert pose0.json()["validation"]["unit"] == "deg" and "extrapolation" in pose0.json()["validation"]
        # the exported Python module takes the named columns (step by name; predict by identifier)
        for pid in (pose0.json()["id"], c.post("/api/models", json={
                "kind": "no_contact", "target": "theta.limb0", "run_ids": [allfour],
                "inputs": ["T.limb0_fwd", "T.limb0_rev"], "degree": 1}).json()["id"]):
            mod: dict = {}
            exec(c.get(f"/api/models/{pid}/download?format=py").text, mod)
            est = mod["Estimator"]().step(**{"T.limb0_fwd": 60.0, "T.limb0_rev": 40.0})
            assert isinstance(est, float) and np.isfinite(est)
            if "predict" in mod:
                assert mod["predict"](T_limb0_fwd=60.0, T_limb0_rev=40.0) == est
        fam = c.post(
            "/api/analysis/families",
            json={
                "kind": "no_contact",
                "target": "theta.limb1",
                "run_ids": [allfour],
                "inputs": ["T.limb1_fwd", "T.limb1_rev"],
                "families": ["poly", "history"],
            },
        )
        fam = job_result(c, fam)
        assert fam["status"] == "completed" and fam["result"]["unit"] == "deg", fam
        # this server's rig has one coil: a model for the group's rig cannot run live on it
        live = c.post(f"/api/models/{pose0.json()['id']}/activate")
        assert live.status_code == 422 and "does not record" in live.json()["detail"], live.text
        bad = c.post("/api/models", json={"kind": "no_contact", "target": "theta.limb0", "run_ids": [whole["id"]],
                                          "inputs": ["T.limb0 fwd"]})
        assert bad.status_code == 422, bad.text
        bad = upload(
            c, ezloophw_files[1], {"actuator": "limb0_rev", "temperature": "MCPtemp_0", "tags": [101, 999, 103]}
        )
        assert bad.status_code == 422 and "tagid_x_999" in bad.json()["detail"]
        n_runs = len(c.get("/api/runs").json())

        rid = runs["limb0_rev"]["id"]
        tm = c.post("/api/thermal-models", json={"run_ids": [rid]})
        assert tm.status_code == 201, tm.text
        tm = tm.json()
        assert tm["u_unit"] == "duty" and tm["rate_hz"] == pytest.approx(5.0, rel=0.01)
        # the same least squares straight from the file's columns
        f = next(p for p in ezloophw_files if p.name.endswith("103045.csv"))
        table = list(csv.reader(io.StringIO(f.read_text())))[2:]
        h = table[0]
        T = np.array([float(r[h.index("MCPtemp_0")]) for r in table[1:]])
        u = np.array([float(r[h.index("pwm_duty_limb0_rev")]) for r in table[1:]])
        A = np.column_stack([T[:-1], u[:-1], np.ones(len(T) - 1)])
        ref = np.linalg.lstsq(A, T[1:], rcond=None)[0]
        np.testing.assert_allclose([tm["a1"], tm["a2"], tm["a3"]], ref, rtol=1e-9)
        assert 0.9 < tm["a1"] < 1.0 and tm["a2"] > 0

        # a pose model from temperature alone, and the hysteresis it cannot see
        pose = c.post("/api/models", json={"kind": "no_contact", "target": "theta", "run_ids": [rid], "inputs": ["T"],
                                           "degree": 3, "shuffle": True})
        assert pose.status_code == 201, pose.text
        assert pose.json()["validation"]["unit"] == "deg"
        hy = c.get(f"/api/runs/{rid}/hysteresis?x=T&y=theta&model_id={pose.json()['id']}").json()
        assert {1, -1} <= set(hy["points"]["branch"])
        assert hy["gap"], "heating and cooling branches overlap in theta"
        gaps = [g["gap"] for g in hy["gap"]]
        # a wide loop: at the same theta the two branches are tens of degC apart (here the heating branch
        # reads colder: the thermocouple at the base lags the wire, see docs/real-data.md)
        assert abs(np.mean(gaps)) > 10.0 and all(np.sign(gaps) == np.sign(np.mean(gaps))), gaps
        m = hy["model"]
        assert m["mean_error_heating"] * m["mean_error_cooling"] < 0, "the T-only model errs oppositely per branch"
        # exports keep the real units; nothing new was left by the refused uploads
        csv_text = c.get(f"/api/runs/{rid}/samples?format=csv").text
        assert csv_text.splitlines()[0].startswith("t,u_nom,u,V,i,R,T,theta")
        assert len(c.get("/api/runs").json()) == n_runs


def test_cli_import(tmp_path, ezloophw_files):
    db = f"sqlite:///{tmp_path / 'cli.db'}"
    f = ezloophw_files[2]
    r = run_cli(["import", str(f), "--db", db, "--actuator", "limb0_fwd", "--temperature", "MCPtemp_1", "--tags",
                 "101,102,103,104,105", "--theta-sign", "-1"], timeout=60)
    assert r.returncode == 0, r.stderr
    assert "as run 1" in r.stdout and "ezloophw" in r.stdout
    whole = run_cli(["import", str(f), "--db", db], timeout=60)
    assert whole.returncode == 0, whole.stderr
    assert "as run 2" in whole.stdout and "4 actuators and 2 limbs" in whole.stdout
    bad = run_cli(["import", str(f), "--db", db, "--actuator", "limb0_fwd"], timeout=60)
    assert bad.returncode == 2 and "mapping" in bad.stderr, bad.stderr


def test_an_unexcited_recording_gives_no_unstable_thermal_model(server, ezloophw_files):
    f = next(p for p in ezloophw_files if p.name.endswith("103831.csv"))
    with server.client() as c:
        rid = upload(c, f, ez_mapping("limb0_fwd")).json()["id"]
        r = c.post("/api/thermal-models", json={"run_ids": [rid]})
        assert r.status_code == 422 and "a1" in r.json()["detail"]
        assert c.get("/api/thermal-models").json() == []
