"""The package's rooms (docs/architecture.md): what each may import, and no import cycles.

Read from the source with ``ast`` (lazy imports inside functions count too), so a new import that
breaks the layering fails here before it is a habit.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "backend" / "smasense"

# the modules at the top level that every room may use: no state, no service
CORE = {"columns", "config", "errors", "limits", "lifecycle", "decimate", "geometry", "beam", "tomltext", "jit",
        "layout", "safety", "tasks", "lifetime", "__init__"}

# room -> the rooms it may import (besides itself and CORE); written once, here and in docs/architecture.md
ALLOWED = {
    "rig": set(),
    "storage": set(),
    "control": {"rig"},
    "estimation": {"storage"},
    "datasets": {"storage"},
    "live": {"rig", "control", "estimation", "storage"},
    "experiments": {"rig", "control", "estimation", "storage", "live"},
    "paper": {"rig", "control", "estimation", "storage", "datasets"},
    "emulate": {"rig"},
    "twin": {"rig", "datasets"},      # the twin identified on recordings (docs/twin.md)
    "api": {"rig", "control", "estimation", "storage", "datasets", "live", "experiments", "twin"},
    "client": {"estimation"},         # the notebook client: REST, and the one evaluator for downloaded models
    "cli": {"rig", "control", "estimation", "storage", "datasets", "live", "experiments", "paper", "emulate", "api",
            "twin"},
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports() -> dict[str, set[str]]:
    """Module -> the smasense modules it imports (anywhere in the file)."""
    out: dict[str, set[str]] = {}
    modules = {module_name(p) for p in PKG.rglob("*.py") if "migrations" not in p.parts}
    for path in PKG.rglob("*.py"):
        if "migrations" in path.parts:
            continue
        name = module_name(path)
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.ImportFrom)
                and node.module
                and node.level == 0
                and node.module.startswith("smasense")
            ):
                for alias in node.names:       # "from smasense.x import y": y may be a module
                    sub = f"{node.module}.{alias.name}"
                    found.add(sub if sub in modules else node.module)
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.startswith("smasense")}
            elif isinstance(node, ast.ImportFrom) and node.level:
                pytest.fail(f"{name}: relative import; the package uses absolute imports")
        out[name] = found - {name}
    return out


def room(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "core"
    return "core" if parts[1] in CORE else parts[1]


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state and (found := visit(m)):
                return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (found := visit(n)):
            return found
    return None


def test_the_rooms_the_tree_shows_are_the_ones_written_down():
    rooms = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert rooms == set(ALLOWED) - {"client"}
    assert {p.stem for p in PKG.glob("*.py")} == CORE | {"client"}


def test_each_room_imports_only_what_it_may():
    bad = []
    for module, deps in imports().items():
        here = room(module)
        for dep in deps:
            there = room(dep)
            if there not in ("core", here) and (here == "core" or there not in ALLOWED[here]):
                bad.append(f"{module} -> {dep}")
    assert not bad, "imports across rooms that docs/architecture.md does not allow:\n" + "\n".join(sorted(bad))


def test_the_rig_and_the_control_read_the_beam_model_from_the_core_not_an_estimator():
    used = {dep for module, deps in imports().items() if room(module) in ("rig", "control") for dep in deps}
    assert "smasense.beam" in used and not {dep for dep in used if room(dep) == "estimation"}


def test_no_module_imports_itself_through_others():
    assert find_cycle(imports()) is None


def test_no_two_rooms_import_each_other():
    graph: dict[str, set[str]] = {}
    for module, deps in imports().items():
        graph.setdefault(room(module), set()).update(room(d) for d in deps if room(d) != room(module))
    assert find_cycle(graph) is None


def test_the_cycle_finder_finds_a_cycle():
    # the checks above pass on an empty result: show they can fail
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None
