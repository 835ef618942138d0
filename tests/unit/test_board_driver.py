"""The host's driver of the board's protocol (rig/hardware/board.py): what a board sends that cannot be right
never reaches the loop as a number."""

from __future__ import annotations

from smasense.rig.hardware.board import Board, Line, checksum, effective


class Wire:
    def __init__(self) -> None:
        self.incoming = b""
        self.sent: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.sent.append(data)

    def read(self) -> bytes:
        out, self.incoming = self.incoming, b""
        return out


def line(body: str) -> bytes:
    return f"{body}*{checksum(body)}\n".encode()


def test_malformed_lines_and_out_of_range_values_never_reach_the_loop_as_numbers():
    w = Wire()
    b = Board(w)
    w.incoming = (line("[S]: 1 1000 128 500 3200 1700") + line("[T]: 1000 2500 - - - 100 512 0")
                  + line("[S]: 2 11000 128 500 3200 1700").replace(b"1700", b"1701")      # checksum broken
                  + b"[S]: 3 garbage\n" + line("[S]: 4 31000 128 5000 99999 -9999")     # out of every range
                  + line("[T]: 31000 900000 - - - 999999 4000 3"))
    b.poll()
    assert b.garbled == 2 and b.lost == 2, "two lines garbled here; the sequence skipped 2 and 3"
    s = b.sample
    assert s is not None and s.seq == 4 and s.duty == [None] and s.bus_V == [None] and s.current_A == [None]
    assert b.T_C[0] is None and b.force_N is None and b.bend_counts is None and b.out_of_range == 6
    assert b.board_garbled == 3
    assert effective(None, 3.2, 1.7) == (None, None) and effective(0.0, None, None) == (0.0, 0.0)
    assert Line.parse("[OK]: ARM*00") is None and Line.parse(line("[OK]: ARM").decode().strip()).tag == "OK"


class Settling(Wire):
    """A board whose load cell has no reading for its first ``refusals`` TAREs (an HX711 settling after the
    board's reset), then tares; every other command is answered OK."""

    def __init__(self, refusals: int) -> None:
        super().__init__()
        self.refusals, self.tares = refusals, 0

    def write(self, data: bytes) -> None:
        super().write(data)
        cmd = data.decode().strip().lstrip("<").split(">")[0].split(",")[0]
        if cmd == "TARE":
            self.tares += 1
            if self.tares <= self.refusals:
                self.incoming += line("[ERR]: TARE no_load_cell")
                return
        self.incoming += line(f"[OK]: {cmd}")


def test_the_tare_waits_for_the_load_cells_first_reading_and_a_board_without_one_still_refuses():
    import pytest

    from smasense.layout import ONE_COIL
    from smasense.rig.base import WallClock
    from smasense.rig.hardware.board import BoardError, BoardRig

    def rig(wire):
        return BoardRig(ONE_COIL, wire, channels={"coil": 0}, supply_V=3.2, clock=WallClock())

    settling = Settling(refusals=3)
    rig(settling)._tare(None)
    assert settling.tares == 4, "asked again until the load cell had a reading"
    absent = Settling(refusals=10 ** 6)
    with pytest.raises(BoardError, match="no_load_cell"):
        rig(absent)._tare(None)
    assert absent.tares > 1
