"""Hostile parameters files (issue 45, part 4): one schema for the whole file, flat or a twin's, physical
bounds on every value, the table and field named in one line, exit 2; nothing from the simulated rig."""

from pathlib import Path

import pytest

from smasense.rig.sim.document import ParamsFileError, load_params, parse
from smasense.rig.sim.params import PLAUSIBLE, SimParams
from tests.forkserver import run_cli

TWIN = Path(__file__).resolve().parents[2] / "examples" / "twin_group_rig.toml"


def twin_text(**replace: str) -> str:
    """The shipped twin with lines replaced (the key, quoted as written, to its new text)."""
    lines = TWIN.read_text().splitlines()
    for key, new in replace.items():
        lines = [new if line.startswith(f'"{key}" =') else line for line in lines]
    return "\n".join(lines) + "\n"


CASES = [
    (twin_text(drive_V='"drive_V" = nan'), "[drive] drive_V: Input should be a finite number"),
    (twin_text(drive_V='"drive_V" = -1e308'), "[drive] drive_V: Input should be greater than 0"),
    (twin_text(drive_V='"drive_V" = 1e308'), "[drive] drive_V: Input should be less than or equal to 60"),
    (TWIN.read_text().replace("[params]\n", "params = 5\n[not_params]\n", 1), "[params]: Input should be a valid"),
    (TWIN.read_text().replace("[coupling]\n", '[coupling]\n"bogus" = 1\n', 1), "[coupling] bogus: Extra inputs"),
    (TWIN.read_text().replace("[params]\n", '[params]\n"bogus" = 1\n', 1), "[params] bogus: Extra inputs"),
    (TWIN.read_text().replace("[drive]\n", "[drive]\n\"extra\" = 1\n", 1), "[drive] extra: Extra inputs"),
    (twin_text(h_W_m2K='"h_W_m2K" = inf'), "[params] h_W_m2K: Input should be a finite number"),
    (twin_text(E_limb_MPa='"E_limb_MPa" = 1e308'), "E_limb_MPa = 1e+308 is outside the physical range"),
    (twin_text(pretension_N='"pretension_N" = 1e9'), "[coupling] pretension_N: Input should be less than"),
    ('V_max_V = 1e308\n', "V_max_V = 1e+308 is outside the physical range 0.01..60"),
]


@pytest.mark.parametrize("text,says", CASES)
def test_a_hostile_file_is_one_line_naming_its_field(tmp_path, text, says):
    path = tmp_path / "twin.toml"
    path.write_text(text)
    with pytest.raises(ParamsFileError) as refused:
        load_params(path)
    assert says in str(refused.value) and "\n" not in str(refused.value), str(refused.value)


def test_the_command_line_says_it_in_one_line_and_exits_2(tmp_path):
    path = tmp_path / "twin.toml"
    path.write_text(twin_text(drive_V='"drive_V" = nan'))
    out = tmp_path / "x.csv"
    r = run_cli(["simulate", "--duration", "5", "--sim-params", str(path), "--out", str(out), "--quiet"], timeout=120)
    assert r.returncode == 2 and "[drive] drive_V" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()


def test_every_value_has_a_physical_range_and_the_shipped_twin_is_inside_them():
    assert set(PLAUSIBLE) == set(SimParams.model_fields)
    defaults = SimParams()
    for name, (lo, hi) in PLAUSIBLE.items():
        v = getattr(defaults, name)
        assert v is None or lo <= v <= hi, name
    assert load_params(TWIN).V_max_V <= 60.0
    with pytest.raises(ParamsFileError, match="not int"):
        parse(5)
