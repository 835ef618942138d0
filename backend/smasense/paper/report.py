"""The report ``smasense reproduce`` writes: Markdown with its tables, CSV beside each table, offline
HTML figures, and the findings at the top.

A stage of the reproduction returns :class:`Table`, :class:`Figure` and :class:`Text` parts in the
order they are to appear; :class:`Report` writes them.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any

BANNER = ("All smasense numbers below come from the SIMULATED rig (docs/physics.md physics), not from "
          "hardware; the paper's values (Jing et al.) are shown beside them for comparison only.")


UNITS = {"_N": "N", "_deg": "deg", "_C": "degC", "_s": "s", "_mm": "mm", "_V": "V", "_ohm": "ohm", "_W": "W"}


def labelled(key: str) -> str:
    """A figure's name with its unit as a reader writes it: ``mae_N`` -> ``mae (N)``."""
    for suffix, unit in UNITS.items():
        if key.endswith(suffix):
            return f"{key[:-len(suffix)].replace('_', ' ')} ({unit})"
    return key.replace("_", " ")


def plain(value) -> str:
    """A table cell: numbers to 4 significant digits, a mapping as "name value, ...", nothing as a dash,
    never a Python repr."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{labelled(str(k))} {plain(v)}" for k, v in value.items()) if value else "—"
    if isinstance(value, (list, tuple)):
        return ", ".join(plain(v) for v in value) if value else "—"
    return str(value)


@dataclass(frozen=True)
class Table:
    name: str              # the CSV's file stem
    title: str
    header: list[str]
    rows: list[list]


@dataclass(frozen=True)
class Figure:
    name: str              # the HTML file's stem
    figure: Any            # a plotly Figure
    caption: str


@dataclass(frozen=True)
class Text:
    text: str


Part = Table | Figure | Text


class Report:
    def __init__(self, out: Path, title: str = "smasense reproduce: the paper's pipeline on the simulated rig") -> None:
        self.out = out
        self.md: list[str] = [f"# {title}\n\n> {BANNER}\n"]

    def add(self, part: Part) -> None:
        if isinstance(part, Table):
            self.table(part.name, part.title, part.header, part.rows)
        elif isinstance(part, Figure):
            self.figure(part.name, part.figure, part.caption)
        else:
            self.text(part.text)

    def table(self, name: str, title: str, header: list[str], rows: list[list]) -> None:
        with open(self.out / f"{name}.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows(rows)
        fmt = plain
        self.md += [f"\n## {title}\n", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        self.md += ["| " + " | ".join(fmt(v) for v in r) + " |" for r in rows]
        self.md.append(f"\n(`{name}.csv`)\n")

    def text(self, s: str) -> None:
        self.md.append(s + "\n")

    def figure(self, name: str, fig, caption: str) -> None:
        fig.write_html(self.out / f"{name}.html", include_plotlyjs="directory")
        self.md.append(f"\nFigure: [{name}.html]({name}.html): {caption}\n")

    def findings(self, found: list) -> None:
        """The findings go near the top, right after the banner."""
        lines = ["\n## Findings: the paper's claims on the simulated rig\n",
                 "| claim | judged on | simulated | rule | verdict | across the sourced range |",
                 "|---|---|---|---|---|---|"]
        for f in found:
            sim = "; ".join(f"{labelled(k)}: {plain(v)}" for k, v in f.simulated.items() if k != "rows")
            lines.append(f"| {f.claim} | {f.scenario} | {sim} | {f.rule} | **{f.verdict}** | {f.across_text()} |")
        lines += [f"\n- *{f.claim}*: {f.note}" for f in found if f.note]
        lines.append("\n(`summary.json` holds the same, with the paper's statement of each claim.)\n")
        self.md[1:1] = lines

    def write(self) -> Path:
        path = self.out / "README.md"
        path.write_text("\n".join(self.md))
        return path
