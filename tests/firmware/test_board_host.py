"""The board's firmware, its very source compiled for the host, against its protocol and its on-board
safety (docs/firmware.md): each safety of the issue's list has a test here, on the board's own clock."""

from __future__ import annotations

import shutil

import pytest

from smasense.emulate.board import HostBoard, Line, build, frame
from tests.conftest import require

PERIOD_S = 0.04          # config.h: PWM_PERIOD_US
FLOOR = 0.6e-3 / PERIOD_S   # the sensing pulse's share of a period


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    require(shutil.which("g++") is not None, "the host's C++ compiler (g++)")
    return build(tmp_path_factory.mktemp("firmware"))


@pytest.fixture
def board(lib):
    b = HostBoard(lib)
    for c in range(4):
        b.current_sensor(c, 3.2, 0.0)
        b.thermocouple(c, 25.0)
    b.load_cell(5000)
    b.reset()
    b.run(0.05)
    return b


def tags(lines: list[Line]) -> list[str]:
    return [x.tag for x in lines]


def reply(b: HostBoard, command: str, *args, run_s: float = 0.01) -> Line:
    b.lines()
    b.send(command, *args)
    b.run(run_s)
    answers = [x for x in b.lines() if x.tag in ("OK", "ERR", "ID")]
    assert answers, f"no answer to {command}"
    return answers[0]


def duty_over(b: HostBoard, channel: int, seconds: float, talk: bool = True) -> float:
    """The gate's on-time share over ``seconds`` of the board's clock, the host pinging every 0.1 s (or not)."""
    t0 = b.on_time_s(channel)
    for _ in range(round(seconds / 0.1)):
        if talk:
            b.send("PING")
        b.run(0.1)
    return (b.on_time_s(channel) - t0) / seconds


def keep_talking(b: HostBoard, seconds: float) -> None:
    for _ in range(int(seconds / 0.1)):
        b.send("PING")
        b.run(0.1)


def test_at_power_up_every_output_is_off_and_the_board_says_who_it_is_and_what_is_missing(lib):
    b = HostBoard(lib)
    b.thermocouple(0, 25.0)          # one thermocouple, no current sensor, no load cell
    b.reset()
    b.run(0.2)
    lines = b.lines()
    ident = lines[0]
    assert ident.tag == "ID" and ident.fields[:2] == ("smasense-board", "1.0.0")
    fields = dict(f.split("=") for f in ident.fields[2:])
    assert fields["role"] == "driver" and fields["channels"] == "4" and fields["thermocouples"] == "1"
    assert fields["current_sensors"] == "0" and fields["load_cell"] == "0"
    missing = [x.fields for x in lines if x.tag == "MISSING"]
    assert ("thermocouple", "1") in missing and ("current_sensor", "3") in missing and ("load_cell",) in missing
    assert not any(b.gate(c) for c in range(4)) and all(b.on_time_s(c) == 0 for c in range(4))
    assert reply(b, "DUTY", 0, 100).fields == ("DUTY", "not_armed"), "nothing runs before the host arms it"


def test_a_duty_runs_as_the_gates_on_time_and_no_live_channel_falls_below_its_sensing_pulse(board):
    keep = reply(board, "ARM", 800)
    assert keep.tag == "OK"
    assert reply(board, "DUTY", 0, 500).tag == "OK" and reply(board, "DUTY", 1, 5).tag == "OK"
    board.send("PING")
    board.run(PERIOD_S - board.now_s % PERIOD_S)          # to a period's start
    assert duty_over(board, 0, 0.2) == pytest.approx(0.5, abs=0.01)
    assert duty_over(board, 1, 0.2) == pytest.approx(FLOOR, abs=0.003), "R is known at the floor: the sensing pulse"
    assert duty_over(board, 2, 0.2) == 0.0, "duty 0: off"


def test_the_cap_is_set_at_connect_and_cannot_be_raised_while_armed(board):
    assert reply(board, "ARM", 400).tag == "OK"
    assert reply(board, "DUTY", 2, 401).fields == ("DUTY", "above_cap")
    assert reply(board, "ARM", 900).fields == ("ARM", "cap_cannot_rise_while_armed")
    assert reply(board, "ARM", 300).tag == "OK", "lowered: allowed"
    assert reply(board, "DUTY", 2, 350).fields == ("DUTY", "above_cap")
    assert reply(board, "DISARM").tag == "OK" and reply(board, "ARM", 900).tag == "OK", "disarmed, a new cap"
    assert reply(board, "DUTY", 9, 10).fields == ("DUTY", "no_such_channel")


def test_garbled_lines_are_counted_and_never_obeyed(board):
    assert reply(board, "ARM", 1000).tag == "OK"
    good = frame("DUTY", 0, 900)
    bad = [good.replace(b"900", b"990"),                     # a flipped digit: the checksum no longer matches
           b"<DUTY,0,900>\n",                                # no checksum
           b"DUTY,0,900*00\n",                               # no frame
           b"<" + b"9" * 80 + b">*00\n"]                     # too long for the line buffer
    board.lines()
    for line in bad:
        board.write(line)
    board.send("STREAM", 50)
    board.run(0.1)
    lines = board.lines()
    assert "ERR" not in tags(lines) and tags(lines).count("OK") == 1
    sample = next(x for x in lines if x.tag == "S")
    assert sample.fields[3] == "0", "channel 0 off: the garbled DUTY was not obeyed"
    assert next(x for x in lines if x.tag == "T").fields[-1] == "4", "4 garbled lines counted"


def test_host_silence_puts_every_channel_at_its_floor_within_the_timeout_and_one_period(board):
    assert reply(board, "SILENCE", 200).tag == "OK" and reply(board, "ARM", 1000).tag == "OK"
    for c in range(4):
        assert reply(board, "DUTY", c, 1000).tag == "OK"
    keep_talking(board, 0.3)
    assert all(board.gate(c) for c in range(4)), "full duty while the host talks"
    board.lines()
    board.run(0.2 + PERIOD_S)                                # the timeout and one PWM period
    assert "SILENT" in tags(board.lines())
    assert [duty_over(board, c, 0.4, talk=False) for c in range(4)] == [pytest.approx(FLOOR, abs=0.003)] * 4
    assert reply(board, "SILENCE", 600).fields == ("SILENCE", "out_of_range"), "at most 500 ms"
    board.send("PING")
    board.run(0.2)
    assert duty_over(board, 0, 0.4) == 0.0, "back from silence every duty is 0: the host must command again"


def test_an_over_temperature_trips_its_channel_latched_until_cleared_below_the_limit(board):
    assert reply(board, "LIMIT", 1, 11000).tag == "OK" and reply(board, "ARM", 1000).tag == "OK"
    assert reply(board, "DUTY", 1, 700).tag == "OK" and reply(board, "DUTY", 2, 700).tag == "OK"
    board.thermocouple(1, 112.0)
    board.send("PING")
    board.run(0.15)
    trip = [x for x in board.lines() if x.tag == "TRIP"]
    assert [x.fields for x in trip] == [("1", "over_temperature")]
    board.thermocouple(1, 105.0)                             # below the limit again: still latched
    keep_talking(board, 0.2)
    assert duty_over(board, 1, 0.2) == 0.0 and duty_over(board, 2, 0.2) == pytest.approx(0.7, abs=0.01)
    assert reply(board, "DUTY", 1, 100).fields == ("DUTY", "tripped")
    board.thermocouple(1, 111.0)
    board.send("PING")
    board.run(0.15)
    assert reply(board, "CLEAR", 1).fields == ("CLEAR", "still_above_limit")
    board.thermocouple(1, 90.0)
    board.send("PING")
    board.run(0.15)
    assert reply(board, "CLEAR", 1).tag == "OK"
    board.send("PING")
    board.run(0.1)
    assert duty_over(board, 1, 0.2) == 0.0, "cleared to off, not to its old duty"


@pytest.mark.parametrize("fault, cause", [("open", "thermocouple_open"), ("short", "thermocouple_short"),
                                          ("no thermocouple", "thermocouple_absent"),
                                          ("no current sensor", "current_sensor_absent"),
                                          ("over-current", "over_current")])
def test_a_sensor_that_cannot_be_trusted_trips_its_channel(board, fault, cause):
    assert reply(board, "ARM", 1000).tag == "OK" and reply(board, "DUTY", 3, 600).tag == "OK"
    if fault == "open":
        board.thermocouple(3, 25.0, status=0x10)
    elif fault == "short":
        board.thermocouple(3, 25.0, status=0x20)
    elif fault == "no thermocouple":
        board.thermocouple(3, None, present=False)
    elif fault == "no current sensor":
        board.current_sensor(3, 3.2, 1.5, present=False)
    else:
        board.current_sensor(3, 3.2, 3.5)
    board.send("PING")
    board.run(0.15)
    assert [x.fields for x in board.lines() if x.tag == "TRIP"] == [("3", cause)]
    assert not board.gate(3) and duty_over(board, 3, 0.1) == 0.0


def test_a_hung_loop_is_reset_by_the_watchdog_to_all_off(board):
    assert reply(board, "ARM", 1000).tag == "OK" and reply(board, "DUTY", 0, 1000).tag == "OK"
    keep_talking(board, 0.2)
    assert board.gate(0)
    resets = board.resets
    board.run(0.3, hung=True)                                # a driver stuck: the loop never comes back
    assert board.resets == resets + 1 and not any(board.gate(c) for c in range(4))
    assert "ID" in tags(board.lines()), "the board says it restarted"
    assert reply(board, "DUTY", 0, 100).fields == ("DUTY", "not_armed"), "a reset board is disarmed"


def test_the_stream_is_board_timed_numbered_and_refuses_what_the_baud_rate_cannot_carry(board):
    assert reply(board, "STREAM", 250).fields == ("STREAM", "out_of_range")
    assert reply(board, "STREAM", 200).fields == ("STREAM", "lines_do_not_fit_the_baud_rate")
    assert reply(board, "STREAM", 100).tag == "OK"
    board.run(1.0)
    lines = board.lines()
    samples = [x for x in lines if x.tag == "S"]
    seq = [int(x.fields[0]) for x in samples]
    t_us = [int(x.fields[1]) for x in samples]
    assert len(samples) in (100, 101) and seq == list(range(seq[0], seq[0] + len(seq)))
    gaps = {b - a for a, b in zip(t_us, t_us[1:])}
    # each sample 10 ms after the last on the board's clock, give or take one pass of its loop (under 0.2 ms here),
    # and the loop's lateness never accumulates
    assert all(abs(g - 10000) < 200 for g in gaps), gaps
    assert abs((t_us[-1] - t_us[0]) / (len(t_us) - 1) - 10000) < 5
    assert len(samples[-1].fields) == 3 + 3 * 4, "per channel: duty, bus mV, mA"
    slow = [x for x in lines if x.tag == "T"]
    assert len(slow) in (10, 11) and slow[-1].fields[1:5] == ("2500",) * 4, "four thermocouples at 25.00 degC"
    longest = max(len(frame_of(x)) for x in lines)
    assert 100 * longest + 10 * max(len(frame_of(x)) for x in slow) < 11520, "what 115200 baud carries"


def frame_of(line: Line) -> str:
    return f"[{line.tag}]: {' '.join(line.fields)}*00\n"


def test_the_load_cell_is_tared_and_scaled_and_both_survive_a_reset(board):
    assert reply(board, "TARE").tag == "OK" and reply(board, "SCALE", 20000).tag == "OK"   # counts per N
    board.load_cell(5000 + 2000)                             # 0.1 N on the plate
    assert reply(board, "STREAM", 50).tag == "OK"
    board.run(0.1)
    assert [x for x in board.lines() if x.tag == "T"][-1].fields[5] == "100", "100 mN"
    board.reset()
    board.run(0.05)
    assert reply(board, "STREAM", 50).tag == "OK"
    board.run(0.1)
    assert [x for x in board.lines() if x.tag == "T"][-1].fields[5] == "100", "tare and scale kept in EEPROM"
