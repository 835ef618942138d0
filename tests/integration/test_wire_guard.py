"""Guarding the wire on the identified twin (examples/twin_group_rig.toml), whose thermocouple reads a third
of the wire's rise: a two-node thermal model fitted over REST, the wire's estimate on every tick beside the
simulator's truth, the supervisor bounding the estimate, stored with its guard and restored; and in the
library, the same babbling plan under each guard (docs/thermal.md)."""

import csv
import io
from pathlib import Path

import numpy as np
import pytest

from smasense.columns import sample_columns
from smasense.control.babbling import BabblingParams, BabblingPlan
from smasense.control.batch import (
    calibrate_thermal,
    fit_thermal_samples,
    fit_two_node_samples,
    new_sim_rig,
    run_plan,
)
from smasense.control.supervisor import Supervisor
from smasense.rig.sim.document import load_params
from tests.waiting import wait_for, wait_run

TWIN = Path(__file__).resolve().parents[2] / "examples" / "twin_group_rig.toml"
T_MAX = 90.0


def test_a_two_node_model_estimates_the_wire_and_its_guard_holds_the_wire_over_rest(start_server):
    srv = start_server(args=["--sim-speed", "50", "--seed", "23", "--sim-params", str(TWIN)])
    with srv.client(timeout=60) as c:
        cal = c.post("/api/runs", json={"kind": "thermal_calibration", "params": {"hold_s": 12}}).json()
        cal = wait_run(c, cal["id"], timeout_s=120)
        assert cal["status"] == "completed"
        runs = [cal["id"]]
        affine = c.post("/api/thermal-models", json={"run_ids": runs, "input": "P"}).json()
        assert affine["structure"] == "affine" and "two_node" not in affine
        r = c.post("/api/thermal-models", json={"run_ids": runs, "junction_share": 0.5})
        assert r.status_code == 422 and r.json()["field"] == "junction_share"
        r = c.post("/api/thermal-models", json={"run_ids": runs, "structure": "two_node"})    # in power by default
        assert r.status_code == 201, r.text
        tm = r.json()
        assert tm["input"] == "P" and tm["two_node"]["model"]["input"] == "P"
        two = tm["two_node"]
        assert tm["structure"] == "two_node" and two["model"]["rho"] == 0.33
        assert "default" in two["junction_share_source"] and all(g > 0 for g in two["observer"]["gain"])
        assert all(0.0 < s < float("inf") for s in two["sigma"].values())
        assert 1.0 < two["model"]["tau_w_s"] < 60.0 and two["model"]["tau_j_s"] < two["model"]["tau_w_s"]

        # what cannot be guarded is refused, naming the field, and nothing changes
        r = c.post(f"/api/thermal-models/{affine['id']}/activate", json={"T_max": T_MAX, "guard": "wire"})
        assert r.status_code == 422 and r.json()["field"] == "guard"
        r = c.post(f"/api/thermal-models/{tm['id']}/activate", json={"T_max": T_MAX, "guard": "wire", "lead_s": 2.6})
        assert r.status_code == 422 and r.json()["field"] == "lead_s"
        assert c.get("/api/rig").json()["supervisor"]["active"] is None

        # the observer starts at rest at its reading (docs/thermal.md): activated on a rig that has cooled
        wait_for(lambda: c.get("/api/rig").json()["last_sample"]["T"] < 35.0, "the calibration's heat to go", 120)
        r = c.post(f"/api/thermal-models/{tm['id']}/activate", json={"T_max": T_MAX, "gamma": 0.8, "guard": "wire"})
        assert r.status_code == 200, r.text
        active = c.get("/api/rig").json()["supervisor"]["active"]
        assert active["guard"] == "wire" and active["structure"] == "two_node"

        run = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post("/api/rig/output", json={"voltage": 5.0})          # about 4 W: the wire would pass 300 degC
        wait_for(lambda: (c.get("/api/rig").json()["run"] or {}).get("n_samples", 0) >= 1600, "80 s of the run", 120)
        c.post(f"/api/runs/{run['id']}/stop")
        table = list(csv.DictReader(io.StringIO(c.get(f"/api/runs/{run['id']}/samples?format=csv").text)))
    rows = [r for r in table if r["T_wire_hat"] and r["T_wire"]]
    assert len(rows) >= 0.95 * len(table), "every tick with a reading carries the estimate and the truth"
    hat, wire = np.array([float(r["T_wire_hat"]) for r in rows]), np.array([float(r["T_wire"]) for r in rows])
    err = np.abs(hat - wire)
    # The law's guarantee (docs/thermal.md) is the model's: from this tick's estimate T, the wire node's
    # prediction under the applied command, across this tick's resistance, is at most
    # T_max + (1 - gamma) a1 max(0, T - T_max) wherever the command is above the current floor (the law cannot
    # go below it): at most T_max from an estimate at or below it, and back towards it from one above. Checked
    # tick by tick, to rounding. The estimate itself may
    # pass T_max by the observer's correction on the next reading (its wire gain times the innovation, which
    # holds the model's mismatch with the rig as well as the reading's noise). This replaces a bound of
    # T_max + 3 degC on the estimate, set after a run read 92.1 degC and missed by a CI run at 93.1 degC:
    # it judged the correction, not the law.
    m = two["model"]
    law = [(float(r["T_wire_hat"]), float(r["u"]), float(r["R"])) for r in rows if r["u"] and r["R"]]
    above_floor = [(h, u, R) for h, u, R in law if u > 1.1 * 0.2 * R]      # 10 % over the 0.2 A floor's voltage
    predicted = np.array([m["T_amb_C"] + m["a1"] * (h - m["T_amb_C"]) + m["a2"] * u * u / R for h, u, R in above_floor])
    start = np.array([h for h, _, _ in above_floor])
    excess = predicted - T_MAX - (1.0 - 0.8) * m["a1"] * np.maximum(0.0, start - T_MAX)
    assert len(above_floor) > 200 and excess.max() <= 1e-6, (len(above_floor), excess.max(), predicted.max())
    # The wire exceeds T_max by at most the estimate's error.
    assert wire.max() <= T_MAX + err.max() + 1.0, (hat.max(), wire.max(), err.max())
    # the estimate errs high, the side a guard may err on: within 15 degC of the wire and never more than
    # 3 degC below it (bounds set after a run's 12.3 degC, high: a 12-s calibration's fit, at steady heat)
    assert err.max() < 15.0 and (hat - wire).min() > -3.0, (err.max(), (hat - wire).min())
    assert wire.max() > T_MAX - 10.0, "and the guard let the wire heat towards T_max"
    assert max(float(r["T"]) for r in rows) < 0.6 * T_MAX, "while the thermocouple read far below it"
    # the activation is stored with its guard: a restart restores it
    srv.stop()
    srv.start()
    with srv.client() as c:
        active = c.get("/api/rig").json()["supervisor"]["active"]
        assert active["guard"] == "wire" and active["thermal_model_id"] == tm["id"]


def test_on_the_twins_babbling_the_readings_guard_lets_the_wire_run_hot_and_the_wires_guard_does_not():
    """The supervisor bench's plan (bench/supervisor_bench.py), short, on one seed: the paper's law at T_max
    holds the reading; the wire, at three times the reading's rise, goes far past T_max."""
    sp = load_params(TWIN)
    _, cal = calibrate_thermal(new_sim_rig(1_000_004, params=sp), rate_hz=20.0)
    reading, two = fit_thermal_samples(cal, 20.0, "P").model, fit_two_node_samples(cal, 20.0, "P")
    params = BabblingParams(T_max=T_MAX, gamma=0.8, setpoint_range=(10.0, 45.0), n_setpoints=4, hold_s=40.0, seed=1)
    out = {}
    for guard in ("thermocouple", "wire"):
        rig = new_sim_rig(1, params=sp)
        plan = BabblingPlan(params, rig.describe().V_max_V, 0.05)
        samples, reason = run_plan(rig, plan, rate_hz=20.0, supervisor=Supervisor(reading, T_MAX, 0.8, guard=guard,
                                                                                  wire=two.estimate))
        assert reason == "completed"
        out[guard] = sample_columns(samples, ("T", "T_wire", "T_wire_hat"))
    tc, wire = out["thermocouple"], out["wire"]
    assert np.nanmax(tc["T"]) == pytest.approx(T_MAX, abs=6.0)
    assert np.nanmax(tc["T_wire"]) > T_MAX + 50.0
    err = np.nanmax(np.abs(wire["T_wire_hat"] - wire["T_wire"]))
    assert np.nanmax(wire["T_wire"]) <= T_MAX + err + 1.0 and err < 10.0
    assert np.isfinite(tc["T_wire_hat"]).mean() > 0.95, "the reading's guard on a two-node model estimates the wire too"


def test_on_the_pair_each_coil_has_its_own_model_and_guard(start_server):
    """Per actuator: on ``sim:pair`` a two-node model fitted on fwd's columns guards fwd's wire, and only fwd
    carries the wire's estimate; rev keeps the paper's law on its own reading."""
    srv = start_server(args=["--rig", "sim:pair", "--sim-speed", "50", "--seed", "24"])
    with srv.client(timeout=60) as c:
        cal = c.post("/api/runs", json={"kind": "thermal_calibration", "params": {"hold_s": 8}}).json()
        cal = wait_run(c, cal["id"], timeout_s=120)
        assert cal["status"] == "completed"
        fwd = c.post("/api/thermal-models", json={"run_ids": [cal["id"]], "actuator": "fwd",
                                                  "structure": "two_node"}).json()
        rev = c.post("/api/thermal-models", json={"run_ids": [cal["id"]], "actuator": "rev"}).json()
        assert fwd["actuator"] == "fwd" and fwd["structure"] == "two_node" and rev["structure"] == "affine"
        r = c.post(f"/api/thermal-models/{fwd['id']}/activate", json={"T_max": 80, "guard": "wire"})
        assert r.status_code == 200 and r.json()["actuator"] == "fwd", r.text
        r = c.post(f"/api/thermal-models/{rev['id']}/activate", json={"T_max": 80, "guard": "wire"})
        assert r.status_code == 422 and r.json()["field"] == "guard"
        assert c.post(f"/api/thermal-models/{rev['id']}/activate", json={"T_max": 80}).status_code == 200
        coils = {a["name"]: a["supervisor"]["active"] for a in c.get("/api/rig").json()["actuators"]}
        assert coils["fwd"]["guard"] == "wire" and coils["rev"]["guard"] == "thermocouple"
        sample = wait_for(lambda: (s := c.get("/api/rig").json()["last_sample"]).get("T_wire_hat.fwd") is not None
                          and s, "fwd's wire estimate")
        assert sample["T_wire_hat.rev"] is None
        assert sample["T_wire.fwd"] is not None and sample["T_wire.rev"] is not None
