"""The real hardware drivers against the emulator's physics-backed instruments: PyVISA + pyvisa-py on
a TCP socket, pyserial on pseudo-terminals, cv2.VideoCapture on an MJPEG stream."""

from __future__ import annotations

import math

import pytest

from smasense.emulate.camera import MjpegCamera
from smasense.emulate.emulator import Emulator
from smasense.geometry import GROUP_CHAIN
from smasense.rig.base import DeviceNotConnectedError
from smasense.rig.hardware.camera import AprilTagCamera, OpenCVSource
from smasense.rig.hardware.psu import PROFILES, ScpiPowerSupply, ValidationError
from smasense.rig.hardware.sensors import force_plate, thermocouple
from smasense.rig.hardware.transports import SerialTransport, VisaTransport
from tests.waiting import wait_for


@pytest.fixture
def emulator():
    em = Emulator(seed=7, speed=5.0).start()
    yield em
    em.close()


@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_the_supply_follows_the_wire_in_every_dialect(emulator, profile):
    t = VisaTransport(emulator.psu.resource, backend="@py", timeout_ms=1000)
    t.open()
    try:
        assert t.query("*IDN?").startswith("SMASENSE,EMU-PSU")
        psu = ScpiPowerSupply(t, profile=profile, V_range=(0.0, 3.0), I_range=(0.0, 2.0))
        psu.current_limit = 1.5
        psu.voltage_setpoint = 1.2
        psu.output_enabled = True
        assert psu.voltage_setpoint == pytest.approx(1.2) and psu.current_limit == pytest.approx(1.5)
        assert psu.output_enabled is True
        # the readback comes at 10 Hz of simulated time; then i = V / R(T, phase)
        V, i = wait_for(lambda: (psu.voltage, psu.current) if psu.current > 0.3 else None, "the current readback")
        R = V / i
        assert 1.4 < R < 2.0, R                        # the simulated wire, leads included
        psu.voltage_setpoint = 2.4
        wait_for(lambda: psu.voltage > 2.3, "the new voltage")
        assert psu.current > i * 1.5, "the current follows the voltage"
        psu.output_enabled = False
        wait_for(lambda: psu.current == 0.0, "the output off")
    finally:
        t.close()


def test_the_socket_transport_sends_without_nagle_delay(emulator):
    """Short SCPI commands must not wait for the instrument's delayed ACK (it cost ~20 ms a query at 100 Hz)."""
    import socket

    t = VisaTransport(emulator.psu.resource)
    t.open()
    try:
        rm, res = t._handle
        sock = res.visalib.sessions[res.session].interface
        assert sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY) != 0
    finally:
        t.close()


def test_bad_scpi_gets_scpi_errors(emulator):
    t = VisaTransport(emulator.psu.resource, timeout_ms=1000)
    t.open()
    try:
        t.write("VOLT:BOGUS 3")
        assert t.query("SYST:ERR?") == '-113,"Undefined header"'
        t.write("VOLT 99")
        assert t.query("SYST:ERR?") == '-222,"Data out of range"'
        assert t.query("SYST:ERR?") == '0,"No error"'
        assert float(t.query("VOLT?")) == 0.0, "the refused value was not applied"
    finally:
        t.close()


def test_thermocouple_and_force_plate_on_ptys(emulator):
    tc_t = SerialTransport(emulator.instruments["thermocouple"]["coil"].path, timeout_s=0.3)
    plate_t = SerialTransport(emulator.instruments["force_plate"]["limb"].path, timeout_s=0.3)
    tc_t.open()
    plate_t.open()
    try:
        tc, plate = thermocouple(tc_t), force_plate(plate_t)
        T = wait_for(tc.read, "a thermocouple reading")
        assert 18.0 < T < 32.0 and (T * 4) == round(T * 4), "ambient, 0.25 degC quantisation"
        assert abs(plate.read()) < 0.05, "no plate, no force (noise only)"
        emulator.set_faults({"thermocouple": {"open": True}})
        assert tc.read() is None
        emulator.set_faults({"thermocouple": {"open": False, "garbled": True}})
        assert tc.read() is None and tc.errors >= 1
        emulator.set_faults({"thermocouple": {"garbled": False, "partial": True}})
        with pytest.raises(DeviceNotConnectedError, match="no reply"):
            tc_t.query("T?")
        emulator.set_faults({"thermocouple": {"partial": False, "silent": True}})
        assert tc.read() is None
        emulator.set_faults({"thermocouple": {"silent": False}})
        assert wait_for(tc.read, "the thermocouple back") == pytest.approx(T, abs=2.0)
    finally:
        tc_t.close()
        plate_t.close()


def test_the_camera_angle_from_rendered_frames_is_within_half_a_degree(tmp_path):
    """cv2.VideoCapture on the MJPEG stream, tag detection, the chain angle: against the angle rendered."""
    theta = {"deg": 0.0}
    cam = MjpegCamera(lambda: theta["deg"], list(GROUP_CHAIN.segments()["limb0"]), fps=30.0, seed=1).start()
    driver = AprilTagCamera(OpenCVSource(cam.url), list(GROUP_CHAIN.segments()["limb0"])).start()
    try:
        errors = []
        for target in range(0, 46, 5):
            theta["deg"] = float(target)

            def settled(target=target):    # a fresh reading near the target: the pipeline has caught up
                a = driver.read_latest(0.5)
                return a is not None and abs(a - target) < 2.0

            wait_for(settled, f"the camera at {target} deg", timeout_s=10)
            seen = driver.frames               # then let the frames rendered before the change drain out
            wait_for(lambda seen=seen: driver.frames >= seen + 6, "six more frames", timeout_s=10)
            errors.append(driver.read_latest(0.5) - target)
        assert max(abs(e) for e in errors) <= 0.5, errors
        # a frozen camera: frames keep coming, identical, so the angle ages out
        cam.set_faults(freeze=True)
        wait_for(lambda: driver.read_latest(0.3) is None, "a frozen camera to go stale", timeout_s=5)
        assert driver.repeats > 0
        cam.set_faults(freeze=False, lose_tag=True)
        wait_for(lambda: driver.read_latest(0.3) is None, "a lost tag to leave no angle", timeout_s=5)
    finally:
        driver.close()
        cam.close()


def test_the_emulated_limb_bends_when_heated(emulator):
    """The camera renders the simulated limb: heat it through the supply and the angle follows."""
    t = VisaTransport(emulator.psu.resource, timeout_ms=1000)
    t.open()
    camera = emulator.instruments["camera"]["limb"].where()
    driver = AprilTagCamera(OpenCVSource(camera), list(GROUP_CHAIN.segments()["limb0"])).start()
    try:
        psu = ScpiPowerSupply(t, V_range=(0.0, 3.2))
        wait_for(lambda: driver.read_latest(0.5) is not None, "a first angle")
        assert abs(driver.read_latest(0.5)) < 1.0
        psu.voltage_setpoint = 2.5
        psu.output_enabled = True
        wait_for(lambda: (a := driver.read_latest(0.5)) is not None and a > 20, "the limb to bend", 30)
        # a frame shows the angle when it was rendered: the camera agrees with the truth once the frames
        # catch up with the bending limb (on a busy machine they lag it by more than a frame)
        wait_for(lambda: (a := driver.read_latest(0.5)) is not None
                 and abs(a - math.degrees(emulator.bench.rig.limb().theta)) < 3.0,
                 "the camera to see the simulated angle (within 3 deg)", 30)
        with pytest.raises(ValidationError):
            psu.voltage_setpoint = 3.5
    finally:
        driver.close()
        t.close()


def test_the_emulate_command_and_serve_on_its_rig_file(start_server, tmp_path):
    """As a user runs it: `smasense emulate` in one process, `smasense serve --rig FILE` in another."""
    import signal
    import subprocess
    import sys

    rig_file = tmp_path / "emulated.toml"
    emu = subprocess.Popen([sys.executable, "-m", "smasense.cli", "emulate", "--rig-file", str(rig_file), "--seed", "4",
                            "--speed", "2", "--fault", "force_plate.silent"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = emu.stdout.readline()                   # printed once every instrument is up
        assert "instruments up" in line and rig_file.exists(), line
        srv = start_server(args=["--rig", str(rig_file)])
        with srv.client() as c:
            state = wait_for(lambda: (s := c.get("/api/rig").json())["last_sample"] and
                             s["last_sample"]["T"] is not None and s, "a first hardware sample")
            assert state["rig"]["kind"] == "hardware" and "emulated SMA limb" in state["rig"]["name"]
            assert state["sim"]["instrument_faults"]["force_plate"]["limb"]["silent"] is True, "--fault took effect"
            assert state["last_sample"]["F_ext"] is None and 18 < state["last_sample"]["T"] < 32
            # the wire's truth is the simulator's, not an instrument's: empty on hardware, emulated or not
            assert "T_wire" in state["last_sample"] and state["last_sample"]["T_wire"] is None
            assert set(state["io"]) >= {"psu", "thermocouple", "camera", "force_plate"}
            # the bend sensor's bridge streams its lines on its own pty: the bend column is live beside theta
            state = wait_for(lambda: (s := c.get("/api/rig").json())["last_sample"]["bend"] is not None and s,
                             "the bend sensor's first line", 10)
            assert state["rig"]["has_bend"] is True
            assert abs(state["last_sample"]["bend"]) < 5.0, "a cold limb: near zero"
    finally:
        emu.send_signal(signal.SIGTERM)
        assert emu.wait(timeout=10) == 0


def test_the_bend_sensor_driver_reads_the_emulated_bridge_and_survives_its_faults():
    """The serial driver (one line per reading, unasked) against the emulator's bridge: it follows the
    limb as it bends, drops garbled and cut lines (counted), goes quiet when the bridge does (no stale
    angle) and comes back when it speaks again."""
    from smasense.emulate.emulator import Emulator
    from smasense.rig.hardware.bend import BendStream, serial_source

    emulator = Emulator(seed=5, speed=10.0).start()
    stream = BendStream(lambda: serial_source(emulator.instruments["bend_sensor"]["limb"].path), max_age_s=0.2).start()
    try:
        assert abs(wait_for(lambda: stream.read_latest(), "a first line", 10)) < 5.0
        emulator.bench.channels[1].set_output(voltage_V=2.3, on=True)
        bent = wait_for(lambda: (a := stream.read_latest()) is not None and a > 15 and a, "the limb to bend", 30)
        import math
        assert abs(bent - math.degrees(emulator.bench.rig.limb().theta)) < 4.0
        errors = stream.errors
        emulator.set_faults({"bend_sensor": {"garbled": True}})
        wait_for(lambda: stream.errors > errors + 5, "garbled lines counted and dropped", 10)
        emulator.set_faults({"bend_sensor": {"garbled": False, "silent": True}})
        wait_for(lambda: stream.read_latest() is None, "no reading once the bridge is silent", 10)
        emulator.set_faults({"bend_sensor": {"silent": False}})
        wait_for(lambda: stream.read_latest() is not None, "the bridge back", 10)
    finally:
        stream.close()
        emulator.close()
