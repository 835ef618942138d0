"""Automatic markers from a run's ticks."""

from smasense.live.markers import Markers


def test_markers_mark_changes_once_with_hysteresis_on_the_plate_force():
    m = Markers()
    ticks = [
        ({"setpoint": 10.0, "F_ext": 0.0, "contact": 0}, False, None),
        ({"setpoint": 10.0, "F_ext": 0.03, "contact": 0}, False, None),     # under the on threshold
        ({"setpoint": 20.0, "F_ext": 0.06, "contact": 1}, True, None),
        ({"setpoint": 20.0, "F_ext": 0.04, "contact": 1}, True, None),      # above the off threshold: still on
        ({"setpoint": 20.0, "F_ext": 0.01, "contact": 0}, False, "thermocouple silent for over 1.0 s"),
        ({"setpoint": None, "F_ext": None, "contact": None}, False, "thermocouple silent for over 1.0 s"),
    ]
    out = []
    for k, (sample, limiting, fault) in enumerate(ticks):
        out += [(k, m["kind"], m["text"]) for m in m.observe(k * 0.05, sample, limiting=limiting, fault=fault)]
    assert out == [
        (0, "setpoint", "setpoint 10 deg"),
        (2, "setpoint", "setpoint 20 deg"),
        (2, "supervisor", "supervisor limiting"),
        (2, "contact", "estimated contact: contact"),
        (2, "contact", "force plate contact (0.060 N)"),
        (4, "supervisor", "supervisor released"),
        (4, "contact", "estimated contact: none"),
        (4, "contact", "force plate released"),
        (4, "fault", "thermocouple silent for over 1.0 s"),
    ]


def test_a_rig_wide_marker_carries_no_limb_label():
    """Issue 31: on the two-limb rig a fault of limb1's coil was marked "limb0: limb1_rev: ..."."""
    from smasense.layout import two_limbs
    from smasense.live.markers import Markers

    layout = two_limbs()
    markers = Markers.for_layout(layout)
    sample = dict.fromkeys(layout.columns())
    sample[layout.column("setpoint", "limb1")] = 10.0
    out = markers.observe(0.0, sample, limiting=True, fault="limb1_rev: thermocouple silent for over 1.0 s")
    texts = {m["kind"]: m["text"] for m in out}
    assert texts["fault"] == "limb1_rev: thermocouple silent for over 1.0 s"
    assert texts["supervisor"] == "supervisor limiting"
    assert texts["setpoint"] == "limb1: setpoint 10 deg", "a limb's own marker keeps its label"
