"""The ezloophw logger importer on the lab's real recordings (../shared/data/ezloophw)."""


import pytest

from smasense.datasets.ezloophw import looks_like, parse
from smasense.errors import DatasetError
from smasense.geometry import link_angle_deg

from ..conftest import ez_mapping

ROW_1900 = "19.010000"   # 'Test time' of the hand-computed row of the 2023-4-5_103045 file


def test_link_angle_sign_convention():
    # pixel coordinates, y down: a last link turned down-right is clockwise on screen: negative
    assert link_angle_deg((0, 0), (1, 0), (0, 0), (1, 1)) == pytest.approx(-45.0)
    assert link_angle_deg((0, 0), (1, 0), (0, 0), (1, -1)) == pytest.approx(45.0)
    assert link_angle_deg((0, 0), (0, 1), (5, 5), (5, 6)) == pytest.approx(0.0)


def test_theta_of_a_hand_computed_row(ezloophw_files):
    f = next(p for p in ezloophw_files if p.name.endswith("103045.csv"))
    rows, params, units = parse(f.read_bytes(), ez_mapping("limb0_rev"))
    line = next(x for x in f.read_text().splitlines() if x.split(",")[1] == ROW_1900)
    ms = int(line.split(",")[0])
    first_ms = int(f.read_text().splitlines()[3].split(",")[0])
    row = next(r for r in rows if r["t"] == pytest.approx((ms - first_ms) / 1000))
    # by hand from that row: tags 101 (34.599, 52.905) -> 102 (110.769, 69.268) is the first link,
    # 104 (225.504, 128.923) -> 105 (285.134, 172.481) the last; their directions are 12.124 and
    # 36.147 deg below the image x axis, so the last link is turned 24.023 deg clockwise as viewed
    assert row["theta"] == pytest.approx(-24.023, abs=0.001)
    assert row["T"] == 69.81 and row["u"] == 0.0
    assert units["u"] == "duty" and units["u_nom"] == "duty"
    assert params["gamma"] == 0.2 and params["T_max"] == 115.0 and params["ctrl_period_s"] == 0.2


def test_every_recording_imports_with_its_coil(ezloophw_files):
    drives = {"172244": "limb1_rev", "103045": "limb0_rev", "103831": "limb0_fwd", "105056": "limb1_fwd"}
    for f in ezloophw_files:
        assert looks_like(f.read_bytes())
        actuator = drives[f.stem.rsplit("_", 1)[1]]
        rows, params, _ = parse(f.read_bytes(), ez_mapping(actuator))
        n_lines = len(f.read_text().splitlines()) - 3
        assert len(rows) == n_lines
        assert max(r["u"] for r in rows) > 0.3, f"{f.name}: {actuator} is driven"
        assert max(r["T"] for r in rows) > 70
        dt = [b["t"] - a["t"] for a, b in zip(rows, rows[1:])]
        assert 0.19 < sorted(dt)[len(dt) // 2] < 0.21, "5 Hz"
        assert params["theta_lost_rows"] == sum(r["theta"] is None for r in rows) > 0


def test_lost_tags_give_an_empty_theta_never_a_wrong_one(ezloophw_files):
    f = ezloophw_files[1]
    lines = f.read_text().splitlines()
    header = lines[2].split(",")
    ix = header.index("tagid_x_104")
    cells = lines[200].split(",")
    cells[ix] = cells[ix + 1] = "0.0"                 # tag 104 undetected in this frame
    lines[200] = ",".join(cells)
    rows, _, _ = parse("\n".join(lines).encode(), ez_mapping("limb0_rev"))
    assert rows[197]["theta"] is None
    assert rows[196]["theta"] is not None and rows[198]["theta"] is not None
    # a tag in the middle of the chain does not enter theta
    cells = lines[300].split(",")
    ix = header.index("tagid_x_103")
    cells[ix] = cells[ix + 1] = "0.0"
    lines[300] = ",".join(cells)
    rows, _, _ = parse("\n".join(lines).encode(), ez_mapping("limb0_rev"))
    assert rows[297]["theta"] is not None


@pytest.mark.parametrize("damage,needle", [
    (lambda ls: ls[:-1] + [ls[-1][: len(ls[-1]) // 2]], "truncated or garbled"),
    (lambda ls: ls[:500] + [ls[500].replace(",", ";", 5)] + ls[501:], "line 501"),
    (lambda ls: [ls[0], "ctrl_params:,{'gamma': [0.2"] + ls[2:], "line 2"),
    (lambda ls: ["something else,2023"] + ls[1:], "line 1"),
    (lambda ls: ls[:3], "lines"),
    (lambda ls: ls[:700] + [ls[700].replace(ls[700].split(",")[15], "warm", 1)] + ls[701:], "not a number"),
])
def test_damaged_files_are_refused_with_the_problem_named(ezloophw_files, damage, needle):
    lines = ezloophw_files[1].read_text().splitlines()
    with pytest.raises(DatasetError, match=needle):
        parse("\n".join(damage(lines)).encode(), ez_mapping("limb0_rev"))


@pytest.mark.parametrize("mapping,needle", [
    (None, "needs a mapping"),
    ({"actuator": "limb2_rev", "temperature": "MCPtemp_0", "tags": [101, 102, 103]}, "does not have"),
    ({"actuator": "arm", "temperature": "MCPtemp_0", "tags": [101, 102, 103]}, "limb<k>_fwd"),
    ({"actuator": "limb0_rev", "temperature": "MCPtemp_9", "tags": [101, 102, 103]}, "MCPtemp_9"),
    ({"actuator": "limb0_rev", "temperature": "MCPtemp_0", "tags": [101, 102]}, "at least three"),
    ({"actuator": "limb0_rev", "temperature": "MCPtemp_0", "tags": [101, 102, 199]}, "tagid_x_199"),
    ({"actuator": "limb0_rev", "temperature": "MCPtemp_0"}, "tags"),
    ({"actuator": "limb0_rev", "temperature": "MCPtemp_0", "tags": [101, 102, 103], "colour": 1}, "unknown keys"),
])
def test_bad_mappings_are_refused(ezloophw_files, mapping, needle):
    with pytest.raises(DatasetError, match=needle):
        parse(ezloophw_files[1].read_bytes(), mapping)


def test_a_whole_recording_imports_as_one_run_of_four_coils_and_two_limbs(ezloophw_files):
    from smasense.datasets.ezloophw import parse_whole
    from smasense.layout import two_limbs

    f = next(p for p in ezloophw_files if p.name.endswith("103045.csv"))
    rows, params, units, layout = parse_whole(f.read_bytes())
    assert layout == two_limbs() and list(rows[0]) == list(layout.columns())
    lines = f.read_text().splitlines()
    header = lines[2].split(",")
    data = [line.split(",") for line in lines[3:] if line.strip()]
    assert len(rows) == len(data)
    row, raw = rows[1000], data[1000]
    # each coil's thermocouple and duty, from the file's own columns
    for coil, tc in {"limb0_rev": "MCPtemp_0", "limb0_fwd": "MCPtemp_1", "limb1_fwd": "MCPtemp_2",
                     "limb1_rev": "MCPtemp_3"}.items():
        assert row[f"T.{coil}"] == float(raw[header.index(tc)])
        assert row[f"u.{coil}"] == float(raw[header.index(f"pwm_duty_{coil}")])
    # limb 0's angle is the one-coil import's (the same chain, 101-105); limb 1 has its own (105-109)
    single, _, _ = parse(f.read_bytes(), ez_mapping("limb0_rev"))
    assert [r["theta.limb0"] for r in rows[:500]] == [r["theta"] for r in single[:500]]
    assert row["theta.limb1"] is not None and row["theta.limb1"] != row["theta.limb0"]
    assert row["V.limb0_fwd"] is None and row["R.limb1_rev"] is None, "the logger has no supply readback"
    assert units["T.limb1_fwd"] == "degC" and units["u.limb0_rev"] == "duty" and units["theta.limb1"] == "deg"
    assert params["T_max"] == [115.0, 115.0] and set(params["theta_lost_rows"]) == {"limb0", "limb1"}
    # the hand-computed row of limb 0 (test_theta_of_a_hand_computed_row)
    ms, first_ms = (int(x.split(",")[0]) for x in (next(x for x in lines if x.split(",")[1] == ROW_1900), lines[3]))
    hand = next(r for r in rows if r["t"] == pytest.approx((ms - first_ms) / 1000))
    assert hand["theta.limb0"] == pytest.approx(-24.023, abs=0.001)


def test_the_bend_labs_columns_import_as_bend_and_an_idle_sensor_as_empty(ezloophw_files):
    """Bendlabs_0/1 are each limb's bend sensor; in these files they are zero throughout (the sensors were
    not logging), so bend stays empty and the run says so; a file whose sensor logged gets its angles."""
    from smasense.datasets.ezloophw import parse_whole

    f = next(p for p in ezloophw_files if p.name.endswith("103045.csv"))
    rows, params, _ = parse(f.read_bytes(), ez_mapping("limb0_rev"))
    assert params["bend"] == {"imported": [], "not_logged": ["Bendlabs_0"]}
    assert all(r["bend"] is None for r in rows)
    # the same file with limb 0's sensor logging: its value (times theta_sign) is the bend column
    lines = f.read_text().splitlines()
    header = lines[2].split(",")
    k = header.index("Bendlabs_0")
    logged = []
    for n, line in enumerate(lines):
        if n < 3:
            logged.append(line)
            continue
        cells = line.split(",")
        cells[k] = f"{0.01 * n:.3f}"
        logged.append(",".join(cells))
    data = ("\n".join(logged) + "\n").encode()
    rows, params, _ = parse(data, ez_mapping("limb0_rev") | {"theta_sign": -1})
    assert params["bend"]["imported"] == ["Bendlabs_0"]
    assert rows[10]["bend"] == pytest.approx(-0.13)
    whole, wparams, _, layout = parse_whole(data)
    assert wparams["bend"] == {"imported": {"limb0": "Bendlabs_0"}, "not_logged": {"limb1": "Bendlabs_1"}}
    assert whole[10]["bend.limb0"] == pytest.approx(0.13) and whole[10]["bend.limb1"] is None


# --- issue 35: what an adversary found in the importer ------------------------------------------------

def _with(f, edit) -> bytes:
    lines = f.read_text().splitlines()
    edit(lines)
    return ("\n".join(lines) + "\n").encode()


def test_a_huge_ctrl_params_line_is_refused_before_it_is_evaluated(ezloophw_files):
    def huge(lines):
        lines[1] = "ctrl_params:,{'kp': [" + ",".join(["0.008"] * 2_000_000) + "]}"
    with pytest.raises(DatasetError, match="line 2: .* characters"):
        parse(_with(ezloophw_files[1], huge), ez_mapping("limb0_rev"))


def test_the_row_limit_applies_to_ezloophw_files(ezloophw_files, monkeypatch):
    from smasense.datasets import ezloophw

    monkeypatch.setattr(ezloophw, "MAX_ROWS", 100)
    with pytest.raises(DatasetError, match="more than 100 rows"):
        parse(ezloophw_files[1].read_bytes(), ez_mapping("limb0_rev"))


def test_a_field_over_the_csv_limit_is_a_clear_error(ezloophw_files):
    def wide(lines):
        lines[10] = lines[10] + "," + "9" * 200_000
    with pytest.raises(DatasetError, match="line 11: not readable as CSV"):
        parse(_with(ezloophw_files[1], wide), ez_mapping("limb0_rev"))


def test_mappings_and_headers_are_checked_for_sense(ezloophw_files):
    f = ezloophw_files[1]
    stamp = ez_mapping("limb0_rev") | {"temperature": "Timestamp (millisec since midnight today)"}
    with pytest.raises(DatasetError, match="not one of this file's thermocouple columns"):
        parse(f.read_bytes(), stamp)
    for bad in ({"tags": [1e400, 2, 3]}, {"theta_sign": 1e400}, {"tags": [101.5, 102, 103]}):
        with pytest.raises(DatasetError, match="not an integer"):
            parse(f.read_bytes(), ez_mapping("limb0_rev") | bad)

    def dup(lines):
        lines[2] = lines[2].replace("MCPtemp_1", "MCPtemp_0")
    with pytest.raises(DatasetError, match="appear more than once"):
        parse(_with(f, dup), ez_mapping("limb0_rev"))

    def absurd(lines):                          # a thermocouple column that reads no temperature
        cells = lines[50].split(",")
        cells[lines[2].split(",").index("MCPtemp_0")] = "38000000"
        lines[50] = ",".join(cells)
    with pytest.raises(DatasetError, match="not a temperature"):
        parse(_with(f, absurd), ez_mapping("limb0_rev"))


def test_a_recording_across_midnight_imports_with_time_going_on(ezloophw_files):
    f = ezloophw_files[1]
    day = 86_400_000

    def across(lines):
        first = int(lines[3].split(",")[0])
        for k in range(3, len(lines)):
            cells = lines[k].split(",")
            cells[0] = str((int(cells[0]) - first + day - 30_000) % day)   # midnight 30 s in
            lines[k] = ",".join(cells)
    rows, _, _ = parse(_with(f, across), ez_mapping("limb0_rev"))
    plain, _, _ = parse(f.read_bytes(), ez_mapping("limb0_rev"))
    assert [r["t"] for r in rows] == pytest.approx([r["t"] for r in plain])


def test_imports_are_parsed_in_the_worker_process(ezloophw_files):
    import os

    from smasense.datasets.imports import parse_file

    parsed = parse_file(ezloophw_files[1], ezloophw_files[1].name, None, ez_mapping("limb0_rev"))
    assert parsed.pid != os.getpid() and parsed.data.shape[0] > 100
    with pytest.raises(DatasetError, match="not one of this file's"):
        parse_file(ezloophw_files[1], "x.csv", None, ez_mapping("limb0_rev") | {"temperature": "Test time"})
    again = parse_file(ezloophw_files[1], ezloophw_files[1].name, None, None)
    assert again.pid == parsed.pid, "one long-lived worker, alive after a refused file"


def test_a_timestamp_that_is_no_time_of_day_is_refused_naming_its_line(ezloophw_files):
    def negative(lines):
        cells = lines[5].split(",")
        cells[0] = "-1500"
        lines[5] = ",".join(cells)
    with pytest.raises(DatasetError, match="line 6: timestamp -1500 ms is not a time of day"):
        parse(_with(ezloophw_files[1], negative), ez_mapping("limb0_rev"))
