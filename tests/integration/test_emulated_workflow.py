"""The paper's workflow on emulated hardware, through a real server and the unchanged drivers: thermal
calibration and fit, a supervised babbling run, a contact-force model fitted on a short plate campaign
(the emulator moves the plate, as an operator would), activation, and a finger push seen by the live
contact indicator.

The emulator runs at 10x real time, so plan durations (in the server's wall-clock seconds) are a tenth
of the simulated ones they stand for, and the babbling PI's gains, which are per wall second, are scaled
up to match (with the defaults the limb rose only 13 deg in a 5 s hold at 5x, and at 10x never reached
the plates). The models fitted hold for this speed and this loop rate.
"""

from __future__ import annotations

import pytest

from smasense.emulate.emulator import Emulator
from tests.waiting import wait_for, wait_run

from .wsclient import read_stream, rows

SPEED = 5.0


@pytest.fixture
def emulated(start_server, tmp_path):
    emulator = Emulator(seed=21, speed=SPEED).start()
    rig_file = emulator.write_rig_file(tmp_path / "rig.toml")
    # the instruments answer from threads of this test's process: beside a CPU-bound process a supply reply
    # once took over the 500 ms VISA timeout and the campaign aborted, as it should on a silent supply. A
    # hung instrument is test_emulated_faults.py's case, not this one's: its replies get 2 s here (the
    # thermocouple's and force plate's 1 s), the rig file's own limits for a slow instrument
    text = rig_file.read_text().replace("timeout_ms = 500", "timeout_ms = 2000")
    text = text.replace("timeout_s = 0.2", "timeout_s = 1.0")
    assert "timeout_ms = 2000" in text and "timeout_s = 1.0" in text
    rig_file.write_text(text)
    # the emulator's clock runs SPEED x wall time, so the overrun limit (rig seconds) scales with it; 1 s of
    # wall time, as the overrun itself is not under test here and a machine busy with the rest of the
    # suite held the loop 0.27 s once (tests/unit/test_fail_safe.py tests the overrun)
    server = start_server(args=["--rig", str(rig_file)], env={"SMASENSE_OVERRUN_LIMIT_S": str(1.0 * SPEED)})
    yield emulator, server
    server.stop()
    emulator.close()


def test_calibrate_babble_campaign_fit_activate_detect_on_emulated_hardware(emulated):
    emulator, srv = emulated
    with srv.client() as c:
        assert c.get("/api/rig").json()["rig"]["kind"] == "hardware"
        cal = c.post("/api/runs", json={"kind": "thermal_calibration", "params": {
            "steps_V": [1.2, 2.3, 0.7, 2.0], "hold_s": 30 / SPEED}}).json()
        cal = wait_run(c, cal["id"], timeout_s=120)
        assert cal["status"] == "completed", cal
        assert cal["rig"]["loop_rate_hz"] == 20.0        # what a fit on it steps at, not its clock's jittered gaps
        tm = c.post("/api/thermal-models", json={"run_ids": [cal["id"]]})
        assert tm.status_code == 201, tm.text
        tm = tm.json()
        assert 0.9 < tm["a1"] < 1.0 and tm["a2"] > 0 and tm["rmse_C"] < 1.0

        # T_max 95: the 38-degree hold needs more than the supervisor allows, however late the loaded loop ticks
        # (at 100 it limited on 16 of 152 ticks alone, and on none in one loaded CI run). SPEED 5, not 10: a late
        # tick of the server's loop is SPEED times as much rig time at the last command, and at 10 the reading
        # peaked at 102.5 degC in a CI run beside a CPU-bound process; at 5, beside two, 96.5-96.75 degC, the
        # supervisor limiting on 111-135 of 301 ticks
        free = c.post("/api/runs", json={"kind": "babbling", "params": {
            "T_max": 95, "gamma": 0.8, "thermal_model_id": tm["id"], "setpoint_range": [10, 40], "n_setpoints": 3,
            "hold_s": 25 / SPEED, "seed": 1, "kp": 0.12, "ki": 0.004 * SPEED}})
        assert free.status_code == 201, free.text
        free = wait_run(c, free.json()["id"], timeout_s=120)
        assert free["status"] == "completed", free
        table = c.get(f"/api/runs/{free['id']}/samples?format=json").json()["rows"]
        thetas = [r["theta"] for r in table if r["theta"] is not None]
        assert max(thetas) - thetas[0] > 15, "the camera saw the limb bend"
        marks = [a["text"] for a in c.get(f"/api/runs/{free['id']}/annotations").json()]
        assert "supervisor limiting" in marks, marks
        assert max(r["T"] for r in table if r["T"] is not None) <= 95 + 6, (
            "the supervisor held (thermocouple lag aside)"
        )

        camp = c.post("/api/campaigns", json={"plate_mm": [20.0], "T_max": [120.0], "params": {
            "thermal_model_id": tm["id"], "setpoint_range": [15, 45], "n_setpoints": 3, "hold_s": 25 / SPEED,
            "seed": 2, "kp": 0.12, "ki": 0.004 * SPEED}}).json()
        camp = wait_for(lambda: (g := c.get(f"/api/campaigns/{camp['id']}").json())["status"]
                        not in ("running", "waiting_operator") and g, "the campaign to end", timeout_s=150, poll_s=0.3)
        assert camp["status"] == "completed", (camp["reason"], camp)
        plate_runs = camp["run_ids"]
        contact = [r for rid in plate_runs for r in c.get(f"/api/runs/{rid}/samples?format=json").json()["rows"]
                   if r["F_ext"] is not None and r["F_ext"] > 0.05]
        assert contact, "the limb met the emulated plate: the force plate read it"

        m = c.post("/api/models", json={"kind": "contact_force", "run_ids": [*plate_runs, free["id"]],
                                        "inputs": ["T", "R", "theta"], "degree": 2})
        assert m.status_code == 201, m.text
        model_id = m.json()["id"]
        th = c.post(f"/api/models/{model_id}/threshold", json={"objective": "f1", "contact_floor_N": 0.05,
                                                              "high_force_N": None})
        assert th.status_code == 200, th.text
        assert c.post(f"/api/models/{model_id}/activate").json()["active"] is True

        assert c.put("/api/rig/sim", json={"plate_mm": None}).status_code == 200     # the plate out of the way
        c.post("/api/rig/output", json={"voltage": 2.2})
        wait_for(lambda: ((s := c.get("/api/rig").json()["last_sample"] or {}).get("theta") or 0) >= 20 and s,
                 "the limb bent past 20 deg", timeout_s=60, poll_s=0.2)
        _, before = read_stream(srv.ws_url, 1.5)
        F_before = max(r["F_hat"] for r in rows(before) if r["F_hat"] is not None)
        c.post("/api/rig/sim/push", json={"force_N": 0.4, "duration_s": 10.0})
        _, messages = read_stream(srv.ws_url, 5.0, until=lambda ms: any(
            (r["F_hat"] or 0) > F_before + 0.03 and r["contact"] for r in rows(ms)))
    during = rows(messages)
    # the model was fitted on a short campaign: judge it by the push it must see, not by a perfect idle
    assert max(r["F_hat"] or 0 for r in during) > F_before + 0.03, "the estimate rose with the push"
    assert max(r["contact"] or 0 for r in during) >= 1, "the live indicator saw the push"
