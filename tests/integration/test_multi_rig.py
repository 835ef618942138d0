"""A rig with several actuators end to end over REST (``--rig sim:two-limbs``): layout, per-coil
columns in the stream and the export, manual output per actuator, thermal calibration of each coil in
turn, a supervisor per coil, and babbling both limbs at once under every coil's T_max."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from tests.waiting import wait_for, wait_run

from .wsclient import read_stream

ACTS = ("limb0_fwd", "limb0_rev", "limb1_fwd", "limb1_rev")
# the paper's law bounds the modelled temperature; the thermocouple lags the wire, so the measured peak
# may pass T_max by a few degrees, as on the one-coil rig (docs/reliability.md): allowed here, stated
OVERSHOOT_C = 5.0
INLINE = {"a1": 0.9985, "a2": 0.0693, "a3": 0.0012, "dt_s": 0.05}      # the coils' thermal model at 20 Hz


@pytest.fixture
def two_limbs(start_server):
    return start_server(args=["--rig", "sim:two-limbs", "--sim-speed", "100", "--seed", "3"])


def test_two_limbs_calibrate_each_coil_supervise_and_babble_both_limbs(two_limbs):
    srv = two_limbs
    with srv.client() as c:
        state = c.get("/api/rig").json()
        assert [a["name"] for a in state["layout"]["actuators"]] == list(ACTS)
        assert {"T.limb0_fwd", "u.limb1_rev", "theta.limb1", "F_ext.limb0", "contact.limb1"} <= set(state["columns"])
        assert "T" not in state["columns"] and [a["name"] for a in state["actuators"]] == list(ACTS)
        hello, _ = read_stream(srv.ws_url, 0.1)
        assert hello["columns"] == state["columns"] and hello["units"]["T.limb1_rev"] == "degC"

        assert c.post("/api/rig/output", json={"voltage": 1.0}).status_code == 422        # which coil?
        assert c.post("/api/rig/output", json={"voltage": {}}).status_code == 422
        bad = c.post("/api/rig/output", json={"voltage": {"fwd": 1.0}})
        assert bad.status_code == 422 and "limb0_fwd" in bad.json()["detail"]
        ok = c.post("/api/rig/output", json={"voltage": {"limb1_rev": 1.5}}).json()["voltage"]
        assert ok["limb1_rev"] == 1.5 and ok["limb0_fwd"] == 0.0

        cal = c.post("/api/runs", json={"kind": "thermal_calibration",
                                        "params": {"steps_V": [1.4, 2.2, 0.8], "hold_s": 30}}).json()
        assert cal["params"]["actuators"] == list(ACTS)
        cal = wait_run(c, cal["id"])
        assert cal["status"] == "completed" and cal["columns"] == state["columns"]
        models = {}
        for a in ACTS:
            tm = c.post("/api/thermal-models", json={"run_ids": [cal["id"]], "actuator": a})
            assert tm.status_code == 201, tm.text
            models[a] = tm.json()
            assert models[a]["actuator"] == a and 0.9 < models[a]["a1"] < 1 and models[a]["a2"] > 0
        no_name = c.post("/api/thermal-models", json={"run_ids": [cal["id"]]})
        assert no_name.status_code == 422 and "name the one" in no_name.json()["detail"]

        wrong = c.post(f"/api/thermal-models/{models['limb0_rev']['id']}/activate",
                       json={"T_max": 95, "actuator": "limb0_fwd"})
        assert wrong.status_code == 422                       # fitted on another coil
        act = c.post(f"/api/thermal-models/{models['limb0_fwd']['id']}/activate",
                     json={"T_max": 95, "actuator": "limb0_fwd"})
        assert act.status_code == 200, act.text
        sup = {a["name"]: a["supervisor"] for a in c.get("/api/rig").json()["actuators"]}
        assert sup["limb0_fwd"]["active"]["T_max"] == 95 and sup["limb0_rev"]["active"] is None

        T_max = 100.0
        setpoints = {"limb0": [15.0, -15.0, 20.0], "limb1": [-15.0, 15.0, -20.0]}
        run = c.post(
            "/api/runs", json={"kind": "babbling", "params": {"hold_s": 60, "setpoints": setpoints, "T_max": T_max}}
        )
        assert run.status_code == 201, run.text
        run = run.json()
        during = c.get("/api/rig")
        assert during.status_code == 200, during.text
        assert all(a["supervisor"]["run"]["T_max"] == T_max for a in during.json()["actuators"])
        assert set(during.json()["run"]["progress"]["setpoints"]) == {"limb0", "limb1"}
        used = run["params"]["setpoints_used"]
        assert used == setpoints and run["thermal_model"]["actuators"]["limb0_fwd"]["id"] == models["limb0_fwd"]["id"]
        run = wait_run(c, run["id"])
        assert run["status"] == "completed", run
        text = c.get(f"/api/runs/{run['id']}/samples?format=csv").text
        marks = [a["text"] for a in c.get(f"/api/runs/{run['id']}/annotations").json()]
        assert "limb0: setpoint 15 deg" in marks and "limb1: setpoint -20 deg" in marks, marks
    table = list(csv.DictReader(io.StringIO(text)))
    col = {k: np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in table]) for k in table[0]}
    for a in ACTS:
        assert np.nanmax(col[f"T.{a}"]) < T_max + OVERSHOOT_C, a
    for limb in ("limb0", "limb1"):
        recorded = set(np.unique(col[f"setpoint.{limb}"][np.isfinite(col[f"setpoint.{limb}"])]))
        assert recorded == set(used[limb])
        theta = col[f"theta.{limb}"]
        assert np.nanmax(theta) - np.nanmin(theta) > 10.0      # each limb moved: both driven at once
    # one signed command per limb: in the antagonist mode a limb's two coils are never driven together;
    # the limb follows its signed setpoints (median error over the second half of each hold)
    t = col["t"]
    for limb in ("limb0", "limb1"):
        fwd, rev = col[f"u_nom.{limb}_fwd"], col[f"u_nom.{limb}_rev"]
        assert not np.any((fwd > 0) & (rev > 0))
        late = (t % 60.0) > 40.0
        error = np.abs(col[f"setpoint.{limb}"] - col[f"theta.{limb}"])[late]
        # measured 3.5-6.6 deg: each hold overshoots and the heated coil's hysteresis holds it (the PI's
        # signed output stays positive while its integral unwinds); 0.7-1.1 deg with 90-s holds
        assert np.nanmedian(error) < 8.0


def test_a_fault_on_one_coil_floors_every_coil_on_the_tick_that_sees_it(two_limbs):
    with two_limbs.client() as c:
        c.post("/api/rig/output", json={"voltage": {"limb0_fwd": 2.0, "limb1_fwd": 1.5}})
        assert c.put("/api/rig/sim/faults", json={"tc_open": True}).status_code == 422      # which coil?
        r = c.put("/api/rig/sim/faults", json={"tc_open": True, "actuator": "limb1_rev"})
        assert r.status_code == 200 and r.json()["actuators"]["limb1_rev"]["tc_open"] is True
        state = wait_for(lambda: (s := c.get("/api/rig").json())["fault"] and s, "the fault", 20.0)
        assert state["fault"].startswith("limb1_rev: ")
        rows = c.get("/api/stream/history", params={"max_points": 100000}).json()["rows"]
    driven = [k for k, r in enumerate(rows) if r["u.limb0_fwd"] == pytest.approx(2.0)]
    assert driven, "the manual voltage never reached the coil"
    seen = [k for k in range(driven[0], len(rows)) if rows[k]["T.limb1_rev"] is None]
    assert seen, "no tick saw the open thermocouple"
    first, before = rows[seen[0]], rows[seen[0] - 1]
    assert before["u.limb0_fwd"] == pytest.approx(2.0)                  # commanded until then
    for a in ACTS:            # floored on that very tick: the current floor (0.2 A, 3 % margin) across its R then
        # (not a floor read at another moment: a coil that was hot, or warmed by its neighbour, has another R)
        R = first[f"R.{a}"] if first[f"R.{a}"] is not None else before[f"R.{a}"]
        assert first[f"u.{a}"] == pytest.approx(0.2 * 1.03 * R, rel=0.05), a


class _PushesOnFwd:
    """A batch plan: ``fwd`` held at 2.1 V, a 3-s push every 6 s from 20 s (forces seeded): the training
    pushes at exact rig times, so the fitted model does not depend on how fast a REST client was."""

    def __init__(self, rig, forces) -> None:
        self.rig, self.forces, self.k = rig, list(forces), 0

    def command(self, t_s, sample):
        from smasense.control.plans import Command

        if self.k < len(self.forces) and t_s >= 20.0 + 6.0 * self.k:
            self.rig.push(float(self.forces[self.k]), 3.0)
            self.k += 1
        return Command({"fwd": 2.1, "rev": 0.0}, {})

    def done(self, t_s):
        return t_s >= 20.0 + 6.0 * len(self.forces) + 3.0

    def progress(self, t_s):
        return {"elapsed_s": t_s}


def test_push_demo_on_the_pair_detects_contact_from_the_named_columns(start_server, tmp_path):
    """The paper's limb with both coils: a contact-force model on named columns (T.fwd, R.fwd, theta),
    fitted on pushes (recorded in batch at exact rig times, through the live tick), thresholded and
    activated over REST, fills the limb's F_hat and contact live."""
    from smasense.control.batch import run_plan
    from smasense.rig.base import SimClock
    from smasense.rig.sim.rig import built_in
    from smasense.storage import Storage

    db = f"sqlite:///{tmp_path / 'pair.db'}"
    rig = built_in("sim:pair", seed=3, clock=SimClock(None))
    samples, reason = run_plan(rig, _PushesOnFwd(rig, np.random.default_rng(0).uniform(0.01, 0.05, 25)), rate_hz=20.0)
    assert reason == "completed"
    st = Storage(db)
    train = st.import_run("contact_test", {"purpose": "pushes on the held pair"}, samples, columns=rig.layout.columns(),
                          rig={"kind": "sim", "layout": rig.layout.public()})
    st.close()
    srv = start_server(args=["--rig", "sim:pair", "--sim-speed", "40", "--seed", "3"], db_url=db)
    with srv.client() as c:
        def sim_t() -> float:
            return (c.get("/api/rig").json()["last_sample"] or {}).get("t") or 0.0

        def pushes(forces, start_s: float = 20.0, gap_s: float = 3.0) -> None:
            """Pushes of 3 s, each sent once the rig's clock shows the last one over by ``gap_s``: a request
            that a busy machine delays (at 40x, 0.1 s of wall time is 4 s of the rig's) spaces them further
            apart, never closer (they were once scheduled on the clock, and two merged under load)."""
            ready = sim_t() + start_s
            for f in forces:
                wait_for(lambda: sim_t() >= ready, "the rig's clock", 20)
                r = c.post("/api/rig/sim/push", json={"force_N": float(f), "duration_s": 3.0})
                assert r.status_code == 200, r.text
                ready = sim_t() + 3.0 + gap_s              # at the latest the push began now
            wait_for(lambda: sim_t() >= ready, "the last push to end", 20)

        fit = c.post("/api/models", json={"kind": "contact_force", "run_ids": [train["id"]], "degree": 2,
                                          "inputs": ["T.fwd", "R.fwd", "theta"], "target": "F_ext", "regimes": "none"})
        assert fit.status_code == 201, fit.text
        model = fit.json()
        assert model["inputs"] == ["T.fwd", "R.fwd", "theta"]
        th = c.post(f"/api/models/{model['id']}/threshold", json={"objective": "f1", "contact_floor_N": 0.008})
        assert th.status_code == 200, th.text
        assert c.post(f"/api/models/{model['id']}/activate").status_code == 200
        live = c.get("/api/rig").json()["estimator"]
        assert live["limbs"]["limb"]["contact_force_model_id"] == model["id"]

        test = c.post("/api/runs", json={"kind": "contact_test", "params": {}}).json()
        c.post("/api/rig/output", json={"voltage": {"fwd": 2.1}})
        pushes([0.04] * 5)
        test = c.post(f"/api/runs/{test['id']}/stop").json()
        rows = c.get(f"/api/runs/{test['id']}/samples", params={"format": "json"}).json()["rows"]
    F = np.array([r["F_ext"] if r["F_ext"] is not None else 0.0 for r in rows])
    level = np.array([r["contact"] if r["contact"] is not None else -1 for r in rows])
    assert np.all(level >= 0)                                  # the live model filled every tick
    # per push (a stretch of F_ext above 20 mN): the indicator says contact during it; at rest (1 s from any
    # push) it says none. The live pushes are REST-timed: their onsets and releases, where the estimate and
    # the plate part, fall where they fall
    pushed = np.convolve(F > 0.02, np.ones(21), mode="same") > 0           # the plate's noise merged over 1 s
    starts = np.flatnonzero(pushed[1:] & ~pushed[:-1]) + 1
    ends = np.flatnonzero(~pushed[1:] & pushed[:-1]) + 1
    assert len(starts) == 5 and len(ends) == 5, (starts, ends)
    assert all(level[a:b].max() >= 1 for a, b in zip(starts, ends)), "a push the indicator missed"
    near = np.convolve(pushed, np.ones(41), mode="same") > 0             # within 1 s (20 ticks) of a push
    # at rest the indicator says none (a detector stuck on "contact" scores 0 here)
    assert (~near).sum() > 200 and np.mean(level[~near] == 0) > 0.9


def test_two_limbs_pose_per_limb_theta_source_and_the_reflex_by_limb(start_server, tmp_path):
    """Issue 21 on a rig with several limbs: a pose model on one limb's coils fills that limb's theta_hat
    only; a run on the estimate needs a pose model on every limb it babbles; the reflex names its limb."""
    from smasense.control.babbling import BabblingParams
    from smasense.control.batch import simulate_babbling
    from smasense.control.thermal import ThermalModel
    from smasense.storage import Storage

    tm = ThermalModel(**INLINE)
    params = BabblingParams(T_max=110, setpoint_range=(-30, 30), n_setpoints=10, hold_s=30, seed=4)
    samples, info = simulate_babbling(params, thermal_model=tm, seed=4, rig="sim:two-limbs")
    db = f"sqlite:///{tmp_path / 'limbs.db'}"
    st = Storage(db)
    train = st.import_run("babbling", {"purpose": "signed babbling"}, samples, columns=info["columns"],
                          rig={"kind": "sim", "layout": info["layout"]})
    st.close()
    srv = start_server(args=["--rig", "sim:two-limbs", "--sim-speed", "50", "--seed", "3"], db_url=db)
    coils = ["T.limb0_fwd", "R.limb0_fwd", "T.limb0_rev", "R.limb0_rev"]
    with srv.client(timeout=60) as c:
        m = c.post(
            "/api/models",
            json={
                "kind": "pose",
                "run_ids": [train["id"]],
                "inputs": coils,
                "target": "theta.limb0",
                "degree": 2,
                "regimes": "none",
            },
        )
        assert m.status_code == 201, m.text
        assert c.post(f"/api/models/{m.json()['id']}/activate").status_code == 200
        s = wait_for(lambda: (x := c.get("/api/rig").json()["last_sample"]) and x["theta_hat.limb0"] is not None and x,
                     "limb0's theta_hat", 20)
        assert s["theta_hat.limb1"] is None and s["bend.limb0"] is not None and s["bend.limb1"] is not None
        params = {
            "thermal_model": INLINE,
            "setpoints": {"limb0": [10.0, -10.0]},
            "hold_s": 20,
            "theta_source": "estimate",
        }
        refused = c.post("/api/runs", json={"kind": "babbling", "params": params})
        assert refused.status_code == 422 and "limb1" in refused.text, refused.text
        run = c.post("/api/runs", json={"kind": "babbling", "params": params | {"limbs": ["limb0"]}})
        assert run.status_code == 201, run.text
        done = wait_run(c, run.json()["id"], timeout_s=60)
        assert done["status"] == "completed", done
        rows = c.get(f"/api/runs/{done['id']}/samples?format=json").json()["rows"]
        assert max(max(r["u.limb0_fwd"], r["u.limb0_rev"]) for r in rows) > 1.0, \
            "the babbled limb was driven (limb1, with no pose model and no setpoint, is no reason to floor it)"
        limb0 = done["summary"]["limbs"]["limb0"]
        assert limb0["theta_source"] == "estimate" and limb0["tracking_error_deg"] is not None
        assert limb0["source_error_deg"] is not None
        r = c.post("/api/reflex", json={"limit_N": 0.05})
        assert r.status_code == 422 and "name one of" in r.text
        r = c.post("/api/reflex", json={"limit_N": 0.05, "limb": "limb1"})
        assert r.status_code == 422 and "no active contact_force model" in r.text
        r = c.post("/api/rig/sim/push", json={"force_N": 0.05, "duration_s": 1.0, "limb": "limb0", "at_mm": 300})
        assert r.status_code == 422 and r.json()["field"] == "at_mm", r.text
        assert c.post("/api/rig/sim/push", json={"force_N": 0.05, "duration_s": 1.0, "limb": "limb0",
                                                 "at_mm": 30}).status_code == 200
        placed = c.put("/api/rig/sim", json={"plate_mm": 5.0, "limb": "limb1", "plate_at_mm": 40.0})
        assert placed.status_code == 200, placed.text
        assert c.get("/api/rig").json()["sim"]["plates"]["limb1"] == {"plate_mm": 5.0, "side": 1, "at_mm": 40.0}
