"""Estimators through a real server: import simulated recordings, fit, calibrate, export, activate, detect."""

import pytest

from tests.waiting import job_result, wait_for, wait_samples

from .wsclient import read_stream, rows


def upload(c, path, name=None):
    return c.post("/api/datasets", files={"file": (name or path.name, path.read_bytes())})


def test_fit_calibrate_export_activate_and_detect_a_push(start_server, recordings, tmp_path):
    srv = start_server(args=["--sim-speed", "10", "--seed", "5"])
    with srv.client() as c:
        ids = {}
        for name, path in recordings.items():
            r = upload(c, path)
            assert r.status_code == 201, r.text
            ids[name] = r.json()["id"]
            assert r.json()["kind"] == "imported" and r.json()["n_samples"] > 1000
        # the paper's no-contact model g(T, R) -> F_sma
        nc = c.post("/api/models", json={"kind": "no_contact", "run_ids": [ids["free"]], "inputs": ["T", "R"],
                                         "degree": 2, "shuffle": True})
        assert nc.status_code == 201, nc.text
        assert nc.json()["validation"]["mae_N"] < 0.3 and nc.json()["validation"]["shuffle"] is True
        # contact-force models for the three input sets of Table I
        train = [ids[k] for k in ("plate20", "plate30", "free", "push1", "push2")]
        maes = {}
        for inputs in (["T", "R", "theta"], ["R", "theta"], ["T", "theta"]):
            r = c.post("/api/models", json={"kind": "contact_force", "run_ids": train, "inputs": inputs, "degree": 3,
                                            "shuffle": True})
            assert r.status_code == 201, r.text
            m = r.json()
            assert m["training"]["n_samples"] > 30000 and len(m["training"]["data_sha256"]) == 16
            assert len(m["validation"]["per_fold"]) == 3
            maes[tuple(inputs)] = m["validation"]["mae_N"]
            if inputs == ["T", "R", "theta"]:
                model_id = m["id"]
        assert maes[("T", "R", "theta")] < 0.03
        listed = c.get("/api/models").json()
        assert [m["id"] for m in listed][:4] == [model_id + 2, model_id + 1, model_id, nc.json()["id"]]

        th = c.post(f"/api/models/{model_id}/threshold", json={"objective": "f1", "contact_floor_N": 0.02})
        assert th.status_code == 200, th.text
        cls = th.json()["classifier"]
        assert cls["f1_optimal"]["f1"] > 0.7 and len(cls["thresholds_N"]) == 2
        assert cls["thresholds_N"][1] >= cls["thresholds_N"][0]
        assert cls["precision_optimal"]["precision"] >= cls["f1_optimal"]["precision"]
        # the threshold stays above the live model's estimate with nothing touching (issue 47): the no-contact
        # spread is the least threshold, the F1-best and the precision-best shown beside it
        assert cls["no_contact_spread_N"] > 0 and cls["thresholds_N"][0] >= cls["no_contact_spread_N"]
        assert cls["thresholds_N"][0] == max(cls["f1_optimal"]["threshold_N"], cls["no_contact_spread_N"])
        assert cls["chosen"]["threshold_N"] == cls["thresholds_N"][0]
        m = c.get(f"/api/models/{model_id}").json()
        assert set(m["document"]["training"]["input_range"]) == {"T", "R", "theta"}
        curve = th.json()["curve"]
        assert len(curve["threshold_N"]) == len(curve["f1"]) > 50

        doc = c.get(f"/api/models/{model_id}/download?format=json").json()
        assert doc["format"] == "smasense-model/1" and doc["id"] == model_id
        assert doc["classifier"]["thresholds_N"] == cls["thresholds_N"]
        assert set(doc["scaling"]) == {"T", "R", "theta"} and doc["units"]["theta"] == "deg"
        py = c.get(f"/api/models/{model_id}/download?format=py")
        assert py.status_code == 200 and "def predict(" in py.text
        assert "smasense_predict" in c.get(f"/api/models/{model_id}/download?format=c").text

        assert c.post(f"/api/models/{model_id}/activate").json()["active"] is True
        assert c.post(f"/api/models/{nc.json()['id']}/activate").json()["active"] is True
        state = c.get("/api/rig").json()
        assert state["estimator"]["limbs"]["limb"]["contact_force_model_id"] == model_id
        c.post("/api/rig/output", json={"voltage": 2.3})
        # warm up to a steady bend, then push the limb with a finger
        last = wait_for(lambda: (s := c.get("/api/rig").json()["last_sample"] or {}).get("theta") is not None
                        and s["theta"] > 25 and s["t"] > 150 and s, "a steady bend", timeout_s=60, poll_s=0.5)
        assert last["F_hat"] is not None and last["F_sma_hat"] is not None
        assert last["contact"] == 0, last
        c.post("/api/rig/sim/push", json={"force_N": 0.2, "duration_s": 3.0})

        def rose_and_fell(ms):                       # contact seen, then ten ticks of none
            seen = [r["contact"] or 0 for r in rows(ms)]
            onset = next((k for k, x in enumerate(seen) if x >= 1), None)
            return onset is not None and len(seen) - onset > 10 and seen[-10:] == [0] * 10
        _, messages = read_stream(srv.ws_url, 30.0, until=rose_and_fell)
    seen = [r["contact"] for r in rows(messages)]
    assert max(seen) >= 1, "contact during the push"
    first = seen.index(max(seen))
    assert seen[-1] == 0 and 0 in seen[first:], "back to none after it"


def test_model_exports_from_the_server_agree_with_its_document(start_server, recordings, tmp_path):
    import importlib.util

    from smasense.estimation.document import model_from_document

    srv = start_server(args=["--seed", "6"])
    with srv.client() as c:
        rid = upload(c, recordings["plate20"]).json()["id"]
        m = c.post(
            "/api/models", json={"kind": "contact_force", "run_ids": [rid], "inputs": ["R", "theta"], "degree": 2}
        ).json()
        doc = c.get(f"/api/models/{m['id']}/download").json()
        (tmp_path / "exported.py").write_text(c.get(f"/api/models/{m['id']}/download?format=py").text)
    spec = importlib.util.spec_from_file_location("exported", tmp_path / "exported.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    import numpy as np

    pts = np.array([[1.68, 10.0], [1.7, 25.0], [1.85, 0.5]])
    np.testing.assert_allclose(
        [mod.predict(R=a, theta=b) for a, b in pts], model_from_document(doc).predict(pts), rtol=1e-10
    )


BAD_FITS = [
    ({"inputs": ["T", "pressure"]}, "inputs"),
    ({"inputs": []}, "inputs"),
    ({"inputs": ["T", "T"]}, "inputs"),
    ({"degree": 0}, "degree"),
    ({"degree": 30}, "degree"),
    ({"folds": 1}, "folds"),
    ({"folds": 10 ** 6}, "folds"),
    ({"T_max": 20}, "run_ids"),
    ({"regimes": "split", "inputs": ["theta"]}, "regimes"),
    ({"family": "poly", "history": {"radii": [3]}}, "history"),
    ({"family": "history", "inputs": ["theta"]}, "history.driver"),
    ({"family": "history", "inputs": ["R", "theta"], "history": {"driver": "T"}}, "history.driver"),
    ({"family": "gbm", "regimes": "split"}, "regimes"),
    ({"family": "history", "history": {"radii": [2, 2]}}, "history.radii"),
]


def test_bad_fit_requests_get_the_reason(server, recordings):
    with server.client() as c:
        rid = upload(c, recordings["push1"]).json()["id"]
        for body, field in BAD_FITS:
            r = c.post("/api/models", json={"kind": "contact_force", "run_ids": [rid], **body})
            assert r.status_code == 422, (body, r.text)
            assert r.json().get("field") == field, (body, r.json())
        assert c.get("/api/models").json() == [], "nothing stored"


def test_fit_on_runs_without_the_needed_columns(server):
    with server.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        wait_samples(c, 10)
        c.post(f"/api/runs/{run['id']}/stop")
        r = c.post("/api/models", json={"kind": "no_contact", "run_ids": [run["id"]], "inputs": ["T", "R"]})
        assert r.status_code == 422
        assert c.post("/api/models", json={"kind": "no_contact", "run_ids": [999]}).status_code == 404
        assert c.post("/api/models/999/activate").status_code == 404
        assert c.get("/api/models/999/download").status_code == 404


def test_operating_limit_sweep(start_server, recordings):
    srv = start_server(args=["--seed", "8"])
    with srv.client() as c:
        ids = [upload(c, recordings[k]).json()["id"] for k in ("plate20", "plate30", "push1")]
        r = c.post("/api/analysis/operating-limit", json={"run_ids": ids, "T_max_from": 60, "T_max_to": 130, "step": 5,
                                                          "shuffle": True})
        job = job_result(c, r)
        assert job["status"] == "completed" and job["kind"] == "operating_limit", job
        assert job["progress"]["done"] == job["progress"]["total"] == 15
        out = job["result"]
        assert [row["T_max"] for row in out["sweep"]] == list(range(60, 131, 5))
        full = [row for row in out["sweep"] if row["mae_T_theta_N"] is not None]
        assert full and all(row["n_samples"] > 0 for row in full)
        counts = [row["n_samples"] for row in out["sweep"]]
        assert counts == sorted(counts), "a higher T_max keeps more samples"
        if out["limit_T_max"] is not None:
            ok = [row for row in full if row["T_max"] <= out["limit_T_max"]]
            assert all(row["ratio_R_over_T"] <= 1.25 for row in ok)
        assert "rule" in out
        bad = c.post("/api/analysis/operating-limit", json={"run_ids": ids, "step": 0})
        assert bad.status_code == 422
        # a long comparison, cancelled while it fits: it stops at its next fit, with what it had done
        r = c.post("/api/analysis/families", json={"kind": "contact_force", "inputs": ["R", "theta"], "run_ids": ids,
                                                   "families": ["history", "gbm", "mlp"]})
        assert r.status_code == 202, r.text
        job_id = r.json()["id"]
        wait_for(lambda: c.get(f"/api/jobs/{job_id}").json()["progress"]["done"] >= 1, "the comparison's first fit",
                 timeout_s=120, poll_s=0.05)
        assert c.post(f"/api/jobs/{job_id}/cancel").json()["cancel_requested"] is True
        job = wait_for(lambda: (j := c.get(f"/api/jobs/{job_id}", params={"wait_s": 5}).json())["status"]
                       not in ("queued", "running") and j, "the cancelled job to stop", timeout_s=180, poll_s=0.0)
        assert job["status"] == "cancelled" and job["progress"]["done"] < job["progress"]["total"] == 12, job
        assert job["result"] is None and [j["id"] for j in c.get("/api/jobs").json()][:1] == [job_id]
        assert c.get("/api/jobs/999").status_code == 404


@pytest.mark.timeout(900)          # four families fitted and checked live: minutes of CPU on a busy machine
def test_every_family_fits_calibrates_exports_and_runs_live(start_server, recordings):
    import httpx

    srv = start_server(args=["--sim-speed", "10", "--seed", "8"])
    # a fit's reply is the event waited on, however long the work takes under load (the test's timeout bounds it)
    with srv.client(timeout=httpx.Timeout(20, read=None)) as c:
        train = [upload(c, recordings[k]).json()["id"] for k in ("plate20", "push1")]
        for family in ("poly", "history", "gbm", "mlp"):
            r = c.post("/api/models", json={"kind": "contact_force", "run_ids": train, "inputs": ["R", "theta"],
                                            "family": family, "degree": 3})
            assert r.status_code == 201, (family, r.text)
            m = r.json()
            assert m["family"] == family and len(m["validation"]["per_fold"]) == 3
            doc = c.get(f"/api/models/{m['id']}/download?format=json").json()
            assert doc["family"] == family and doc["inputs"] == ["R", "theta"]
            if family != "poly":
                assert doc["history"]["driver"] == "R" and doc["features"][2:] == doc["history"]["names"]
            th = c.post(f"/api/models/{m['id']}/threshold", json={"objective": "f1"})
            assert th.status_code == 200, (family, th.text)
            assert th.json()["classifier"]["calibrated_on"]["out_of_fold"] is True
            py = c.get(f"/api/models/{m['id']}/download?format=py").text
            assert "class Estimator" in py and ("def predict(" in py) == (family == "poly")
            assert "smasense_step" in c.get(f"/api/models/{m['id']}/download?format=c").text
            assert c.get(f"/api/models/{m['id']}/surface").status_code == 200
            hy = c.get(f"/api/runs/{train[0]}/hysteresis", params={"x": "T", "y": "F_ext", "model_id": m["id"]}).json()
            assert hy["model"]["family"] == family and hy["model"]["mae"] < 0.2
            assert c.post(f"/api/models/{m['id']}/activate").json()["active"] is True
            assert c.get("/api/rig").json()["estimator"]["limbs"]["limb"]["families"]["contact_force"] == family
            if family == "history":              # the T_max sweep takes any family (one learned family is enough here)
                sw = c.post("/api/analysis/operating-limit", json={"run_ids": train, "family": family,
                                                                   "T_max_from": 100, "T_max_to": 130, "step": 15})
                out = job_result(c, sw)["result"]
                assert out["family"] == family and all(r["mae_R_theta_N"] is not None for r in out["sweep"])
            wait_for(lambda: (c.get("/api/rig").json()["last_sample"] or {}).get("F_hat") is not None,
                     f"the live loop to fill F_hat with the {family} model", timeout_s=30, poll_s=0.1)


