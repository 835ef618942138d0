"""The registry of rig kinds (issue 46, part 8): every kind brings its schema, constructor and stand-in from
its own module; the rig file's schema and the loop that builds its sensors are the registry's, so a kind
declared from outside is read and built with no change elsewhere; docs/hardware.md lists every kind."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
from pathlib import Path

from smasense.rig.hardware.kinds import kinds

DOCS = Path(__file__).resolve().parents[2] / "docs" / "hardware.md"


def test_each_kind_resolves_its_constructor_its_stand_in_and_a_drivers_checks():
    declared = {k.key: k for k in kinds()}
    assert {"psu", "supplies", "board", "thermocouple", "force_plate", "camera", "bend_sensor"} <= set(declared)
    for k in declared.values():
        assert callable(k.constructor()), k.key
        if k.level == "driver":                # a driver's stand-in is a class, a sensor's a factory of them
            assert isinstance(k.stand_in(), type), k.key
        else:
            assert callable(k.stand_in()) and not isinstance(k.stand_in(), type), k.key
        if k.level == "driver":
            from smasense.rig.hardware.kinds import resolve

            assert callable(resolve(k.check)) and callable(resolve(k.voltages)), k.key
        else:
            assert k.slot in {"cameras", "plates", "bends", "thermocouples"}, k.key


def test_docs_list_every_declared_kind():
    rows = dict(re.findall(r"^\| `(\w+)` \| (driver|actuator|limb) \|", DOCS.read_text(), re.M))
    assert rows == {k.key: k.level for k in kinds()}


def test_a_kind_declared_from_outside_is_read_on_limbs_and_built_by_the_same_loop(tmp_path):
    """A kind no module of smasense declares (a strain gauge, a line sensor) registered before the rig file is
    read: its entry is accepted on [[limbs]], refused with a wrong field, and built into the rig's plates."""
    rig = tmp_path / "rig.toml"
    rig.write_text(textwrap.dedent("""
        [supplies.main]
        resource = "TCPIP0::127.0.0.1::INSTR"
        profile = "rigol_dp800"
        V_max = 3.0
        [[actuators]]
        name = "a"
        limb = "l"
        supply = "main"
        channel = 1
        thermocouple = { port = "/dev/ttyX0" }
        [[limbs]]
        name = "l"
        gauge = { port = "/dev/ttyX1" }
    """))
    script = textwrap.dedent("""
        import sys
        from pathlib import Path
        from smasense.rig.hardware.kinds import Kind, register
        from smasense.rig.hardware.sensors import SerialSpec

        def build(entry, base_dir, label=""):
            return ("gauge on", entry.port)

        register(Kind("gauge", "limb", SerialSpec, "__main__:build", "smasense.emulate.serial_dev:PtyDevice",
                      "a strain gauge", slot="plates"))
        from smasense.rig.hardware.description import RigDescriptionError, build_sensors, load_spec

        rig = Path(sys.argv[1])
        print(build_sensors(load_spec(rig).parts(), Path(".")).of("plates"))
        rig.write_text(rig.read_text().replace("gauge = { port", "gauge = { prot"))
        try:
            load_spec(rig)
        except RigDescriptionError as exc:
            print(exc)
    """)
    out = subprocess.run([sys.executable, "-c", script, str(rig)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    built, refused = out.stdout.strip().splitlines()
    assert built == "{'l': ('gauge on', '/dev/ttyX1')}"
    assert "limbs.0.gauge.port: Field required" in refused, refused   # the field named, the typo refused


def test_a_kind_declared_from_outside_is_served_by_the_emulator_with_its_rig_file_line_and_faults(tmp_path):
    """The emulator builds its stand-ins, rig-file lines and fault groups by one loop over the sensor kinds: a
    kind registered from outside, with a stand-in factory fed from a simulator column, is served, written on
    its entries, read back by the rig file's schema and faulted by its key, with no change to the emulator."""
    script = textwrap.dedent("""
        import sys
        from pathlib import Path
        from smasense.emulate.serial_dev import PtyDevice
        from smasense.rig.hardware.kinds import Kind, register
        from smasense.rig.hardware.sensors import SerialSpec

        def gauges(bench, names, covered=()):
            return {n: PtyDevice(f"gauge {n}", b"G?", bench.column("F_ext", n), "{:.4f}", "ERR", bench.seeded(30 + j))
                    for j, n in enumerate(names) if n not in covered}

        register(Kind("gauge", "limb", SerialSpec, "smasense.rig.hardware.sensors:build_force_plate", "__main__:gauges",
                      "a strain gauge", slot="plates"))
        from smasense.emulate.emulator import Emulator
        from smasense.rig.hardware.description import load_spec

        em = Emulator("sim:two-limbs", seed=3).start()
        try:
            rig = em.write_rig_file(Path(sys.argv[1]))
            spec = load_spec(rig)
            print(sorted(limb.name for limb in spec.limbs if limb.gauge is not None))
            print(sorted(em.set_faults({"gauge": {"limb1": {"silent": True}}})["gauge"]["limb1"].items()))
            print(sorted(em.state()["counters"]["served"]))
        finally:
            em.close()
    """)
    out = subprocess.run([sys.executable, "-c", script, str(tmp_path / "rig.toml")], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    limbs, faults, served = out.stdout.strip().splitlines()
    assert limbs == "['limb0', 'limb1']"
    assert "('silent', True)" in faults and "('garbled', False)" in faults
    assert served == "['bend_sensor', 'camera', 'force_plate', 'gauge', 'thermocouple']"
    text = (tmp_path / "rig.toml").read_text()
    assert text.count("gauge = { port = ") == 2 and text.count("force_plate = { port = ") == 2
