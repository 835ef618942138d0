"""GET /api/workflow: the steps are decided on the database, and their requests start them as they
are, on the one-coil rig and on the paper's pair (one request per actuator, the pair's columns)."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from smasense.api import create_app
from smasense.config import Settings
from tests.waiting import wait_for


def steps(c) -> dict[str, dict]:
    return {s["name"]: s for s in c.get("/api/workflow").json()["steps"]}


def send(c, step: dict, **edits) -> list[dict]:
    out = []
    for req in step["requests"]:
        body = req["body"] | edits
        r = c.request(req["method"], req["path"], json=body)
        assert r.status_code in (200, 201), (req, r.text)
        out.append(r.json())
    return out


def wait_ended(c, run_id: int) -> dict:
    return wait_for(lambda: (r := c.get(f"/api/runs/{run_id}").json())["status"] != "running" and r,
                    f"run {run_id} to end", timeout_s=60, poll_s=0.1)


@pytest.fixture
def app(tmp_path, request):
    settings = Settings(db_url=f"sqlite:///{tmp_path / 'lab.db'}", rig=request.param, sim_speed=100.0, rate_hz=20.0)
    with TestClient(create_app(settings)) as c:
        yield c


@pytest.mark.parametrize("app", ["sim"], indirect=True)
def test_a_stopped_calibration_or_an_imported_run_does_not_count(app):
    c = app
    wf = c.get("/api/workflow").json()
    assert wf["next"] == "thermal_calibration" and wf["done"] == 0
    run = send(c, steps(c)["thermal_calibration"], params={"hold_s": 30.0})[0]
    assert steps(c)["thermal_calibration"]["running"]["id"] == run["id"]
    assert steps(c)["thermal_calibration"]["requests"]            # shown, but the page disables a running step
    c.post(f"/api/runs/{run['id']}/stop")
    wait_ended(c, run["id"])
    c.post("/api/datasets", files={"file": ("x.csv", b"t,T,theta,R\n0,25,1,1.8\n0.1,25,1,1.8\n")})
    s = steps(c)
    assert not s["thermal_calibration"]["done"] and s["thermal_fit"]["blocked"]


@pytest.mark.parametrize("app", ["sim:pair"], indirect=True)
def test_on_the_pair_each_actuator_gets_its_thermal_model_and_supervisor(app):
    c = app
    run = send(c, steps(c)["thermal_calibration"], params={"hold_s": 5.0})[0]
    assert wait_ended(c, run["id"])["status"] == "completed"
    fit = steps(c)["thermal_fit"]
    assert [r["body"]["actuator"] for r in fit["requests"]] == ["fwd", "rev"]
    send(c, fit)
    s = steps(c)
    assert s["thermal_fit"]["done"] and len(s["thermal_fit"]["results"]) == 2
    assert [r["body"]["actuator"] for r in s["supervisor"]["requests"]] == ["fwd", "rev"]
    send(c, s["supervisor"])
    s = steps(c)
    assert s["supervisor"]["done"] and not s["babbling"]["blocked"]
    assert s["campaign"]["requests"][0]["body"]["limb"] == "limb"
    assert c.get("/api/workflow").json()["next"] == "babbling"
    # the contact model the workflow will fit reads the pair's columns
    assert "T.fwd, R.fwd, T.rev, R.rev, theta" in s["contact_model"]["what"]


def test_a_calibration_older_than_thousands_of_runs_still_counts(tmp_path):
    """Issue 35: the workflow read the newest 5,000 runs and said an older calibration was not done.
    Each step now asks the database for its own kind of run."""
    from smasense.experiments.workflow import RunQuery, gather
    from smasense.experiments.workflow import steps as decide
    from smasense.storage import Storage

    st = Storage(f"sqlite:///{tmp_path / 'lab.db'}")
    cal = st.create_run("thermal_calibration", {}, {"kind": "sim"})
    st.finish_run(cal["id"], "completed", "plan finished")
    with st._sessions.begin() as db:               # 5,300 newer runs, written at once
        from smasense.storage.tables import RunRow

        now = db.get(RunRow, cal["id"]).created_at
        db.add_all([RunRow(kind="manual", status="stopped", created_at=now, rig_id="default", params={},
                           rig={"kind": "sim"}, n_samples=0) for _ in range(5_300)])
    assert [r["id"] for r in RunQuery(st, "default").completed("thermal_calibration")] == [cal["id"]]

    class Idle:                                    # what gather asks of a session
        actuators, rig_id = ["coil"], "default"

        class outputs:
            supervisors: dict = {}

        class runs:
            active = None

        class description:
            from smasense.layout import ONE_COIL as layout

    s = {step.name: step for step in decide(gather(st, Idle()))}
    assert s["thermal_calibration"].done and not s["thermal_fit"].blocked
    st.close()


@pytest.mark.parametrize("app", ["sim:pair"], indirect=True)
def test_a_request_that_names_nothing_where_one_thing_fits_gets_that_thing(app):
    """Issue 31: on the pair (one limb) a list of setpoints was refused ("a valid dictionary"), and a thermal
    model fitted with "actuator": "rev" had to be told "actuator": "rev" again to activate."""
    c = app
    inline = {"a1": 0.99, "a2": 1.0, "a3": 0.25, "dt_s": 0.05}
    r = c.post("/api/runs", json={"kind": "babbling", "params": {"setpoints": [-20, 15], "hold_s": 5,
                                                                  "thermal_model": inline}})
    assert r.status_code == 201, r.text
    assert wait_ended(c, r.json()["id"])["status"] == "completed"
    rows = c.get(f"/api/runs/{r.json()['id']}/samples?format=json").json()["rows"]
    assert [x["setpoint"] for x in rows[::50]][:2] == [-20.0, -20.0] and rows[-1]["setpoint"] == 15.0, \
        "the list is the one limb's setpoints, in order"
    cal = send(c, steps(c)["thermal_calibration"], params={"hold_s": 5.0})[0]
    assert wait_ended(c, cal["id"])["status"] == "completed"
    tm = c.post("/api/thermal-models", json={"run_ids": [cal["id"]], "actuator": "rev"})
    assert tm.status_code == 201, tm.text
    act = c.post(f"/api/thermal-models/{tm.json()['id']}/activate", json={"T_max": 100, "gamma": 0.8})
    assert act.status_code == 200 and act.json()["actuator"] == "rev", act.text
    rig = {a["name"]: a for a in c.get("/api/rig").json()["actuators"]}
    assert rig["rev"]["supervisor"]["active"]["thermal_model_id"] == tm.json()["id"]
    assert rig["fwd"]["supervisor"]["active"] is None


def test_the_threshold_step_is_done_when_a_model_is_thresholded_even_if_a_newer_one_is_not():
    """Issue 47: "7 of 8 steps done, next: Contact threshold" while model 1 was thresholded and live, because a
    model 2 (not thresholded) had been fitted after it."""
    from types import SimpleNamespace

    from smasense.experiments.workflow import live_detection, threshold

    one = {"id": 1, "classifier": {"thresholds_N": [0.04]}, "active": True}
    two = {"id": 2, "classifier": None, "active": False}
    facts = SimpleNamespace(contact_models=[two, one], calibrated=[one])
    step = threshold(facts, {})
    assert step.done and step.requests[0]["path"] == "/api/models/2/threshold", "offered for the newest"
    assert live_detection(facts, {}).done
    assert not threshold(SimpleNamespace(contact_models=[two], calibrated=[]), {}).done
