"""The supply's own protection (issue 34, part 3): each dialect's driver programs over-voltage and over-current
protection and reads it back; the emulated supply trips like one (output off, the cause latched, switching on
refused until cleared); a supply that does not take the levels is refused before its output is switched on."""

from __future__ import annotations

import pytest

from smasense.emulate.scpi import ScpiInstrument
from smasense.rig.hardware.psu import PROFILES, ProtectionError, ScpiPowerSupply, protection_levels


class Channel:
    """One output into a 1.8-ohm load."""

    def __init__(self) -> None:
        self.voltage_set_V, self.current_limit_A, self.output_on = 0.0, 2.0, False

    @property
    def V_max_V(self) -> float:
        return 3.2

    def set_output(self, *, voltage_V=None, on=None) -> None:
        if voltage_V is not None:
            self.voltage_set_V = voltage_V
        if on is not None:
            self.output_on = on

    def measured(self, fresh: bool = True) -> tuple[float, float]:
        V = self.voltage_set_V if self.output_on else 0.0
        return V, V / 1.8


class Direct:
    """The instrument's command handler as a transport (no socket), dropping the commands ``ignore`` names."""

    def __init__(self, instrument: ScpiInstrument, ignore: str | None = None) -> None:
        self.instrument, self.ignore = instrument, ignore

    def open(self) -> None: ...
    def close(self) -> None: ...

    def write(self, command: str) -> None:
        if self.ignore is None or self.ignore not in command:
            self.instrument.handle(command)

    def query(self, command: str) -> str:
        return self.instrument.handle(command) or ""


def supply(profile: str, **kw) -> tuple[ScpiPowerSupply, ScpiInstrument, Channel]:
    channel = Channel()
    instrument = ScpiInstrument({1: channel})
    return ScpiPowerSupply(Direct(instrument, **kw), profile=profile, V_range=(0.0, 3.2), I_range=(0.0, 2.0)), \
        instrument, channel


@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_each_dialect_programs_the_protection_and_reads_it_back(profile):
    psu, instrument, _ = supply(profile)
    ovp, ocp = protection_levels(3.2, 2.0)
    assert ovp == pytest.approx(3.314) and ocp == pytest.approx(2.09)    # each 2 % and 50 mV (mA) above the limit
    state = psu.protect(ovp, ocp)
    level = None if profile == "keysight_e36xx" else pytest.approx(ocp)  # the E36300 trips at its current limit
    assert state == {"ovp_V": pytest.approx(ovp), "ovp_on": True, "ovp_tripped": False, "ocp_A": level,
                     "ocp_on": True, "ocp_tripped": False}
    assert instrument.protection[1].ovp_V == pytest.approx(ovp) and instrument.errors == type(instrument.errors)()
    sent = [c for c in instrument.log if "CURR:PROT" in c.upper() and "STAT" not in c.upper() and "?" not in c]
    assert (sent == []) == (profile == "keysight_e36xx"), sent


@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_the_emulated_supply_trips_on_over_voltage_and_stays_off_until_cleared(profile):
    psu, instrument, channel = supply(profile)
    psu.protect(1.0, 2.0)                                  # a level below what will be commanded
    psu.voltage_setpoint = 1.5
    psu.output_enabled = True
    assert psu.output_enabled is False and psu.ovp_tripped is True and psu.ocp_tripped is False
    assert psu.voltage == 0.0 and instrument.trips == 1
    psu.output_enabled = True                              # latched: refused, with the supply's error
    assert psu.output_enabled is False and "protection tripped" in instrument.handle("SYST:ERR?")
    instrument.handle("OUTP:PROT:CLE")
    psu.voltage_setpoint = 0.8
    psu.output_enabled = True
    assert psu.output_enabled is True and psu.ovp_tripped is False and psu.voltage == pytest.approx(0.8)


def test_the_emulated_supply_trips_on_over_current():
    psu, instrument, _ = supply("generic")
    psu.protect(3.3, 0.5)
    psu.voltage_setpoint = 1.5                             # 0.83 A into 1.8 ohm
    psu.output_enabled = True
    assert psu.current == 0.0 and psu.ocp_tripped is True and psu.output_enabled is False


@pytest.mark.parametrize(("ignored", "reason"), [("VOLT:PROT ", "over-voltage level reads 3.52"),
                                                   ("CURR:PROT:STAT", "over-current protection is off")])
def test_a_supply_that_does_not_take_its_protection_is_refused(ignored, reason):
    psu, instrument, _ = supply("generic", ignore=ignored)
    instrument.handle("CURR:PROT:STAT OFF")               # left off by whoever used the supply last
    with pytest.raises(ProtectionError, match=reason):
        psu.protect(*protection_levels(3.2, 2.0))


def test_the_hardware_rig_programs_the_protection_before_its_output_goes_on():
    from smasense.layout import ONE_COIL
    from smasense.rig.hardware.rig import HardwareRig

    class Thermocouple:
        transport = None

        def read(self) -> float:
            return 25.0

    psu, instrument, channel = supply("generic", ignore="CURR:PROT ")
    rig = HardwareRig(ONE_COIL, {"coil": psu}, {"coil": Thermocouple()})   # type: ignore[dict-item]
    with pytest.raises(ProtectionError, match="over-current level"):
        rig.connect()
    assert channel.output_on is False and not rig.connected
    good, instrument, channel = supply("generic")
    rig = HardwareRig(ONE_COIL, {"coil": good}, {"coil": Thermocouple()})  # type: ignore[dict-item]
    rig.connect()
    assert channel.output_on is True and rig.describe().details["protection"]["coil"]["ovp_V"] == pytest.approx(3.314)


def test_a_trip_mid_run_faults_the_reading_with_its_cause_and_a_healthy_reading_never_asks():
    from smasense.layout import ONE_COIL
    from smasense.rig.hardware.rig import HardwareRig

    class Thermocouple:
        transport = None

        def read(self) -> float:
            return 25.0

    psu, instrument, channel = supply("rigol_dp800")
    rig = HardwareRig(ONE_COIL, {"coil": psu}, {"coil": Thermocouple()})   # type: ignore[dict-item]
    rig.connect()
    rig.apply(1.5)
    asked = lambda: sum("TRIP?" in c for c in instrument.log)    # noqa: E731
    before = asked()
    assert rig.read().values["V"] == pytest.approx(1.5) and asked() == before, "a healthy output is not asked"
    instrument.handle(":SOUR1:VOLT:PROT 1.0")              # the level falls below the output: the supply trips
    assert channel.output_on is False
    with pytest.raises(ProtectionError, match="coil: the supply's over-voltage protection has tripped on channel 1"):
        rig.read()
    assert rig.protection["coil"]["ovp_tripped"] is True
