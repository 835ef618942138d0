"""`smasense serve --rig bench.toml`: the hardware drivers through the server, on simulated instruments
(pyvisa-sim supply, a thermocouple microcontroller on a pseudo-terminal, camera frames from images)."""

import itertools

import pytest

from ..unit.test_hardware_drivers import DATA, PtyDevice
from .wsclient import read_stream, rows


@pytest.fixture
def bench(tmp_path):
    temps = itertools.count()
    tc = PtyDevice(lambda line: f"{25 + 0.01 * next(temps):.2f}")
    plate = PtyDevice(lambda line: "0.0150", query=b"F?")
    toml = tmp_path / "bench.toml"
    toml.write_text(f'''
name = "test bench"
R_nominal_ohm = 1.8
[psu]
resource = "ASRL1::INSTR"
backend = "{DATA / 'psu.yaml'}@sim"
V_max = 3.0
current_limit_A = 2.0
[thermocouple]
port = "{tc.path}"
[force_plate]
port = "{plate.path}"
[camera]
images = ["{DATA / 'apriltag_chain_30deg.png'}"]
tags = [0, 1, 2, 3, 4]
''')
    yield toml
    tc.close()
    plate.close()


def test_serve_a_hardware_rig_description(start_server, bench):
    srv = start_server(args=["--rig", str(bench)])
    with srv.client() as c:
        state = c.get("/api/rig").json()
        assert state["rig"]["kind"] == "hardware" and state["rig"]["name"] == "test bench"
        assert state["rig"]["V_max_V"] == 3.0 and state["rig"]["has_force_plate"] is True
        # the supply's own protection, programmed from the file's limits and read back at connect
        assert state["rig"]["protection"] == {"coil": {"ovp_V": 3.11, "ovp_on": True, "ovp_tripped": False,
                                                       "ocp_A": 2.09, "ocp_on": True, "ocp_tripped": False}}
        assert c.put("/api/rig/sim", json={"plate_mm": 20}).status_code == 409, "no simulator here"
        assert c.post("/api/rig/output", json={"voltage": 3.5}).status_code == 422
        assert c.post("/api/rig/output", json={"voltage": 1.0}).status_code == 200
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        _, messages = read_stream(srv.ws_url, 2.0)
        c.post(f"/api/runs/{run['id']}/stop")
        csv_rows = c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]
    got = rows(messages)
    assert len(got) > 20
    last = got[-1]
    assert last["V"] == pytest.approx(0.921) and last["i"] == pytest.approx(0.512)
    assert last["R"] == pytest.approx(0.921 / 0.512)
    assert 25.0 <= last["T"] < 40.0 and last["F_ext"] == 0.015
    assert last["theta"] == pytest.approx(30.0, abs=0.5) and last["F_sma"] > 0
    assert len(csv_rows) > 10 and all(r["V"] is not None for r in csv_rows)


def test_a_bad_rig_description_is_refused_at_start(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "bad.toml"
    bad.write_text('[psu]\nresource = "ASRL1::INSTR"\n')
    r = subprocess.run([sys.executable, "-m", "smasense.cli", "serve", "--rig", str(bad), "--port", "0"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "V_max" in r.stderr
