"""One camera's tag chain over two limbs (issue 46, part 5): the chain's halves, what it refuses, both angles
read from one rendered frame, and the rig file's one [camera] over the limbs it names."""

from __future__ import annotations

import pytest

from smasense.emulate.camera import render_tag_chain
from smasense.geometry import GROUP_CHAIN, ChainError, TagChain
from smasense.rig.hardware.camera import AprilTagCamera, devices
from smasense.rig.hardware.description import RigDescriptionError, build_sensors, load_spec


def test_the_group_chain_splits_at_its_shared_base():
    assert GROUP_CHAIN.segments() == {"limb0": (101, 102, 103, 104, 105), "limb1": (105, 106, 107, 108, 109)}
    assert TagChain((1, 2, 3, 4)).segments() == {"": (1, 2, 3, 4)}


@pytest.mark.parametrize("kw, says", [
    ({"tags": (1, 2, 2, 3)}, "each tag once"),
    ({"tags": tuple(range(9)), "limbs": ("a", "b")}, "names the base"),
    ({"tags": tuple(range(9)), "limbs": ("a", "b"), "base": 42}, "not one of"),
    ({"tags": tuple(range(9)), "limbs": ("a", "b"), "base": 1}, "fewer than three"),
    ({"tags": tuple(range(9)), "limbs": ("a", "a"), "base": 4}, "two on either side"),
    ({"tags": tuple(range(9)), "limbs": ("a", "b", "c"), "base": 4}, "two on either side"),
    ({"tags": (1, 2, 3, 4), "base": 2}, "at one end"),
])
def test_a_chain_that_cannot_be_read_is_refused_by_name(kw, says):
    with pytest.raises(ChainError, match=says):
        TagChain(**kw)


def test_one_frame_gives_each_limb_its_own_angle_and_a_hidden_tip_loses_only_its_limb():
    camera = AprilTagCamera(None, GROUP_CHAIN)        # no source: its angles from frames handed to it
    for limb0, limb1 in ((0.0, 0.0), (25.0, -10.0), (-35.0, 30.0), (40.0, 40.0)):
        seen = camera.angles(render_tag_chain(GROUP_CHAIN, {"limb0": limb0, "limb1": limb1}))
        assert seen["limb0"] == pytest.approx(limb0, abs=0.5) and seen["limb1"] == pytest.approx(limb1, abs=0.5)
    seen = camera.angles(render_tag_chain(GROUP_CHAIN, {"limb0": 20.0, "limb1": 5.0}, hide={109}))
    assert seen["limb1"] is None and seen["limb0"] == pytest.approx(20.0, abs=0.5)
    views = [camera.for_limb("limb0"), camera.for_limb("limb1")]
    assert devices(views) == [camera] and views[1].tags == [105, 106, 107, 108, 109]
    with pytest.raises(ValueError, match="not on this camera"):
        camera.for_limb("limb2")


RIG = """
R_nominal_ohm = 1.8
[supplies.main]
resource = "TCPIP0::127.0.0.1::INSTR"
profile = "rigol_dp800"
V_max = 3.0
[[actuators]]
name = "limb0_fwd"
limb = "limb0"
supply = "main"
channel = 1
thermocouple = { port = "/dev/ttyX0" }
[[actuators]]
name = "limb1_fwd"
limb = "limb1"
supply = "main"
channel = 2
thermocouple = { port = "/dev/ttyX1" }
[camera]
source = 0
tags = [101, 102, 103, 104, 105, 106, 107, 108, 109]
base = 105
[[limbs]]
name = "limb0"
[[limbs]]
name = "limb1"
"""


def test_the_rig_file_gives_one_camera_over_both_limbs(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(RIG)
    parts = load_spec(path).parts()
    assert parts.spanned("camera") == ["limb0", "limb1"]
    sensors = build_sensors(parts, tmp_path)          # built, not opened: one camera, each limb its view
    views = sensors.of("cameras")
    assert set(views) == {"limb0", "limb1"} and views["limb0"].device is views["limb1"].device
    assert views["limb1"].tags == [105, 106, 107, 108, 109]
    assert {limb: view.device.max_age_s for limb, view in views.items()} == {"limb0": 0.2, "limb1": 0.2}


@pytest.mark.parametrize("change, says", [
    (("base = 105\n", ""), "camera: a chain over two limbs names the base"),
    (("base = 105\n", "base = 7\n"), "camera: base 7: not one of"),
    (("base = 105\n", "base = 105\nlimbs = [\"limb0\", \"arm\"]\n"), "camera.limbs: 'arm' is not one of"),
    (('name = "limb1"\n', 'name = "limb1"\ncamera = { source = 1, tags = [1, 2, 3] }\n'),
     "limb limb1: on the \\[camera\\] chain and with a camera of its own"),
])
def test_a_rig_files_chain_that_cannot_be_true_is_refused_by_field(tmp_path, change, says):
    path = tmp_path / "rig.toml"
    path.write_text(RIG.replace(*change))
    with pytest.raises(RigDescriptionError, match=says):
        load_spec(path)


def test_a_limbs_own_camera_has_its_base_at_an_end(tmp_path):
    path = tmp_path / "rig.toml"
    own = RIG.replace("[camera]\nsource = 0\ntags = [101, 102, 103, 104, 105, 106, 107, 108, 109]\nbase = 105\n", "")
    path.write_text(own.replace('name = "limb0"\n', 'name = "limb0"\ncamera = { source = 2, tags = [1, 2, 3, 4], '
                                'base = 2 }\n'))
    with pytest.raises(RigDescriptionError, match="limb limb0: camera: base 2: a chain of one limb has its base"):
        load_spec(path)
