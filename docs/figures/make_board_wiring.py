"""The driver board's wiring (docs/hardware.md, "Building the board rig"), drawn from the firmware's own
``config.h`` (its pins and I2C addresses), so the figure cannot drift from what the firmware drives.

    python3 docs/figures/make_board_wiring.py            # writes docs/figures/board_wiring.svg

``tests/unit/test_board_wiring.py`` redraws it and fails when the checked-in figure differs.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "firmware" / "smasense_board" / "config.h"
OUT = Path(__file__).parent / "board_wiring.svg"


def pins(text: str) -> dict:
    def array(name: str) -> list[str]:
        m = re.search(rf"{name}\[\d+\]\s*=\s*\{{([^}}]*)\}}", text)
        assert m, name
        return [x.strip() for x in m.group(1).split(",")]

    def scalar(name: str) -> str:
        m = re.search(rf"\b{name}\s*=\s*([0-9.x]+)", text)
        assert m, name
        return m.group(1)
    return {"gates": array("GATE_PIN"), "mcp": array("MCP9600_ADDR"), "ina": array("INA219_ADDR"),
            "dout": scalar("HX711_DOUT"), "sck": scalar("HX711_SCK"), "bend": scalar("BEND_PIN"),
            "shunt": scalar("SHUNT_OHM")}


def box(x, y, w, h, title, lines=(), fill="#f4f6fb") -> str:
    out = [f'<rect x="{x}" y="{y}" width="{w}" height="{h}" rx="6" fill="{fill}" stroke="#334"/>',
           f'<text x="{x + 8}" y="{y + 18}" font-weight="bold">{title}</text>']
    out += [f'<text x="{x + 8}" y="{y + 36 + 15 * k}">{t}</text>' for k, t in enumerate(lines)]
    return "\n".join(out)


def wire(x1, y1, x2, y2, label="", color="#556") -> str:
    mid = f'<text x="{(x1 + x2) / 2 + 4}" y="{(y1 + y2) / 2 - 4}" fill="{color}">{label}</text>' if label else ""
    return f'<path d="M{x1},{y1} L{x2},{y2}" stroke="{color}" stroke-width="1.6" fill="none"/>{mid}'


def draw(p: dict) -> str:
    parts = ['<svg xmlns="http://www.w3.org/2000/svg" width="980" height="560" font-family="sans-serif" '
             'font-size="12">', '<rect width="980" height="560" fill="white"/>',
             '<text x="20" y="26" font-size="16" font-weight="bold">smasense driver board: one channel of four '
             '(firmware/smasense_board/config.h)</text>']
    parts.append(box(380, 60, 220, 250, "Arduino Mega 2560", [
        f"D{g}: gate, channel {k}" for k, g in enumerate(p["gates"])] + [
        "D20 SDA, D21 SCL (I2C, 400 kHz)", f"D{p['dout']}: HX711 DOUT", f"D{p['sck']}: HX711 SCK",
        f"A{p['bend']}: bend sensor", "USB: the host, 115200 baud", "5 V, GND"]))
    parts.append(box(40, 60, 250, 120, "Supply V_s (e.g. 7 V, 3 A)", [
        "+ to each coil's high side", "- to the MOSFETs' sources and", "the Mega's GND (one ground)"]))
    parts.append(box(40, 220, 250, 130, "Coil k (SMA, about 1.8 ohm)", [
        "high side: the INA219's VIN-", "low side: the MOSFET's drain", "flyback diode across it",
        "(1N5819, cathode to +)"]))
    parts.append(box(40, 390, 250, 140, "Logic-level MOSFET k", [
        "IRLZ44N (or AO3400 for 1 A)", f"gate: D{p['gates'][0]} through 220 ohm",
        "10 k gate to source: off while", "the Mega resets (pins float)", "source: GND"]))
    parts.append(box(690, 60, 260, 110, f"INA219 k (0x{p['ina'][0][2:]}...)", [
        f"shunt {p['shunt']} ohm in the coil's high side", "VIN+ from V_s, VIN- to the coil",
        f"addresses {', '.join(p['ina'])}"]))
    parts.append(box(690, 200, 260, 110, "MCP9600 k + type-K junction", [
        "junction on coil k's wire (Kapton", "tape, thermal paste)",
        f"addresses {', '.join(p['mcp'])}"]))
    parts.append(box(690, 340, 260, 90, "HX711 + load cell (force plate)", [
        "E+ E- A+ A- to the cell", f"DOUT D{p['dout']}, SCK D{p['sck']}, VCC 5 V"]))
    parts.append(box(690, 460, 260, 70, "Bend sensor (optional)", [f"divider into A{p['bend']}"]))
    parts += [wire(290, 120, 690, 110, "V_s to INA219 VIN+", "#a33"),
              wire(690, 140, 290, 250, "VIN- to coil +", "#a33"),
              wire(165, 350, 165, 390, "coil - to drain", "#a33"),
              wire(380, 80, 290, 440, "gate", "#36a"),
              wire(600, 200, 690, 110, "I2C", "#3a6"), wire(600, 200, 690, 250, "I2C", "#3a6"),
              wire(600, 240, 690, 380, "HX711", "#3a6"), wire(600, 270, 690, 490, "A0", "#3a6")]
    parts.append('<text x="20" y="550" fill="#555">Channels 1-3 repeat channel 0 with their own gate pin, INA219 '
                 'and MCP9600 address. Grounds meet at the Mega.</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def main() -> None:
    svg = draw(pins(CONFIG.read_text()))
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else OUT
    out.write_text(svg)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
