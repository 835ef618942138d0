"""A run guards at least as much as the supervisor the user activated (issue 45, part 8): a babbling run that
names no law inherits the active one (model, guard, T_max, gamma, lead), and one that guards less says so;
manual output under an active model stays within T_max + 6 degC at V_max on the datasheet twin."""

import pytest
from fastapi.testclient import TestClient

from smasense.api import create_app
from smasense.config import Settings
from smasense.control.batch import calibrate_thermal, new_sim_rig
from tests.waiting import wait_for

T_MAX = 100.0


@pytest.fixture(scope="module")
def fit():
    """The datasheet twin's thermal model, calibrated in the library on another bench of the same rig."""
    return calibrate_thermal(new_sim_rig(105))[0]


@pytest.fixture
def lab(tmp_path, fit):
    with TestClient(create_app(Settings(db_url=f"sqlite:///{tmp_path / 's.db'}", sim_speed=100.0, sim_seed=1))) as c:
        m = fit.model
        tm = c.app.state.storage.add_thermal_model(a1=m.a1, a2=m.a2, a3=m.a3, dt_s=m.dt_s, rmse_C=fit.rmse_C,
                                                   n_pairs=1000, run_ids=[])
        yield c, tm["id"]


def test_a_babbling_run_inherits_the_active_supervisor_and_says_when_it_guards_less(lab):
    c, tm = lab
    active = c.post(f"/api/thermal-models/{tm}/activate", json={"T_max": T_MAX, "gamma": 0.7}).json()
    lag = c.get("/api/rig").json()["rig"]["thermocouple_lag_s"]
    assert lag == pytest.approx(2.6) and active["lead_s"] == pytest.approx(lag), "the lead defaults to the rig's lag"
    run = c.post("/api/runs", json={"kind": "babbling", "params": {"n_setpoints": 2, "hold_s": 5}})
    assert run.status_code == 201, run.text
    run = run.json()
    law = run["thermal_model"]["actuators"]["coil"]
    assert (law["id"], law["T_max"], law["gamma"], law["lead_s"], law["guard"]) == (tm, T_MAX, 0.7, lag,
                                                                                  "thermocouple")
    p = run["params"]
    assert (p["thermal_model_id"], p["T_max"], p["gamma"], p["lead_s"]) == (tm, T_MAX, 0.7, lag)
    assert run["supervisor_notice"] is None
    assert c.get("/api/rig").json()["supervisor"]["run"]["T_max"] == T_MAX
    c.post(f"/api/runs/{run['id']}/stop")

    laxer = c.post("/api/runs", json={"kind": "babbling", "params": {"n_setpoints": 2, "hold_s": 5, "T_max": 120,
                                                                      "lead_s": 0}}).json()
    notice = laxer["supervisor_notice"]
    assert "guards less" in notice and "T_max 120" in notice and "lead_s 0" in notice, notice
    assert laxer["thermal_model"]["actuators"]["coil"]["gamma"] == 0.7, "what it leaves out is still inherited"
    c.post(f"/api/runs/{laxer['id']}/stop")


def test_manual_output_at_v_max_under_an_active_model_stays_within_six_degrees(lab):
    c, tm = lab
    assert c.post(f"/api/thermal-models/{tm}/activate", json={"T_max": T_MAX}).status_code == 200
    t0 = c.get("/api/rig").json()["last_sample"]["t"]
    assert c.post("/api/rig/output", json={"voltage": 3.2}).status_code == 200

    def heated_for_a_minute():
        rows = c.get("/api/stream/history", params={"max_points": 100000}).json()["rows"]
        return rows if rows and rows[-1]["t"] > t0 + 60.0 else None

    rows = wait_for(heated_for_a_minute, "a minute of rig time at V_max", timeout_s=120)
    T = [r["T"] for r in rows if r["t"] > t0 and r["T"] is not None]
    assert max(T) > T_MAX - 3.0, "the supervisor let it heat to T_max"
    assert max(T) <= T_MAX + 6.0, max(T)
