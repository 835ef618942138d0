"""The paper's limb with both coils on emulated hardware (``smasense emulate --rig sim:pair``): a rig file
with a supply channel and a thermocouple per actuator and a camera (one chain over two limbs on the group's
rig), read by the unchanged drivers
through a real server; each coil commanded on its own channel; a transport fault on one coil's
thermocouple floors both."""

from __future__ import annotations

import re
import tomllib

import pytest

from smasense.emulate.emulator import Emulator
from smasense.rig.hardware.description import RigDescriptionError, load_spec
from smasense.rig.hardware.emulated import EmulatorControls
from tests.waiting import wait_for

SPEED = 10.0


@pytest.fixture
def emulated_pair(start_server, tmp_path):
    emulator = Emulator("sim:pair", seed=5, speed=SPEED).start()
    rig_file = emulator.write_rig_file(tmp_path / "pair.toml")
    server = start_server(args=["--rig", str(rig_file)], env={"SMASENSE_OVERRUN_LIMIT_S": str(1.0 * SPEED)})
    yield emulator, server, rig_file
    server.stop()
    emulator.close()


def test_both_coils_on_their_own_channels_and_a_fault_on_one_floors_both(emulated_pair):
    emulator, srv, rig_file = emulated_pair
    spec = load_spec(rig_file)
    assert [(a.name, a.supply, a.channel) for a in spec.actuators] == [("fwd", "main", 1), ("rev", "main", 2)]
    with srv.client() as c:
        state = c.get("/api/rig").json()
        assert state["rig"]["kind"] == "hardware" and [a["name"] for a in state["layout"]["actuators"]] == [
            "fwd",
            "rev",
        ]
        assert {"T.fwd", "i.rev", "theta", "F_ext"} <= set(state["columns"])
        c.post("/api/rig/output", json={"voltage": {"fwd": 2.2}})
        # the tick that shows it: the limb bent toward fwd with fwd's current on (in a full-suite run a sample
        # once read 0 A on fwd while bent; the cause is not found yet)
        try:
            s = wait_for(lambda: (x := c.get("/api/rig").json()["last_sample"] or {}).get("theta") is not None
                         and x["theta"] > 10 and (x["i.fwd"] or 0) > 1.0 and x,
                         "the camera to see the limb bend toward fwd with fwd's current on", 30)
        except AssertionError as exc:        # what the server and the emulator said, for the failure's report (CI
            now = c.get("/api/rig").json()   # once timed out here, 2026-12-25, with nothing to say why)
            last = now["last_sample"] or {}
            raise AssertionError(f"{exc}: last sample theta {last.get('theta')}, i.fwd {last.get('i.fwd')}, "
                                 f"u.fwd {last.get('u.fwd')}, T.fwd {last.get('T.fwd')}; fault {now['fault']!r}, "
                                 f"ticks {now['ticks']}, overruns {now['overruns']}, manual {now['manual_V']}; "
                                 f"the emulator's fwd channel at {emulator.bench.channels[1].voltage_set_V} V, "
                                 f"on {emulator.bench.channels[1].output_on}") from exc
        assert s["i.rev"] < 0.3                                       # each coil's current on its own channel
        assert s["T.fwd"] > 60 and s["T.rev"] < 35
        assert emulator.bench.channels[1].voltage_set_V == pytest.approx(2.2), \
            f"fwd's channel is not at the command: the server says {c.get('/api/rig').json()['fault']!r}"
        assert emulator.bench.channels[2].voltage_set_V < 0.5

        # the scenario names the limb; the emulator's own plate moves
        r = c.put("/api/rig/sim", json={"plate_mm": 30.0, "limb": "limb", "side": -1})
        assert r.status_code == 200 and r.json()["plates"]["limb"] == {"plate_mm": 30.0, "side": -1}

        # a transport fault on rev's thermocouple: the loop sees it go silent and floors every coil
        EmulatorControls(spec.emulator.url)._call("PUT", "/faults", {"thermocouple": {"rev": {"silent": True}}})
        state = wait_for(lambda: (x := c.get("/api/rig").json())["fault"] and x, "the fault", 30)
        assert state["fault"].startswith("rev: ")
        floors = {a["name"]: a["floor_V"] for a in state["actuators"]}
        s = state["last_sample"]
        assert s["u.fwd"] == pytest.approx(floors["fwd"], rel=0.05) and s["u.rev"] == pytest.approx(
            floors["rev"], rel=0.05
        )


def test_each_limbs_bend_sensor_takes_faults_as_the_one_coil_emulators_does(emulated_pair):
    """The emulator of several coils had no bend-sensor faults (issue 31): a silenced bend sensor is a gap in
    the limb's bend column, as on the one-coil emulator."""
    emulator, srv, rig_file = emulated_pair
    control = EmulatorControls(load_spec(rig_file).emulator.url)
    with srv.client() as c:
        wait_for(lambda: (c.get("/api/rig").json()["last_sample"] or {}).get("bend") is not None, "a bend reading", 30)
        faults = control._call("PUT", "/faults", {"bend_sensor": {"limb": {"silent": True}}})
        assert faults["bend_sensor"]["limb"]["silent"] is True and faults["thermocouple"]["fwd"]["silent"] is False
        wait_for(lambda: (x := c.get("/api/rig").json()["last_sample"] or {}).get("bend") is None
                 and x.get("T.fwd") is not None, "the bend column to go empty while the rest reads on", 30)
        with pytest.raises(ValueError, match="bend_sensor"):
            control._call("PUT", "/faults", {"bend_sensor": {"limb9": {"silent": True}}})


def test_two_limbs_one_camera_gives_both_angles_from_one_chain(tmp_path):
    """The group's rig (issue 46, part 5): the emulator's one camera renders the chain 101-109 over both limbs
    (the base 105 shared); its rig file gives one [camera] with the chain, and the hardware rig built from it
    reads each limb's angle from the same frames. Heating limb0's coil bends limb0 and not limb1; the chain's
    last tag hidden loses limb1's angle and keeps limb0's."""
    from smasense.geometry import GROUP_CHAIN
    from smasense.rig.hardware.description import build_rig

    # at 3x the limb moves slowly enough that a frame a busy machine hands over late still shows the angle
    # within 3 deg (at 10x one frame's lag was seen to cost more)
    emulator = Emulator("sim:two-limbs", seed=1, speed=3.0).start()
    rig = None
    try:
        out = emulator.write_rig_file(tmp_path / "two.toml")
        doc = tomllib.loads(out.read_text())
        assert [a["name"] for a in doc["actuators"]] == ["limb0_fwd", "limb0_rev", "limb1_fwd", "limb1_rev"]
        assert [a["channel"] for a in doc["actuators"]] == [1, 2, 3, 4]
        assert {k: doc["camera"][k] for k in ("tags", "base", "limbs")} == {
            "tags": list(GROUP_CHAIN.tags), "base": 105, "limbs": ["limb0", "limb1"]}
        assert all("camera" not in limb for limb in doc["limbs"])
        spec = load_spec(out)
        parts = spec.parts()
        chain = parts.spanning["camera"].chain(parts.spanned("camera"))
        assert {limb: list(tags) for limb, tags in chain.segments().items()} == {
            "limb0": [101, 102, 103, 104, 105], "limb1": [105, 106, 107, 108, 109]}
        assert spec.layout().columns()[:3] == ("t", "u_nom.limb0_fwd", "u_nom.limb0_rev")
        rig = build_rig(spec, base_dir=tmp_path).connect()
        cams = {id(rig.cameras[limb].device) for limb in ("limb0", "limb1")}
        assert len(cams) == 1, "one camera behind both limbs"
        truth = {limb: emulator.bench.theta_deg(limb) for limb in ("limb0", "limb1")}

        def thetas():
            s = rig.read().values
            return s["theta.limb0"], s["theta.limb1"]

        wait_for(lambda: None not in thetas(), "both limbs' angles from the one camera", 20)
        rig.apply({"limb0_fwd": 3.0})
        bent = wait_for(lambda: (a := thetas())[0] is not None and a[0] > 15 and a, "limb0 to bend", 60)
        assert abs(bent[1]) < 3.0, f"limb1 bent with limb0's coil: {bent}"
        wait_for(lambda: (a := thetas())[0] is not None and abs(a[0] - truth["limb0"]()) < 3.0
                 and a[1] is not None and abs(a[1] - truth["limb1"]()) < 3.0,
                 "each limb's angle to agree with its own truth (within 3 deg)", 30)
        rig.apply({"limb0_fwd": 0.0})
        emulator.set_faults({"camera": {"lose_tag": True}})        # 109, the chain's last: limb1's tip
        wait_for(lambda: (a := thetas())[1] is None and a[0] is not None, "limb1 lost, limb0 still seen", 20)
        with pytest.raises(ValueError, match="chain"):
            emulator.set_faults({"camera": {"limb1": {"freeze": True}}})
    finally:
        if rig is not None:
            rig.close()
        emulator.close()


@pytest.mark.parametrize("bad, says", [
    ("[supplies.main]\nresource='x'\nV_max=3\n[[actuators]]\nname='a'\nlimb='l'\nsupply='other'\n"
     "thermocouple={port='p'}\n[[limbs]]\nname='l'\n", "no [supplies.other]"),
    ("[supplies.main]\nresource='x'\nV_max=3\nprofile='generic'\n[[actuators]]\nname='a'\nlimb='l'\nsupply='main'\n"
     "channel=1\nthermocouple={port='p'}\n[[actuators]]\nname='b'\nlimb='l'\nsupply='main'\nchannel=2\n"
     "thermocouple={port='q'}\n[[limbs]]\nname='l'\n", "name the channel"),
    ("[supplies.main]\nresource='x'\nV_max=3\n[[actuators]]\nname='a'\nlimb='arm'\nsupply='main'\n"
     "thermocouple={port='p'}\n[[limbs]]\nname='l'\n", "no limb 'arm'"),
    ("[psu]\nresource='x'\nV_max=3\n[thermocouple]\nport='p'\n[[limbs]]\nname='l'\n", "names its instruments"),
])
def test_a_rig_file_with_several_actuators_that_cannot_be_is_refused_saying_why(tmp_path, bad, says):
    path = tmp_path / "bad.toml"
    path.write_text(bad)
    with pytest.raises(RigDescriptionError, match=re.escape(says)):
        load_spec(path)


def test_the_emulated_supply_answers_each_channel_in_both_dialects():
    from smasense.emulate.limb import EmulatedBench
    from smasense.emulate.scpi import ScpiInstrument

    limbs = EmulatedBench("sim:pair", seed=1, speed=50.0)
    inst = ScpiInstrument(limbs.channels)
    for line in (":SOUR2:VOLT 1.25", ":OUTP CH2,ON", "VOLT 0.75,(@1)", "OUTP 1,(@1)"):
        assert inst.handle(line) is None, line
    assert inst.handle(":SOUR2:VOLT?") == "1.2500" and inst.handle("VOLT? (@1)") == "0.7500"
    assert inst.handle(":OUTP? CH2") == "1" and limbs.channels[2].output_on and limbs.rig.V[1] == 1.25
    assert limbs.rig.V[0] == 0.75 and inst.handle(":OUTP CH2,OFF") is None and limbs.rig.V[1] == 0.0
    assert inst.handle(":SOUR3:VOLT 1.0") is None and inst.handle("SYST:ERR?").startswith("-114")


def test_one_fault_map_for_every_layout_checked_whole_before_anything_changes():
    """The one-coil emulator and the pair's take the same fault map: instruments by name, the name left
    out only where one of that kind fits; a bad part of a body changes nothing."""
    one, two = Emulator("sim", seed=1).start(), Emulator("sim:pair", seed=1).start()
    try:
        faults = one.set_faults({"thermocouple": {"silent": True}})
        assert faults["thermocouple"] == {"coil": {"garbled": False, "partial": False, "silent": True, "open": False}}
        assert one.set_faults({"thermocouple": {"coil": {"silent": False}}})["thermocouple"]["coil"]["silent"] is False
        with pytest.raises(ValueError, match="name one of"):
            two.set_faults({"thermocouple": {"silent": True}})           # two thermocouples: which?
        before = two.state()["faults"]
        for bad in ({"thermocouple": {"fwd": {"silent": True}}, "camera": {"limb": {"smoke": True}}},
                    {"thermocouple": {"fwd": {"silent": True}}, "psu": {"smoke": True}},
                    {"thermocouple": {"fwd": {"silent": True}}, "sim": {"smoke": True}},
                    {"thermocouple": {"fwd": {"silent": True}}, "force_plate": {"limb9": {"silent": True}}}):
            with pytest.raises(ValueError):
                two.set_faults(bad)
            assert two.state()["faults"] == before, f"{bad} changed something"
    finally:
        one.close()
        two.close()


def test_the_board_rig_of_two_limbs_reads_both_angles_from_its_one_camera_and_the_second_limbs_plate(tmp_path):
    """`smasense emulate --board --rig sim:two-limbs`: its rig file's one [camera] over both limbs and limb1's
    plate on its own port (limb0's is the board's load cell) are read beside the board (the board rig once
    left any other limb's plate unread)."""
    from smasense.rig.hardware.description import build_rig

    emulator = Emulator("sim:two-limbs", seed=2, speed=SPEED, board=True).start()
    rig = None
    try:
        spec = load_spec(emulator.write_rig_file(tmp_path / "board.toml"))
        assert spec.driver().key == "board" and spec.parts().spanned("camera") == ["limb0", "limb1"]
        rig = build_rig(spec, base_dir=tmp_path).connect()
        cols = ("theta.limb0", "theta.limb1", "F_ext.limb0", "F_ext.limb1")
        values = wait_for(lambda: None not in ((v := rig.read().values).get(c) for c in cols) and v,
                          "both angles and both plates", 20)
        assert all(abs(values[c]) < 3.0 for c in cols[:2]) and all(abs(values[c]) < 0.05 for c in cols[2:])
        emulator.push(force_N=0.3, duration_s=2.0 * SPEED, limb="limb1")
        wait_for(lambda: (rig.read().values.get("F_ext.limb1") or 0.0) > 0.1, "limb1's push on its own plate", 20)
    finally:
        if rig is not None:
            rig.close()
        emulator.close()
