"""The repository stands alone (docs/style.md): every document the code, the docs and the README cite
is in ``docs/``, and nothing outside the tests reads from beside the checkout."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SHIPPED = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md")), *sorted((REPO / "docs").rglob("*.py")),
           *[p for d in ("backend", "bench", "examples", "scripts", "frontend") for p in sorted((REPO / d).rglob("*"))
             if p.suffix in (".py", ".md", ".js", ".html", ".sh", ".toml") and "egg-info" not in str(p)]]
# the reference documents a checkout does not have; the only mention of the directory beside the checkout
# allowed outside the tests says that the tests read the lab's recordings from there
ABSENT = re.compile(r"\b(SIMULATOR|DESIGN|STYLE)\.md\b|paper\.tex")
BESIDE = re.compile(r"\.\./shared\b")


def test_no_shipped_file_cites_a_document_the_repository_does_not_hold():
    assert len(SHIPPED) > 100
    cited = [f"{p.relative_to(REPO)}:{n}" for p in SHIPPED for n, line in enumerate(p.read_text().splitlines(), 1)
             if ABSENT.search(line)]
    assert cited == []


def test_only_the_tests_read_from_beside_the_checkout():
    beside = [f"{p.relative_to(REPO)}:{n}" for p in SHIPPED for n, line in enumerate(p.read_text().splitlines(), 1)
              if BESIDE.search(line) and "tests read" not in line]
    assert beside == []


def test_every_docs_file_the_code_names_exists():
    named = {m for p in SHIPPED for m in re.findall(r"docs/([\w./-]+\.md)", p.read_text())}
    assert {"physics.md", "contracts.md", "style.md"} <= named
    assert sorted(n for n in named if not (REPO / "docs" / n).exists()) == []
