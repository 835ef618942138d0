"""Hardware drivers against real stacks with simulated instruments: PyVISA + pyvisa-sim, pyserial on a
pseudo-terminal, OpenCV on checked-in AprilTag images; and exact command scripts."""

import os
import threading
import time
from pathlib import Path

import pytest

from smasense.geometry import chain_angle_deg
from smasense.rig.base import DeviceNotConnectedError
from smasense.rig.hardware.camera import AprilTagCamera, ImageSource, tag_centres
from smasense.rig.hardware.psu import ScpiPowerSupply, ValidationError
from smasense.rig.hardware.sensors import thermocouple
from smasense.rig.hardware.transports import (
    ScriptedTransport,
    SerialTransport,
    VisaTransport,
)
from tests.waiting import wait_for

DATA = Path(__file__).resolve().parents[1] / "data"


def test_psu_over_pyvisa_sim():
    t = VisaTransport("ASRL1::INSTR", backend=f"{DATA / 'psu.yaml'}@sim")
    with pytest.raises(DeviceNotConnectedError, match="Try calling connect"):
        t.query("*IDN?")
    t.open()
    assert t.query("*IDN?").startswith("SMASENSE,SIM-PSU")
    psu = ScpiPowerSupply(t, V_range=(0.0, 3.0), I_range=(0.0, 2.0))
    psu.voltage_setpoint = 1.25
    assert psu.voltage_setpoint == 1.25
    psu.current_limit = 1.5
    assert psu.current_limit == 1.5
    psu.output_enabled = True
    assert psu.output_enabled is True
    assert psu.voltage == pytest.approx(0.921) and psu.current == pytest.approx(0.512)
    with pytest.raises(ValidationError, match=r"voltage_setpoint = 3.5 outside \[0.0, 3.0\]"):
        psu.voltage_setpoint = 3.5
    assert psu.voltage_setpoint == 1.25, "a refused value is never sent"
    t.close()


def test_rigol_profile_sends_exactly_its_commands():
    script = ScriptedTransport([
        (":SOUR2:VOLT 1.500", None), (":SOUR2:CURR 2.000", None), (":OUTP CH2,ON", None),
        (":MEAS:VOLT? CH2", "1.498"), (":MEAS:CURR? CH2", "0.801"), (":OUTP? CH2", "ON"),
    ])
    psu = ScpiPowerSupply(script, profile="rigol_dp800", channel=2, V_range=(0, 3), I_range=(0, 2))
    psu.voltage_setpoint = 1.5
    psu.current_limit = 2.0
    psu.output_enabled = True
    assert (psu.voltage, psu.current, psu.output_enabled) == (1.498, 0.801, True)
    script.verify()
    with pytest.raises(AssertionError, match="unused"):
        ScriptedTransport([("VOLT?", "1")]).verify()


def test_keysight_profile_sends_exactly_its_commands():
    script = ScriptedTransport([
        ("VOLT 1.2500,(@3)", None), ("CURR 1.0000,(@3)", None), ("OUTP 1,(@3)", None),
        ("MEAS:VOLT? (@3)", "+1.24900000E+00"), ("MEAS:CURR? (@3)", "+6.9100000E-01"), ("OUTP? (@3)", "1"),
        ("VOLT? (@3)", "+1.25000000E+00"),
    ])
    psu = ScpiPowerSupply(script, profile="keysight_e36xx", channel=3, V_range=(0, 3), I_range=(0, 2))
    psu.voltage_setpoint = 1.25
    psu.current_limit = 1.0
    psu.output_enabled = True
    assert (psu.voltage, psu.current, psu.output_enabled, psu.voltage_setpoint) == (1.249, 0.691, True, 1.25)
    with pytest.raises(ValidationError):
        psu.current_limit = 2.5
    with pytest.raises(AttributeError, match="cannot be set"):
        psu.voltage = 1.0
    script.verify()


class PtyDevice:
    """A line-protocol microcontroller on a pseudo-terminal: replies to 'T?' from a list of lines."""

    def __init__(self, replies, query=b"T?"):
        self.query = query
        self.master, slave = os.openpty()
        self.path = os.ttyname(slave)
        self._slave = slave
        self.replies = replies if callable(replies) else list(replies)
        self._stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        buf = b""
        while not self._stop:
            try:
                chunk = os.read(self.master, 64)
            except OSError:
                return
            buf += chunk
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                if line.strip() == self.query and self.replies:
                    reply = self.replies(line) if callable(self.replies) else self.replies.pop(0)
                    if reply is not None:
                        try:
                            os.write(self.master, reply.encode() + b"\n")
                        except OSError:
                            return

    def close(self):
        self._stop = True
        os.close(self._slave)       # the reader sees EOF/EIO and returns
        self.thread.join(timeout=2)
        os.close(self.master)


def test_thermocouple_over_pyserial_on_a_pty():
    dev = PtyDevice(["23.25", "OPEN", "1e9", "24.00", None])
    try:
        transport = SerialTransport(dev.path, timeout_s=0.3)
        transport.open()
        tc = thermocouple(transport)
        assert tc.read() == 23.25
        assert tc.read() is None          # open junction
        assert tc.read() is None          # implausible
        assert tc.read() == 24.0
        assert tc.read() is None          # no reply within the timeout
        assert tc.errors == 3
    finally:
        dev.close()
    with pytest.raises(DeviceNotConnectedError, match="cannot open serial port"):
        SerialTransport("/dev/does-not-exist").open()


def test_apriltag_chain_angle_from_checked_in_images():
    import cv2

    flat = tag_centres(cv2.imread(str(DATA / "apriltag_chain_0deg.png"), cv2.IMREAD_GRAYSCALE))
    bent = tag_centres(cv2.imread(str(DATA / "apriltag_chain_30deg.png"), cv2.IMREAD_GRAYSCALE))
    assert sorted(flat) == sorted(bent) == [0, 1, 2, 3, 4]
    assert chain_angle_deg(flat, [0, 1, 2, 3, 4]) == pytest.approx(0.0, abs=0.5)
    assert chain_angle_deg(bent, [0, 1, 2, 3, 4]) == pytest.approx(30.0, abs=0.5)
    assert chain_angle_deg(bent, [0, 1, 2, 3, 9]) is None


def test_camera_thread_serves_fresh_angles_and_refuses_stale_ones():
    cam = AprilTagCamera(ImageSource([str(DATA / "apriltag_chain_30deg.png")], period_s=0.02), [0, 1, 2, 3, 4],
                         theta_sign=-1, zero_deg=1.0).start()
    try:
        wait_for(lambda: cam.read_latest() is not None, "the first frame", timeout_s=5)
        assert cam.read_latest() == pytest.approx(-31.0, abs=0.5)
        cam.source._period = 0.6          # the camera stalls: after max_age the angle is gone
        wait_for(lambda: cam.read_latest(max_age_s=0.2) is None, "the angle to go stale", timeout_s=5)
    finally:
        cam.close()



class FlakySource:
    """A camera that is down until told otherwise, then serves the checked-in chain."""

    repeats_are_stale = False

    def __init__(self) -> None:
        self.up = threading.Event()
        self.image = ImageSource([str(DATA / "apriltag_chain_30deg.png")], period_s=0.02)

    def open(self) -> None:
        pass

    def read(self):
        if not self.up.is_set():
            raise DeviceNotConnectedError("camera 0 unplugged")
        return self.image.read()

    def close(self) -> None:
        pass


def test_a_camera_that_is_down_logs_once_and_counts(caplog):
    source = FlakySource()
    cam = AprilTagCamera(source, [0, 1, 2, 3, 4]).start()
    try:
        with caplog.at_level("WARNING", logger="smasense.rig.hardware.camera"):
            wait_for(lambda: cam.read_errors >= 5, "five failed reads", timeout_s=10)
            source.up.set()
            wait_for(lambda: cam.read_latest() is not None, "the angle once the camera is back", timeout_s=10)
        records = [r for r in caplog.records if r.name == "smasense.rig.hardware.camera"]
        assert [r.exc_info is not None for r in records] == [True, False], "one traceback, then one 'back'"
        assert "unplugged" in records[0].getMessage() and "back after" in records[1].getMessage()
    finally:
        cam.close()

class Line:
    """A half-duplex instrument link: a query is a write, a wait, then the reply to the last command on
    the line. Two callers that interleave get each other's replies, as on a real serial or socket link."""

    def __init__(self) -> None:
        self.last = ""
        self.setpoint = 0.0

    def write(self, command: str) -> None:
        self.last = command
        time.sleep(0.0002)                       # the bytes on the wire (and a thread switch)
        if command.startswith("VOLT "):
            self.setpoint = float(command.split()[1])

    def query(self, command: str) -> str:
        self.write(command)
        time.sleep(0.0002)
        return {"VOLT?": f"{self.setpoint:.4f}", "OUTP?": "1"}.get(self.last.split()[0], "junk")

    def close(self) -> None:
        pass


class LineTransport(VisaTransport):
    def __init__(self, line: Line) -> None:
        super().__init__("FAKE::INSTR")
        self.line = line

    def _connect(self):
        return self, self.line


def hammer(read, command, n: int = 300) -> list[str]:
    """The loop reading while the watchdog commands: returns the replies that were not their own."""
    import threading

    wrong: list[str] = []
    done = threading.Event()

    def loop() -> None:
        while not done.is_set():
            reply = read()
            if reply not in ("1",):
                wrong.append(reply)

    reader = threading.Thread(target=loop)
    reader.start()
    for k in range(n):
        command(0.3 + 0.001 * k)
    done.set()
    reader.join(10)
    return wrong


def test_the_loop_and_the_watchdog_share_the_supply_without_interleaving():
    """docs/architecture.md: the watchdog's ``apply`` may run while the loop is inside a driver call;
    each exchange holds its transport's lock, so every reply answers its own query."""
    line = Line()
    bare = hammer(lambda: line.query("OUTP?"), lambda v: line.write(f"VOLT {v:g}"))
    assert bare, "without the lock the line mixes the two callers' exchanges (the check can fail)"
    t = LineTransport(Line())
    t.open()
    psu = ScpiPowerSupply(t, V_range=(0.0, 3.0), I_range=(0.0, 2.0))
    wrong = hammer(lambda: t.query("OUTP?"), lambda v: setattr(psu, "voltage_setpoint", v))
    assert wrong == []
    assert psu.voltage_setpoint == pytest.approx(0.3 + 0.001 * 299)
