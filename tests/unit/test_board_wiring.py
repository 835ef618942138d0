"""The driver board's wiring figure is drawn from the firmware's config.h: the checked-in one is today's."""

import importlib.util
from pathlib import Path

FIG = Path(__file__).resolve().parents[2] / "docs" / "figures"


def test_the_wiring_figure_shows_the_pins_the_firmware_drives():
    spec = importlib.util.spec_from_file_location("make_board_wiring", FIG / "make_board_wiring.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    p = module.pins(module.CONFIG.read_text())
    assert p["gates"] == ["2", "3", "5", "6"] and p["dout"] == "8"
    assert module.draw(p) == (FIG / "board_wiring.svg").read_text(), \
        "config.h changed: python3 docs/figures/make_board_wiring.py"
