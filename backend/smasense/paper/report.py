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
        def fmt(v):
            return f"{v:.4g}" if isinstance(v, float) else ("—" if v is None else str(v))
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
            sim = "; ".join(f"{k}: {v}" for k, v in f.simulated.items() if k != "rows")
            lines.append(f"| {f.claim} | {f.scenario} | {sim} | {f.rule} | "
                         f"**{'reproduced' if f.reproduced else 'not reproduced'}** | {f.across_text()} |")
        lines += [f"\n- *{f.claim}*: {f.note}" for f in found if f.note]
        lines.append("\n(`summary.json` holds the same, with the paper's statement of each claim.)\n")
        self.md[1:1] = lines

    def write(self) -> Path:
        path = self.out / "README.md"
        path.write_text("\n".join(self.md))
        return path
