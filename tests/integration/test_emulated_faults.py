"""Transport-level faults on emulated hardware, through a real server and the unchanged drivers: for each,
the server's fault, the safe output (as the emulated supply sees it) and the aborted run; then recovery."""

from __future__ import annotations

import httpx
import pytest

from smasense.emulate.emulator import Emulator
from tests.conftest import ServerProcess
from tests.waiting import wait_for

FLOOR_MAX_V = 0.45


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("emulated")
    emulator = Emulator(seed=11, speed=1.0).start()
    rig_file = emulator.write_rig_file(tmp / "rig.toml")
    # the overrun limit is not under test here (tests/unit/test_fail_safe.py has it): on a machine busy
    # with the rest of the suite the loop was once held 0.27 s and the run aborted before its fault
    server = ServerProcess(tmp, args=["--rig", str(rig_file)], env={"SMASENSE_OVERRUN_LIMIT_S": "1.0"}).start()
    yield emulator, server
    server.stop()
    emulator.close()


CLEAR = {"psu": {"refuse": False, "mute": False},
         "thermocouple": {"garbled": False, "partial": False, "silent": False, "open": False},
         "force_plate": {"garbled": False, "partial": False, "silent": False},
         "camera": {"freeze": False, "drop": False, "lose_tag": False}}

CASES = [
    # (fault, the reasons the run's end may give (one of them), what safe looks like: "floor" the supply
    #  set to the floor; "lost" the supply unreachable, the rig declared lost; "back" reconnected at once, output off)
    ({"psu": {"drop": True}}, ("rig:",), "back"),
    ({"psu": {"refuse": True}}, ("rig:",), "lost"),
    ({"psu": {"mute": True}}, ("rig:",), "lost"),
    ({"thermocouple": {"garbled": True}}, ("thermocouple silent",), "floor"),
    # a partial or silent line makes the driver wait for its read timeout: the tick may overrun first
    ({"thermocouple": {"partial": True}}, ("thermocouple silent", "tick overran"), "floor"),
    ({"thermocouple": {"silent": True}}, ("thermocouple silent", "tick overran"), "floor"),
    ({"thermocouple": {"open": True}}, ("thermocouple silent",), "floor"),
    ({"camera": {"freeze": True}}, ("camera silent",), "floor"),
    ({"camera": {"drop": True}}, ("camera silent",), "floor"),
    ({"camera": {"lose_tag": True}}, ("camera silent",), "floor"),
]


def _running_before_the_fault(c, attempts: int = 3):
    """A manual run at 1.5 V with 20 samples recorded, the precondition of every case.

    The emulator's instruments live in this test process: on a machine busy with the rest of the suite a
    supply reply once took longer than the 500 ms VISA timeout before any fault was injected, and the run
    aborted as it should. That abort is not the case under test, so the precondition is tried again (at
    most ``attempts`` times, each end reason kept in the failure message)."""
    reasons = []
    for _ in range(attempts):
        wait_for(lambda: not c.get("/api/rig").json()["safety"]["rig_lost"], "the rig reachable", 30)
        wait_for(lambda: c.get("/api/rig").json()["fault"] is None, "no fault before the case", 30)
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        assert c.post("/api/rig/output", json={"voltage": 1.5}).status_code == 200
        wait_for(lambda: (c.get("/api/rig").json()["run"] or {}).get("n_samples", 0) >= 20
                 or c.get(f"/api/runs/{run['id']}").json()["status"] != "running", "20 samples")
        before = c.get(f"/api/runs/{run['id']}").json()
        if before["status"] == "running":
            return run, before
        reasons.append(before["end_reason"])
    before["end_reason"] = "; ".join(reasons)
    return run, before


@pytest.mark.parametrize("fault,reasons,safe", CASES, ids=lambda v: str(v) if isinstance(v, dict) else None)
def test_a_transport_fault_aborts_the_run_with_the_output_safe(bench, fault, reasons, safe):
    emulator, server = bench
    with server.client() as c:
        run, before = _running_before_the_fault(c)
        assert before["status"] == "running", f"the run ended before the fault was injected: {before['end_reason']}"
        assert emulator.bench.channels[1].voltage_set_V == pytest.approx(1.5)
        faults_before = c.get("/api/rig").json()["safety"]["faults"]
        emulator.set_faults(fault)
        got = wait_for(lambda: (r := c.get(f"/api/runs/{run['id']}").json())["status"] != "running" and r,
                       "the run to end")
        assert got["status"] == "aborted", got
        assert any(got["end_reason"].startswith(r) for r in reasons), got["end_reason"]
        state = c.get("/api/rig").json()
        assert state["safety"]["faults"] > faults_before, "the fault was raised and counted"
        if safe == "floor":
            assert emulator.bench.channels[1].voltage_set_V <= FLOOR_MAX_V, "the supply was set to the floor"
        elif safe == "lost":
            assert state["safety"]["rig_lost"], "the supply cannot be reached: the rig is declared lost"
        emulator.set_faults(CLEAR)
        if safe in ("lost", "back"):      # back after the loss: the server switches the output off
            wait_for(lambda: c.get("/api/rig").json()["safety"]["output_off"], "reconnection", 30)
            wait_for(lambda: emulator.bench.channels[1].voltage_set_V == 0.0, "the output off at reconnect")
        wait_for(lambda: c.get("/api/rig").json()["fault"] is None, "the fault cleared", 30)


def test_protection_changed_under_the_server_is_a_fault(bench):
    """Any local client may reprogram the supply, as on a real one: the server reads every channel's
    protection back within a few seconds of rig time during a run and faults while it differs: a raised level,
    then the protection switched off. (Before the module's last test, whose second server switches the shared
    supply off when it closes.)"""
    import socket

    emulator, server = bench
    with server.client() as c, socket.create_connection(("127.0.0.1", emulator.psu.port), timeout=10) as other:
        set_at_connect = emulator.psu.instrument.handle("VOLT:PROT?")
        for change, says in (("VOLT:PROT 3.5", "over-voltage level reads"),
                             ("VOLT:PROT:STAT OFF", "over-voltage protection is off")):
            run, before = _running_before_the_fault(c)
            assert before["status"] == "running", before["end_reason"]
            other.sendall(change.encode() + b"\n")
            got = wait_for(lambda: (r := c.get(f"/api/runs/{run['id']}").json())["status"] != "running" and r,
                           "the run to end", 30)
            assert got["status"] == "aborted" and says in got["end_reason"], got["end_reason"]
            assert emulator.bench.channels[1].voltage_set_V <= FLOOR_MAX_V, "the supply was set to the floor"
            other.sendall(f"VOLT:PROT {set_at_connect}\nVOLT:PROT:STAT ON\n".encode())
            wait_for(lambda: c.get("/api/rig").json()["fault"] is None, "the fault cleared once it reads back", 30)

def test_an_optional_sensor_fault_does_not_stop_the_run(bench):
    """The force plate is ground truth, not safety: garbled lines leave F_ext empty and the run goes on."""
    emulator, server = bench
    with server.client() as c:
        wait_for(lambda: not c.get("/api/rig").json()["safety"]["rig_lost"], "the rig reachable")
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        emulator.set_faults({"force_plate": {"garbled": True}})
        wait_for(lambda: (c.get("/api/rig").json()["run"] or {}).get("n_samples", 0) >= 40, "40 samples")
        assert c.get("/api/rig").json()["last_sample"]["F_ext"] is None
        emulator.set_faults(CLEAR)
        done = c.post(f"/api/runs/{run['id']}/stop").json()
        assert done["status"] == "stopped"


def test_the_emulated_rig_offers_its_sim_controls_and_a_real_one_does_not(bench, start_server, tmp_path):
    emulator, server = bench
    with server.client() as c:
        assert c.put("/api/rig/sim", json={"plate_mm": 35.0}).json()["plates"]["limb"]["plate_mm"] == 35.0
        assert emulator.bench.rig.scenario()["plates"]["limb"]["plate_mm"] == 35.0
        assert c.get("/api/rig").json()["sim"]["emulator"] == emulator.control.url
        assert c.post("/api/rig/sim/push", json={"force_N": 0.1, "duration_s": 0.5}).status_code == 200
        assert c.put("/api/rig/sim", json={"plate_mm": None}).json()["plates"]["limb"] is None
    # the same description without [emulator]: a real bench, no simulator controls
    text = (emulator.rig_toml().split("[emulator]")[0])
    (tmp_path / "real.toml").write_text(text)
    real = start_server(args=["--rig", str(tmp_path / "real.toml")])
    with real.client() as c:
        r = c.put("/api/rig/sim", json={"plate_mm": 30.0})
        assert r.status_code == 409 and "real hardware" in r.json()["detail"]
        assert "sim" not in c.get("/api/rig").json()
        r = c.post("/api/runs", json={"kind": "manual", "params": {"plate_mm": 30}})
        assert r.status_code == 422 and r.json()["field"] == "params.plate_mm"
    assert httpx.get(server.url + "/api/health").status_code == 200

