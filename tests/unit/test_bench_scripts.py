"""Every script in bench/ imports and answers ``--help`` with its usage, doing nothing else: a rename in the
product or in bench/common.py (the helpers the scripts share) cannot break a bench unseen."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"
SCRIPTS = sorted(p for p in BENCH.glob("*.py") if p.name != "common.py")


def test_the_benches_are_all_here():
    assert len(SCRIPTS) >= 30 and (BENCH / "common.py").exists()


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_a_bench_script_imports_and_answers_help(script, monkeypatch, capsys):
    spec = importlib.util.spec_from_file_location(f"bench_script_{script.stem}", script)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setattr(sys, "argv", [str(script), "--help"])
    monkeypatch.setattr(sys, "path", list(sys.path))           # what a script puts on the path stays with it
    spec.loader.exec_module(module)                            # the import itself runs nothing
    assert callable(getattr(module, "main", None)), f"{script.name} has a main()"
    with pytest.raises(SystemExit) as stop:
        module.main()
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage:"), out[:300]
