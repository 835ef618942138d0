"""The safe floor by construction (issue 35, part 1): no state of the software commands more than
``FLOOR_CAP_FRACTION x V_max`` for the floor, whatever a file, a model or a reading says; a hard trip
ends with the output off and off it stays; a rig file whose nominal resistance cannot be its wire's is
refused before anything moves; a supply that does not do what it is told is a fault."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from smasense.control.step import ActuatorStep
from smasense.control.trip import HardTrip
from smasense.live.interlock import OutputState
from smasense.live.session import Session
from smasense.rig.base import RigDescription, RigError, SimClock
from smasense.rig.hardware.description import RigDescriptionError, load_spec
from smasense.rig.sim import SimulatedRig
from smasense.safety import FLOOR_CAP_FRACTION, floor_cap_V, nominal_problem
from smasense.storage import Storage
from tests.conftest import RecordingBroadcaster
from tests.waiting import wait_for

PAIR_FILE = """
name = "a pair"
R_nominal_ohm = {R}

[supplies.main]
resource = "TCPIP0::127.0.0.1::5025::SOCKET"
profile = "rigol_dp800"
V_max = 3.2

[[actuators]]
name = "fwd"
limb = "limb0"
side = 1
supply = "main"
channel = 1
thermocouple = {{ port = "/dev/ttyACM0" }}

[[actuators]]
name = "rev"
limb = "limb0"
side = -1
supply = "main"
channel = 2
thermocouple = {{ port = "/dev/ttyACM1" }}

[[limbs]]
name = "limb0"
"""


def describe(R_nominal_ohm: float = 1.8, V_max_V: float = 3.2, I_max_A: float | None = None) -> RigDescription:
    return RigDescription("hardware", "test", 0.0, V_max_V, R_nominal_ohm, False, has_camera=False, I_max_A=I_max_A)


def test_a_typo_in_the_nominal_resistance_is_refused_before_anything_moves(tmp_path: Path):
    good = tmp_path / "good.toml"
    good.write_text(PAIR_FILE.format(R=1.8))
    assert load_spec(good).R_nominal_ohm == 1.8
    for typo in ("18", "inf", "1e308", "nan", "0"):
        bad = tmp_path / "bad.toml"
        bad.write_text(PAIR_FILE.format(R=typo))
        with pytest.raises(RigDescriptionError, match="R_nominal_ohm"):
            load_spec(bad)


def test_the_session_refuses_a_rig_whose_floor_at_nominal_is_over_the_cap(tmp_path: Path):
    class Typo(SimulatedRig):
        def describe(self):
            d = super().describe()
            return RigDescription(d.kind, d.name, d.V_min_V, d.V_max_V, 18.0, d.has_force_plate, d.details)

    storage = Storage(f"sqlite:///{tmp_path / 's.db'}")
    with pytest.raises(RigError, match="cannot be this rig's wire"):
        Session(Typo(seed=1, clock=SimClock(None)), storage, RecordingBroadcaster())
    storage.close()
    assert nominal_problem(1.8, 3.2) is None


@given(R_nominal=st.floats(0.01, 1000), R_read=st.floats(1e-3, 1e6), V_max=st.floats(0.5, 60))
def test_no_resistance_a_file_or_a_reading_gives_lifts_the_floor_over_the_cap(R_nominal, R_read, V_max):
    step = ActuatorStep(describe(R_nominal, V_max), HardTrip())
    assert step.floor_V <= floor_cap_V(V_max) + 1e-12
    step.measure(0.0, 1.0, 1.0 / R_read, 25.0, None)       # trusted or not, the floor stays capped
    assert step.floor_V <= FLOOR_CAP_FRACTION * V_max + 1e-12
    assert step.command(V_max, safe=True)[0] <= floor_cap_V(V_max) + 1e-12


def test_an_untrusted_reading_below_the_nominal_lowers_the_floor():
    step = ActuatorStep(describe(R_nominal_ohm=4.0, V_max_V=12.0), HardTrip())
    before = step.floor_V
    step.measure(0.0, 0.36, 0.2, 25.0, None)                # 1.8 ohm: outside 2..8 of the nominal
    assert step.last_R is None and step.floor_V == pytest.approx(0.2 * 1.8 * 1.03) and step.floor_V < before


def test_an_over_temperature_trip_turns_the_output_off_and_off_it_stays(tmp_path: Path):
    storage = Storage(f"sqlite:///{tmp_path / 's.db'}")
    events = RecordingBroadcaster()
    session = Session(SimulatedRig(seed=3, clock=SimClock(20.0)), storage, events, trip=HardTrip(trip_C=45.0))
    session.start()
    try:
        session.outputs.command_voltage(3.0)
        wait_for(lambda: session.interlock.state is OutputState.OFF, timeout_s=60, what="the over-temperature trip")
        # the loop's thread moves the state, then tells: the event follows the state, it is waited for
        wait_for(lambda: any(kind == "tripped" for kind, _ in events.seen), what="the tripped event")
        seen = session.ticks
        wait_for(lambda: session.ticks >= seen + 40, what="40 more ticks")
        assert session.last_sample["u"] == 0.0 and session.state()["manual_V"] == {"coil": 0.0}
        assert session.interlock.state is OutputState.OFF, "a trip stays off while the wire cools"
        wait_for(lambda: session.last_sample["T"] < 40.0, timeout_s=120, what="the wire well below the trip")
        wait_for(lambda: session.ticks >= seen + 80, what="more ticks")
        assert session.last_sample["u"] == 0.0, "cooled below the trip, the output is still off"
        session.outputs.command_voltage(0.5)                                  # the operator acts
        wait_for(lambda: session.last_sample["u"] == pytest.approx(0.5), what="the operator's voltage")
        assert session.interlock.state is OutputState.LIVE
    finally:
        session.close()
        storage.close()


def command_then_read(step: ActuatorStep, commands, readings, I_A: float | None = None):
    """Tick by tick: read the supply's (V, i), then apply the command; the faults seen. The current is
    ``I_A``, or V across the nominal resistance."""
    faults = []
    for k, (u, V) in enumerate(zip(commands, readings)):
        t = 0.05 * k
        i = I_A if I_A is not None else V / step.description.R_nominal_ohm
        _, fault, _ = step.measure(t, V, i if V > 0.1 else 0.0, 25.0, None)
        faults.append(fault)
        step.applied(t, u)
    return faults


def test_a_readback_that_contradicts_the_command_for_a_second_is_a_fault():
    step = ActuatorStep(describe(R_nominal_ohm=0.4), HardTrip())
    faults = command_then_read(step, [0.0] + [0.6] * 40, [0.0] + [0.39] * 40)
    assert all(f is None for f in faults[:20]), "the first second is a lag, not a fault"
    assert any(f and "contradicts the commanded 0.600 V" in f for f in faults[21:])


def test_a_lagging_readback_and_a_supply_at_its_current_limit_are_no_contradiction():
    ramp = [0.2 + 0.02 * k for k in range(60)]
    lagging = [ramp[max(0, k - 4)] for k in range(60)]             # 0.2 s behind a steady ramp
    assert not any(command_then_read(ActuatorStep(describe(R_nominal_ohm=0.8), HardTrip()), ramp, lagging))
    limited = ActuatorStep(describe(R_nominal_ohm=0.4, I_max_A=1.0), HardTrip())   # CC mode: V below the command
    assert not any(command_then_read(limited, [0.0] + [0.6] * 40, [0.0] + [0.39] * 40, I_A=1.0))


def test_the_capped_floor_held_ten_minutes_keeps_the_simulated_wire_near_ambient():
    """The figure docs/reliability.md quotes: the cap's steady warming of the paper's coil."""
    rig = SimulatedRig(seed=0, clock=SimClock(None))
    rig.clock.sleep_until(0.5)
    T0 = rig.read().values["T"]
    cap = floor_cap_V(rig.describe().V_max_V)
    t = 0.5
    while t < 600.0:
        rig.apply(cap)
        t += 0.05
        rig.clock.sleep_until(t)
        reading = rig.read()
    assert math.isfinite(reading.values["T"]) and reading.values["T"] - T0 < 20.0


ONE = """R_nominal_ohm = 1.8
[psu]
resource = "ASRL1::INSTR"
V_max = 3.2
[thermocouple]
port = "/dev/ttyACM0"
"""
CAMERA = '[camera]\nsource = 0\ntags = [0, 1, 2]\n'


@pytest.mark.parametrize("text, says", [
    (PAIR_FILE.format(R=1.8).replace("/dev/ttyACM1", "/dev/ttyACM0"), "read one port '/dev/ttyACM0'"),
    (PAIR_FILE.format(R=1.8).replace('supply = "main"\nchannel = 2', 'supply = "aux"\nchannel = 1')
     + '[supplies.aux]\nresource = "TCPIP0::127.0.0.1::5025::SOCKET"\nprofile = "rigol_dp800"\nV_max = 3.2\n',
     "two [supplies] entries name one instrument"),
    (PAIR_FILE.format(R=1.8) + '[[limbs]]\nname = "limb1"\n', "limb 'limb1' has no actuators"),
    (PAIR_FILE.format(R=1.8).replace('name = "a pair"', 'name = "a pair"\nbend_sensor = { port = "/dev/ttyUSB0" }'),
     "[bend_sensor]"),
    (ONE + CAMERA.replace("source = 0", "zero_deg = nan"), "zero_deg"),
    (ONE + CAMERA.replace("source = 0", "theta_sign = 0"), "theta_sign 0"),
    (ONE + CAMERA.replace("[0, 1, 2]", "[101, 101, 101]"), "each tag once"),
    (ONE + CAMERA.replace("[0, 1, 2]", "[0, 1, 900]"), "0..586"),
    (ONE + CAMERA.replace("source = 0", "source = -1"), "a camera index is 0 or more"),
    (ONE + "[force_plate]\nport = \"/dev/ttyACM0\"\n", "read one port"),
    (ONE.replace("1.8", "inf"), "R_nominal_ohm"),
    ("x = " + "[" * 100_000 + "]" * 100_000 + "\n", "nested too deeply"),
])
def test_rig_files_that_cannot_be_true_are_refused_saying_why(tmp_path: Path, text: str, says: str):
    """Issue 35, part 5: files that passed and should not, and files that crashed serve."""
    path = tmp_path / "rig.toml"
    path.write_text(text)
    with pytest.raises(RigDescriptionError) as err:
        load_spec(path)
    assert says in str(err.value), str(err.value)
    good = tmp_path / "good.toml"
    good.write_text(ONE + CAMERA)
    assert load_spec(good).camera.tags == [0, 1, 2]


def test_a_rig_path_that_never_ends_is_read_no_further_than_a_rig_file_can_be():
    with pytest.raises(RigDescriptionError, match="not a regular file"):
        load_spec("/dev/zero")


def test_a_file_over_the_size_bound_is_refused(tmp_path: Path):
    path = tmp_path / "big.toml"
    path.write_text(ONE + "# " + "x" * (1 << 20) + "\n")
    with pytest.raises(RigDescriptionError, match="KiB"):
        load_spec(path)


def test_serve_refuses_the_typo_before_anything_moves(tmp_path: Path):
    """The adversary's scenario: a pair rig file with R_nominal_ohm 18 (for 1.8) is served. It was heating
    both coils at V_max from start-up; now serve exits 2 saying why, before connecting anything."""
    import subprocess
    import sys

    rig = tmp_path / "pair.toml"
    rig.write_text(PAIR_FILE.format(R=18))
    done = subprocess.run([sys.executable, "-m", "smasense.cli", "serve", "--rig", str(rig), "--port", "0",
                           "--db", f"sqlite:///{tmp_path / 'x.db'}"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "R_nominal_ohm 18 ohm cannot be this rig's wire" in done.stderr and not (tmp_path / "x.db").exists()
