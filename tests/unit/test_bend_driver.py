"""The bend sensor's line parser and stream, on scripted lines."""

from __future__ import annotations

import threading

import pytest

from smasense.rig.hardware.bend import BendStream, parse_line
from tests.waiting import wait_for


@pytest.mark.parametrize("line,value", [(b"12.345\n", 12.345), (b"angle: -3.5\r\n", -3.5), (b"B,17,1e1\n", 10.0),
                                        (b"12.3", None), (b"nan\n", None), (b"angle\n", None), (b"400\n", None)])
def test_a_line_is_an_angle_or_nothing(line, value):
    assert parse_line(line) == value


class Script:
    """Lines given one by one, then the port's read timeout (an empty read) until closed."""

    def __init__(self, lines):
        self.lines, self.closed = list(lines), threading.Event()

    def readline(self) -> bytes:
        if self.lines:
            return self.lines.pop(0)
        self.closed.wait(0.01)
        return b""

    def close(self) -> None:
        self.closed.set()


def test_the_stream_keeps_the_newest_good_line_and_counts_the_rest():
    script = Script([b"1.0\n", b"#$%\n", b"2.5\n", b"3."])
    stream = BendStream(lambda: script, max_age_s=5.0).start()
    try:
        wait_for(lambda: stream.lines == 4, "four lines read", 5)
        assert stream.read_latest() == 2.5 and stream.errors == 2
        assert stream.read_latest(max_age_s=0.0) is None, "an old reading is no reading"
    finally:
        stream.close()


def test_a_port_that_fails_is_reopened():
    opened = []

    def open_source():
        opened.append(1)
        if len(opened) == 1:
            raise OSError("no such port")
        return Script([b"4.0\n"])

    stream = BendStream(open_source).start()
    try:
        wait_for(lambda: stream.read_latest(10.0) == 4.0, "a reading after the reopen", 5)
        assert len(opened) >= 2 and stream.errors >= 1
    finally:
        stream.close()
