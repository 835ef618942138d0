"""The AVR image as ``make firmware`` builds it with Debian's toolchain, booted in simavr with no sensor attached:
it says who it is unasked, reports what is missing, keeps every output off, and answers on its UART
(docs/firmware.md, "The real toolchain")."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from smasense.emulate.board import FIRMWARE, Line, frame
from tests.conftest import require

BUILD = FIRMWARE.parent / "build"


@pytest.fixture(scope="module")
def image():
    require(shutil.which("avr-g++") is not None and shutil.which("simavr") is not None,
            "the AVR toolchain (gcc-avr, avr-libc, arduino-core-avr, simavr, libsimavr-dev)")
    done = subprocess.run(["make", "--no-print-directory", "-C", str(FIRMWARE.parent)], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return BUILD / "mega" / "smasense_board.elf"


def drive(image, seconds: float, *lines: bytes) -> list[Line]:
    out = subprocess.run([str(BUILD / "uart_drive"), str(image), "atmega2560", str(seconds),
                          *(x.decode().rstrip("\n") for x in lines)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    # simavr's own messages ("Loaded 13562 .text ...") share its stdout; the board's lines start with "["
    parsed = [Line.parse(raw) for raw in out.stdout.splitlines() if raw.startswith("[")]
    assert all(p is not None for p in parsed), f"every line framed and checksummed: {out.stdout}"
    return [p for p in parsed if p is not None]


def test_the_image_boots_saying_who_it_is_answers_its_uart_and_arms_nothing_without_its_sensors(image):
    lines = drive(image, 0.8, frame("ID"), b"<ID>*00\n", frame("ARM", 500), frame("DUTY", 0, 600),
                  frame("DUTY", 0, 100), frame("STREAM", 50))
    ident = lines[0]                                       # unasked, once it is ready
    assert ident.tag == "ID" and "board=mega2560" in ident.fields and "role=driver" in ident.fields
    assert "thermocouples=0" in ident.fields and "current_sensors=0" in ident.fields
    missing = {x.fields for x in lines if x.tag == "MISSING"}
    assert {("thermocouple", "0"), ("current_sensor", "3"), ("load_cell",)} <= missing
    answers = [x for x in lines if x.tag in ("ID", "OK", "ERR", "TRIP")]
    assert [x.tag for x in answers][:3] == ["ID", "ID", "OK"], "the garbled ID is not answered"
    assert ("DUTY", "above_cap") in [x.fields for x in answers]
    # armed with no current sensor and no thermocouple: the channel given a duty trips at once, nothing is driven
    trips = {x.fields for x in answers if x.tag == "TRIP"}
    assert {(str(c), "thermocouple_absent") for c in range(4)} | {(str(c), "current_sensor_absent")
                                                                   for c in range(4)} >= trips and trips
    samples = [x for x in lines if x.tag == "S"]
    assert samples and all(x.fields[3::3] == ("0",) * 4 for x in samples), "every channel's duty 0: tripped"
