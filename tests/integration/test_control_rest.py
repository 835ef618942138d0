"""Thermal calibration, thermal model fit, babbling and the hard trip through a real server."""

import csv
import io
import threading

import pytest

from tests.waiting import wait_for, wait_run

from .wsclient import read_stream, rows


@pytest.fixture
def fast_server(start_server):
    return start_server(args=["--sim-speed", "50", "--seed", "21"])


def test_calibrate_fit_babble_watch_stop_export(fast_server):
    srv = fast_server
    with srv.client() as c:
        r = c.post("/api/runs", json={"kind": "babbling", "params": {}})
        assert r.status_code == 422 and r.json()["field"] == "params.thermal_model_id"

        cal = c.post("/api/runs", json={"kind": "thermal_calibration", "params": {"hold_s": 30}}).json()
        cal = wait_run(c, cal["id"])
        assert cal["status"] == "completed" and cal["n_samples"] >= 9 * 30 * 20
        tm = c.post("/api/thermal-models", json={"run_ids": [cal["id"]]})
        assert tm.status_code == 201, tm.text
        tm = tm.json()
        assert 0.9 < tm["a1"] < 1 and tm["a2"] > 0 and tm["rate_hz"] == pytest.approx(20.0)
        assert tm["actuator"] == "coil", "every model names the actuator it guards, one coil's too"
        assert tm["rmse_C"] < 0.5 and len(tm["preview"]["T_pred"]) > 100
        assert c.get("/api/thermal-models").json()[0]["id"] == tm["id"]

        result = {}
        connected = threading.Event()
        reader = threading.Thread(target=lambda: result.update(messages=read_stream(
            srv.ws_url, 20.0, connected=connected, until=lambda ms: any(m.get("event") == "run_ended" for m in ms))[1]))
        reader.start()
        assert connected.wait(10)
        run = c.post("/api/runs", json={"kind": "babbling", "params": {
            "T_max": 100, "gamma": 0.8, "n_setpoints": 4, "hold_s": 60, "seed": 3}}).json()
        assert run["params"]["thermal_models_used"] == {"coil": tm["id"]}
        guard = run["thermal_model"]["actuators"]["coil"]                 # per actuator, on every rig
        assert guard["a1"] == tm["a1"] and guard["T_max"] == 100
        # manual output is refused while babbling commands the rig
        assert c.post("/api/rig/output", json={"voltage": 1.0}).status_code == 409
        wait_for(lambda: ((c.get("/api/rig").json()["run"] or {}).get("progress") or {}).get("elapsed_s", 0) >= 150,
                 "150 simulated seconds of babbling", timeout_s=30)
        stopped = c.post(f"/api/runs/{run['id']}/stop").json()
        reader.join(timeout=20)
        assert stopped["status"] == "stopped"
        text = c.get(f"/api/runs/{run['id']}/samples?format=csv").text
    progress = [m for m in result["messages"] if m.get("event") == "progress" and m["run_id"] == run["id"]]
    assert len(progress) >= 10
    assert all(p["total_s"] == 240 for p in progress)
    assert progress[-1]["elapsed_s"] > progress[0]["elapsed_s"]
    assert {p["setpoints"]["limb"] for p in progress} <= set(run["params"]["setpoints_used"]["limb"])
    table = list(csv.DictReader(io.StringIO(text)))
    assert len(table) == stopped["n_samples"] == len(rows(result["messages"], run["id"]))
    assert all(row["setpoint"] != "" for row in table)
    assert max(float(r["T"]) for r in table if r["T"]) <= 104.0


@pytest.mark.parametrize("params,field", [
    ({"gamma": 0}, "params.gamma"),
    ({"gamma": 1.5}, "params.gamma"),
    ({"T_max": 160}, "params.T_max"),
    ({"T_max": 200}, "params.T_max"),
    ({"setpoint_range": [30, 10]}, "params.setpoint_range"),
    ({"setpoint_range": [20, 20]}, "params.setpoint_range"),
    ({"setpoints": []}, "params.setpoints"),
    ({"thermal_model_id": 424242}, "params.thermal_model_id"),
    ({"thermal_model": {"a1": 0.99, "a2": -0.1, "a3": 0, "dt_s": 0.05}}, "params.thermal_model"),
    ({"thermal_model": {"a1": 1.0, "a2": 0.1, "a3": 0, "dt_s": 0.05}}, "params.thermal_model"),
    ({"thermal_model": {"a1": 0.99, "a2": 0.1, "a3": 0, "dt_s": 0.1}}, "params.thermal_model"),
    ({"rate_hz": 100}, "params.rate_hz"),
    ({"bogus": 1}, "params.bogus"),
])
def test_bad_babbling_parameters_name_the_field(shared_server, params, field):
    with shared_server.client() as c:
        r = c.post("/api/runs", json={"kind": "babbling", "params": params})
        assert r.status_code == 422, r.text
        assert r.json()["field"] == field, r.json()
        assert c.get("/api/rig").json()["run"] is None, "nothing started"


def test_inline_thermal_model_runs(server):
    with server.client() as c:
        r = c.post("/api/runs", json={"kind": "babbling", "params": {
            "thermal_model": {"a1": 0.998, "a2": 0.1, "a3": -0.02, "dt_s": 0.05}, "hold_s": 5, "n_setpoints": 1}})
        assert r.status_code == 201, r.text
        run = wait_run(c, r.json()["id"], timeout_s=20)
        assert run["status"] == "completed" and run["end_reason"] == "plan finished"


def test_hard_trip_on_an_injected_thermocouple_fault(server):
    with server.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post("/api/rig/output", json={"voltage": 2.0})
        wait_for(lambda: (c.get("/api/rig").json()["run"] or {}).get("n_samples", 0) >= 10, "samples")
        assert c.put("/api/rig/sim/faults", json={"tc_open": True}).json()["actuators"]["coil"]["tc_open"] is True
        got = wait_run(c, run["id"], timeout_s=10)
        state = c.get("/api/rig").json()
    assert got["status"] == "aborted" and "thermocouple silent" in got["end_reason"]
    assert "thermocouple" in state["fault"]
    assert state["manual_V"] == {"coil": 0.0} and state["last_sample"]["u"] < 0.5


def test_hard_trip_on_over_temperature(start_server):
    srv = start_server(args=["--sim-speed", "20", "--seed", "3"], env={"SMASENSE_TRIP_TEMPERATURE_C": "70"})
    with srv.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post("/api/rig/output", json={"voltage": 3.0})
        got = wait_run(c, run["id"], timeout_s=30)
        state = c.get("/api/rig").json()
        csv_text = c.get(f"/api/runs/{run['id']}/samples").text
    assert got["status"] == "aborted" and "over-temperature" in got["end_reason"]
    last = list(csv.DictReader(io.StringIO(csv_text)))[-1]
    assert 70.0 < float(last["T"]) < 73.0
    assert state["last_sample"]["u"] < 0.5


def test_power_supply_disconnect_aborts_the_run_and_clears_when_back(server):
    with server.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        wait_for(lambda: (c.get("/api/rig").json()["run"] or {}).get("n_samples", 0) >= 3, "samples")
        c.put("/api/rig/sim/faults", json={"psu_disconnected": True})
        got = wait_run(c, run["id"], timeout_s=10)
        assert got["status"] == "aborted" and "power supply not responding" in got["end_reason"]
        assert c.get("/api/rig").json()["fault"].startswith("rig:")
        c.put("/api/rig/sim/faults", json={"psu_disconnected": False})
        wait_for(lambda: not c.get("/api/rig").json()["safety"]["rig_lost"], "reconnection")
        ticks = c.get("/api/rig").json()["ticks"]
        wait_for(lambda: c.get("/api/rig").json()["ticks"] > ticks + 2, "ticks after reconnection")
        state = c.get("/api/rig").json()
    assert state["fault"] is None and state["tick_errors"] == 0
    assert state["safety"]["output_off"] and state["last_sample"]["u"] == 0.0, "back with the output off"


def test_the_active_supervisor_guards_manual_output_and_runs(fast_server):
    with fast_server.client() as c:
        cal = c.post("/api/runs", json={"kind": "thermal_calibration", "params": {"hold_s": 12}}).json()
        cal = wait_run(c, cal["id"])
        assert cal["status"] == "completed"
        tm_V = c.post("/api/thermal-models", json={"run_ids": [cal["id"]]}).json()
        tm_P = c.post("/api/thermal-models", json={"run_ids": [cal["id"]], "input": "P"}).json()
        assert tm_V["input"] == "V" and tm_P["input"] == "P" and tm_P["u_unit"] == "W"
        assert c.post(f"/api/thermal-models/{tm_V['id']}/activate", json={"T_max": 170}).status_code == 422
        assert c.post("/api/thermal-models/424242/activate", json={"T_max": 60}).status_code == 404
        # the power law with the thermocouple's lag compensated (2.6 s: the simulated junction's, docs/physics.md)
        r = c.post(f"/api/thermal-models/{tm_P['id']}/activate", json={"T_max": 60, "gamma": 0.8, "lead_s": 2.6})
        assert r.status_code == 200, r.text
        assert c.get("/api/rig").json()["supervisor"]["active"] == {
            "thermal_model_id": tm_P["id"], "T_max": 60, "gamma": 0.8, "input": "P", "lead_s": 2.6,
            "guard": "thermocouple", "structure": "affine"}
        # manual output, no run: 2.6 V would take the wire to ~150 degC; the supervisor holds it near 60
        assert c.post("/api/rig/output", json={"voltage": 2.6}).json()["voltage"] == {"coil": 2.6}
        def limited() -> bool:        # one snapshot: the flag and the sample it describes
            state = c.get("/api/rig").json()
            sample = state["last_sample"]
            return state["supervisor"]["limiting"] and sample["u_nom"] == 2.6 and sample["u"] < 2.6

        wait_for(limited, "the supervisor to limit", timeout_s=30)
        # a run that names no model of its own runs under the active one, and starts from the floor
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        assert run["thermal_model"]["actuators"]["coil"]["thermal_model_id"] == tm_P["id"]
        assert c.get("/api/rig").json()["manual_V"] == {"coil": 0.0}, "manual_V to the floor at run start"
        c.post("/api/rig/output", json={"voltage": 2.6})
        wait_for(lambda: (c.get("/api/rig").json()["run"] or {}).get("n_samples", 0) >= 400, "20 s of the run", 60)
        done = c.post(f"/api/runs/{run['id']}/stop").json()
        assert done["status"] == "stopped" and c.get("/api/rig").json()["manual_V"] == {"coil": 0.0}, "and at run end"
        table = list(csv.DictReader(io.StringIO(c.get(f"/api/runs/{run['id']}/samples?format=csv").text)))
        assert max(float(r["T"]) for r in table if r["T"]) <= 61.0, "within 1 degC of T_max"
        assert any(float(r["u"]) < float(r["u_nom"]) for r in table)
        # released: manual output is bounded by the hard trip alone again
        assert c.post("/api/thermal-models/deactivate").json() == {"active": None}
        assert c.get("/api/rig").json()["supervisor"]["active"] is None
    # the activation is stored per rig: a restart restores it
    with fast_server.client() as c:
        c.post(f"/api/thermal-models/{tm_V['id']}/activate", json={"T_max": 80, "gamma": 0.9})
    fast_server.stop()
    fast_server.start()
    with fast_server.client() as c:
        assert c.get("/api/rig").json()["supervisor"]["active"]["thermal_model_id"] == tm_V["id"]
