"""The dashboard on a board rig (``smasense emulate --board`` and ``serve --rig FILE``; docs/firmware.md): the
status line names the board and shows each channel's duty, trips and lines; the output is commanded in duty."""

import re
import shutil

import pytest

from smasense.emulate.emulator import Emulator
from tests.browser.pages import open_dashboard
from tests.conftest import require
from tests.waiting import wait_for

pytestmark = pytest.mark.browser


def test_the_page_commands_a_board_in_duty_and_shows_what_the_board_says(browser, start_server, tmp_path):
    require(shutil.which("g++") is not None, "the host's C++ compiler (g++)")
    emulator = Emulator(seed=6, speed=10.0, board=True).start()
    try:
        rig_file = emulator.write_rig_file(tmp_path / "board.toml")
        srv = start_server(args=["--rig", str(rig_file)], env={"SMASENSE_OVERRUN_LIMIT_S": "5"})
        page, errors = open_dashboard(browser, srv)
        page.wait_for_function("document.getElementById('st-rig').textContent.includes('board host')", timeout=15000)
        assert page.text_content("#output-unit") == "Duty (0-1)"
        page.fill("#voltage-input", "0.3")
        page.click("#apply-voltage")
        page.wait_for_function("document.getElementById('output-msg').textContent.includes('commanded duty 0.3')",
                               timeout=10000)
        wait_for(lambda: abs(emulator.board.state()["duty"]["coil"] - 0.3) < 0.01, "the board at duty 0.3", 10, 0.05)
        page.wait_for_function("document.getElementById('st-rig').textContent.includes('duty coil 0.300')",
                               timeout=15000)
        text = page.text_content("#st-rig")
        assert "firmware 1.0.0, PWM 25 Hz" in text and "TRIPPED" not in text, text
        # the page shows the link's counts as GET /api/rig gave them at its last refresh (they only grow). This
        # asked for "lines lost 0" until a run beside two other browser files on 2 cores lost 132 lines of the
        # board's stream to a starved reader (2026-12-25): the loss is counted by design, and what the test
        # names is that the page shows it; an unloaded link loses none (bench/board_in_the_loop.py).
        shown = re.search(r"lines lost (\d+), garbled (\d+) here / (\d+) at the board", text)
        assert shown, text
        with srv.client() as c:
            now = c.get("/api/rig").json()["board"]
        counts = (now["lost"], now["garbled"], now["board_garbled"])
        assert all(int(x) <= n for x, n in zip(shown.groups(), counts)), (text, now)
        assert not errors, errors
    finally:
        emulator.close()
