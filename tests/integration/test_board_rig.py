"""A [board] rig through the real server: ``smasense emulate --board``'s firmware (its host build on a
pseudo-terminal, driving physics) and ``smasense serve --rig FILE`` over it, as a lab would run its own board
(docs/firmware.md). The server drives volts as duty; the board keeps its own safety with the server gone."""

from __future__ import annotations

import os
import select
import shutil
import signal

import pytest

from smasense.config import Settings
from smasense.emulate.emulator import Emulator
from smasense.rig.factory import RigConfigError, build_rig
from tests.conftest import require
from tests.waiting import wait_for, wait_run

SPEED = 10.0


@pytest.fixture
def board_bench(start_server, tmp_path):
    require(shutil.which("g++") is not None, "the host's C++ compiler (g++)")
    emulator = Emulator(seed=5, speed=SPEED, board=True).start()
    rig_file = emulator.write_rig_file(tmp_path / "board.toml")
    yield emulator, rig_file
    emulator.close()


def test_the_server_drives_the_board_and_the_board_floors_every_channel_when_the_server_dies(board_bench,
                                                                                           start_server):
    emulator, rig_file = board_bench
    srv = start_server(args=["--rig", str(rig_file)], env={"SMASENSE_OVERRUN_LIMIT_S": "5"})
    with srv.client() as c:
        rig = c.get("/api/rig").json()
        assert rig["rig"]["board"]["role"] == "driver" and rig["rig"]["supply_V"] == 3.2
        assert c.post("/api/runs", json={"kind": "manual"}).status_code == 201
        assert c.post("/api/rig/output", json={"voltage": 2.0}).status_code == 200
        wait_for(lambda: abs(emulator.board.state()["duty"]["coil"] - (2.0 / 3.2) ** 2) < 0.01,
                 "the board at the duty of 2.0 V: (2.0 / 3.2)^2", 30, 0.05)
        wait_for(lambda: ((c.get("/api/rig").json()["last_sample"] or {}).get("T") or 0) > 45,
                 "the coil heated through the board", 60, 0.2)
        state = c.get("/api/rig").json()
        sample = state["last_sample"]
        assert sample["V"] == pytest.approx(2.0, abs=0.1) and 1.5 < sample["R"] < 2.1, sample
        assert state["board"]["lost"] == 0 and state["board"]["trips"] == {}
        assert state["board"]["duty"]["coil"] == pytest.approx(0.39, abs=0.01)
        # the same output in the board's own unit
        r = c.post("/api/rig/output", json={"duty": 0.25})
        assert r.status_code == 200 and r.json()["duty"]["coil"] == pytest.approx(0.25, abs=1e-6), r.text
        assert r.json()["voltage"]["coil"] == pytest.approx(3.2 * 0.5)
        wait_for(lambda: abs(emulator.board.state()["duty"]["coil"] - 0.25) < 0.01, "the board at duty 0.25", 10, 0.05)
        assert c.post("/api/rig/output", json={"duty": 1.2}).status_code == 422
        assert c.post("/api/rig/output", json={"duty": 0.3, "voltage": 1.0}).status_code == 422
        c.post("/api/rig/output", json={"duty": 0.39})

    srv.stop(signal.SIGKILL)                              # the server killed while heating
    wait_for(lambda: emulator.board.state()["silent"], "the board to notice the silent host", 10, 0.02)
    floor = 0.6e-3 / 0.04                                  # the sensing pulse's share of a period
    # the emulator measures each 40-ms slice of the board's clock, which need not start with a PWM period: the
    # slice of the change holds a piece of the last full period, the next ones the floor alone
    wait_for(lambda: abs(emulator.board.state()["duty"]["coil"] - floor) < 0.003, "the coil at its floor", 5, 0.02)



def test_another_board_or_a_silent_port_refuses_to_start_and_a_board_reset_aborts_the_run(board_bench,
                                                                                            start_server, tmp_path):
    emulator, rig_file = board_bench
    other = tmp_path / "other.toml"
    other.write_text(rig_file.read_text().replace("channels = 4", "channels = 2"))
    with pytest.raises(RigConfigError, match="board.channels: the rig file names 2, the board answers 4"):
        build_rig(Settings(rig=str(other)))
    master, slave = os.openpty()                           # a port where nothing answers
    try:
        silent = tmp_path / "silent.toml"
        silent.write_text(rig_file.read_text().replace(emulator.board.path, os.ttyname(slave)))
        with pytest.raises(RigConfigError, match="did not answer ID"):
            build_rig(Settings(rig=str(silent)))
        data = b""
        while select.select([master], [], [], 0.2)[0]:     # every write that reached the port, however split
            data += os.read(master, 4096)
        sent = [x.split(">")[0] for x in data.decode().split()]
        assert sent[0] == "<ID" and set(sent) <= {"<ID", "<DISARM"}, f"asked who it is, armed nothing: {sent}"
    finally:
        os.close(master)
        os.close(slave)

    # the board that is the one named: a run on it, then its loop hangs and the watchdog resets it
    srv = start_server(args=["--rig", str(rig_file)], env={"SMASENSE_OVERRUN_LIMIT_S": "5"})
    with srv.client() as c:
        run = c.post("/api/runs", json={"kind": "manual"}).json()
        c.post("/api/rig/output", json={"voltage": 1.5})
        wait_for(lambda: c.get(f"/api/runs/{run['id']}").json()["n_samples"] > 40, "the run to record", 30, 0.1)
        emulator.board.hang(0.3)
        ended = wait_run(c, run["id"], timeout_s=30)
        assert ended["status"] == "aborted" and "board: it restarted" in (ended["end_reason"] or ""), ended
        rows = c.get(f"/api/runs/{run['id']}/samples?format=json").json()["rows"]
        assert len(rows) >= 40 and all(r["T"] is not None for r in rows[10:]), "what was recorded is kept"
        assert emulator.board.state()["resets"] == 1
    # the emulator's fault map reaches the board's junctions, checked whole first
    with pytest.raises(ValueError, match="no actuator 'fwd'"):
        emulator.set_faults({"board": {"open": {"fwd": True}}})
    assert emulator.set_faults({"board": {"open": {"coil": True}}})["board"] == {"open": {"coil": True}}
    assert emulator.board.coils.junction_status == {0: 0x10}
