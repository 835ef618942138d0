"""Proprioception and the contact reflex over REST on the simulator (issue 21): a pose model fills
theta_hat live, a babbling run feeds it (or the bend sensor) back with the camera kept as ground truth,
and the reflex floors a limb's heating on the first tick its estimated force passes the limit."""

from __future__ import annotations

import importlib.util
import math
import sys

import pytest

from tests.waiting import wait_for, wait_run

from .test_models_rest import upload

SPEED = 40.0


@pytest.fixture(scope="module")
def sim(tmp_path_factory, recordings):
    from tests.conftest import ServerProcess

    srv = ServerProcess(tmp_path_factory.mktemp("proprio"), args=["--sim-speed", str(SPEED), "--seed", "21"]).start()
    try:                        # stopped even when the set-up fails (a server left running loads every later test)
        with srv.client(timeout=120) as c:
            ids = {name: upload(c, recordings[name]).json()["id"] for name in ("free", "plate20", "push1")}
            tm = c.post("/api/thermal-models", json={"run_ids": [ids["free"]]})
            assert tm.status_code == 201, tm.text
        yield srv, ids, tm.json()
    finally:
        srv.stop()


def _load_module(text: str, path):
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return module


def test_a_source_the_rig_cannot_give_is_refused_before_anything_moves(sim):
    srv, _, tm = sim
    with srv.client() as c:
        for source, field in (("sonar", "theta_source"), ("estimate", "pose model")):  # no pose model active yet
            r = c.post(
                "/api/runs", json={"kind": "babbling", "params": {"thermal_model_id": tm["id"], "theta_source": source}}
            )
            assert r.status_code == 422 and field in r.text, r.text
        assert c.get("/api/rig").json()["run"] is None


def test_a_pose_model_fills_theta_hat_live_as_its_export_computes_it(sim, tmp_path):
    srv, ids, _ = sim
    with srv.client(timeout=120) as c:
        bad = c.post("/api/models", json={"kind": "pose", "run_ids": [ids["free"]], "inputs": ["T", "bend"]})
        assert bad.status_code == 422 and "self-sensing" in bad.text, bad.text
        m = c.post("/api/models", json={"kind": "pose", "run_ids": [ids["free"]], "inputs": ["T", "R"], "degree": 3})
        assert m.status_code == 201, m.text
        m = m.json()
        assert m["kind"] == "pose" and m["target"] == "theta" and m["validation"]["unit"] == "deg"
        assert c.post(f"/api/models/{m['id']}/activate").json()["active"] is True
        assert c.get("/api/rig").json()["estimator"]["limbs"]["limb"]["pose_model_id"] == m["id"]
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post("/api/rig/output", json={"voltage": 2.0})
        wait_for(lambda: (c.get("/api/rig").json()["run"] or {}).get("n_samples", 0) >= 200, "200 samples", 60)
        c.post(f"/api/runs/{run['id']}/stop")
        rows = c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]
        py = _load_module(c.get(f"/api/models/{m['id']}/download?format=py").text, tmp_path / "pose_model.py")
    live = [(r["theta_hat"], py.predict(T=r["T"], R=r["R"])) for r in rows if r["T"] is not None and r["R"] is not None]
    assert len(live) > 150 and all(a is not None for a, _ in live)
    assert max(abs(a - b) for a, b in live) < 1e-6, "the live theta_hat is the exported model's output"
    # and it is an angle estimate worth the name: within a few degrees of the camera once the limb moved
    errs = [abs(r["theta_hat"] - r["theta"]) for r in rows[100:] if r["theta"] is not None]
    assert sum(errs) / len(errs) < 5.0, sum(errs) / len(errs)


def test_babbling_on_the_estimate_or_the_bend_sensor_records_the_camera_truth_and_its_tracking_error(sim):
    srv, ids, tm = sim
    params = {"T_max": 110, "thermal_model_id": tm["id"], "setpoints": [20, 35, 25], "hold_s": 40, "seed": 3,
              "kp": 0.08, "ki": 0.01}
    with srv.client(timeout=120) as c:
        m = c.post("/api/models", json={"kind": "pose", "run_ids": [ids["free"]], "inputs": ["T", "R"],
                                        "family": "history", "degree": 3}).json()
        c.post(f"/api/models/{m['id']}/activate")
        other = c.post("/api/models", json={"kind": "pose", "run_ids": [ids["free"]], "inputs": ["T", "R"],
                                            "degree": 2}).json()
        summaries = {}
        for source in ("camera", "estimate", "bend"):
            r = c.post("/api/runs", json={"kind": "babbling", "params": {**params, "theta_source": source}})
            assert r.status_code == 201, r.text
            assert c.get("/api/rig").json()["run"]["theta_source"] == source
            if source == "estimate":            # issue 35: the pose model the run steers on cannot be swapped
                swap = c.post(f"/api/models/{other['id']}/activate")
                assert swap.status_code == 409 and "theta_hat" in swap.text, swap.text
                assert c.get("/api/rig").json()["estimator"]["limbs"]["limb"]["pose_model_id"] == m["id"]
                assert r.json()["estimator"]["limbs"]["limb"]["pose_model_id"] == m["id"]
            run = wait_run(c, r.json()["id"], timeout_s=60)
            assert run["status"] == "completed", run
            assert run["params"]["theta_source"] == source
            summaries[source] = run["summary"]["limbs"]["limb"]
            rows = c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]
            assert sum(x["theta"] is not None for x in rows) > 0.9 * len(rows), "the camera kept recording"
            assert all(x["theta_hat"] is not None for x in rows[5:]) and all(x["bend"] is not None for x in rows)
    for source, s in summaries.items():
        assert s["theta_source"] == source and s["tracking_error_deg"] is not None, s
        assert s["tracking_error_deg"] < 8.0, (source, s)
    assert summaries["camera"].get("source_error_deg") is None
    assert summaries["estimate"]["source_error_deg"] > 0 and summaries["bend"]["source_error_deg"] > 0


def test_the_reflex_floors_the_heating_on_the_first_tick_and_lowers_the_peak_force(sim):
    srv, ids, _ = sim
    with srv.client(timeout=120) as c:
        assert c.post("/api/reflex", json={"limit_N": 0.03}).status_code == 422, (
            "no contact model yet: it could never fire"
        )
        m = c.post("/api/models", json={"kind": "contact_force", "run_ids": [ids["plate20"], ids["push1"]],
                                        "inputs": ["T", "R", "theta"], "degree": 3}).json()
        assert c.post(f"/api/models/{m['id']}/threshold", json={"objective": "f1"}).status_code == 200
        c.post(f"/api/models/{m['id']}/activate")
        assert c.put("/api/rig/sim", json={"plate_mm": 20.0}).status_code == 200

        def drive_into_the_plate(limit_N=None):
            """A cold limb heated at 2.4 V into the plate for 90 s of a manual run; the reflex, when given, is
            armed once the run records (so its first cut is the run's)."""
            wait_for(lambda: (c.get("/api/rig").json()["last_sample"] or {}).get("T", 99) < 35, "the limb cold", 60)
            run = c.post("/api/runs", json={"kind": "manual"}).json()
            if limit_N is not None:
                armed = c.post("/api/reflex", json={"limit_N": limit_N})
                assert armed.status_code == 200 and armed.json()["armed"]["limb"]["limit_N"] == limit_N
                assert not armed.json().get("warning"), armed.json()
            c.post("/api/rig/output", json={"voltage": 2.4})
            wait_for(
                lambda: (c.get(f"/api/runs/{run['id']}").json().get("elapsed_s") or 0) >= 90, "90 s of heating", 60
            )
            state = c.get("/api/reflex").json()
            c.post(f"/api/runs/{run['id']}/stop")
            c.post("/api/rig/output", json={"voltage": 0.0})
            wait_run(c, run["id"])        # the stop answers within its own bound; the record is final after
            if limit_N is not None:
                assert c.delete("/api/reflex").json()["armed"] == {}
            return run["id"], c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"], state

        threshold = c.get(f"/api/models/{m['id']}").json()["classifier"]["thresholds_N"][0]
        low = c.post("/api/reflex", json={"limit_N": round(0.9 * threshold, 5), "onset_N": 0.005}).json()
        assert "noise will fire" in (low.get("warning") or ""), low
        c.delete("/api/reflex")
        one_sided = c.post("/api/reflex", json={"limit_N": 0.05, "retract": True})
        assert one_sided.status_code == 422 and one_sided.json()["field"] == "retract", one_sided.json()
        assert c.get("/api/reflex").json()["armed"] == {}, "a refused reflex arms nothing"
        limit = math.ceil(max(threshold, 0.03) * 1e4) / 1e4      # at or above it: rounded, not rounded down
        free_id, free, _ = drive_into_the_plate()
        reflex_id, held, state = drive_into_the_plate(limit)
        notes = [a for a in c.get(f"/api/runs/{reflex_id}/annotations").json() if a["kind"] == "reflex"]
        run = c.get(f"/api/runs/{reflex_id}").json()
        # a cut that began before a run is that run's firing too (issue 34, part 4): fired outside any run,
        # still holding the limb when a run starts, it is annotated on that run
        wait_for(lambda: (c.get("/api/rig").json()["last_sample"] or {}).get("T", 99) < 35, "the limb cold", 60)
        # held 60 s (1.5 s here at 40x): the run starts while the limb is cut
        assert c.post("/api/reflex", json={"limit_N": limit, "hold_s": 60.0}).status_code == 200
        c.post("/api/rig/output", json={"voltage": 2.4})
        wait_for(lambda: c.get("/api/reflex").json()["armed"]["limb"]["cut"], "the reflex to fire outside a run", 60)
        later = c.post("/api/runs", json={"kind": "manual"}).json()
        wait_for(lambda: (c.get(f"/api/runs/{later['id']}").json().get("elapsed_s") or 0) >= 5, "5 s of the run", 60)
        c.post(f"/api/runs/{later['id']}/stop")
        c.post("/api/rig/output", json={"voltage": 0.0})
        wait_run(c, later["id"])
        before = c.get("/api/reflex").json()["armed"]["limb"]["firings"][0]
        c.delete("/api/reflex")
        later_notes = [a for a in c.get(f"/api/runs/{later['id']}/annotations").json() if a["kind"] == "reflex"]
    assert before["run_id"] is None and before["run_ids"] == [later["id"]], before
    assert later_notes and "reflex fired" in later_notes[0]["text"], later_notes
    peak = {name: max(r["F_ext"] or 0 for r in rows) for name, rows in (("free", free), ("reflex", held))}
    assert peak["free"] > 0.06, "without the reflex the limb presses on the plate"
    assert peak["reflex"] < peak["free"], peak
    fired = run["summary"]["reflex_firings"][0]
    k = next(k for k, r in enumerate(held) if r["t"] == pytest.approx(fired["t_s"]))
    assert held[k]["F_hat"] > limit and held[k]["u"] < 0.5 < held[k]["u_nom"], "floored on the tick the estimate passed"
    assert held[k - 1]["u"] == pytest.approx(held[k - 1]["u_nom"]), "and not a tick before"
    assert all(r["u"] == pytest.approx(r["u_nom"]) for r in held[:k] if r["u_nom"] > 0.5), "never cut before it fired"
    assert state["armed"]["limb"]["firings"][0]["cut_latency_s"] is not None
    assert notes and "reflex fired" in notes[0]["text"] and "detection" in notes[0]["text"], notes
    assert run["summary"]["reflex_firings"][0]["limb"] == "limb"
