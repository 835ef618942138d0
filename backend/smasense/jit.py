"""The one place that compiles numeric kernels: ``numba.njit`` with an on-disk cache that follows the source.

Numba is used only where a measured gain justifies it (the simulator's physics step, see
bench/README.md). ``SMASENSE_NO_JIT=1`` runs the same source as plain Python, for debugging.

Numba's own cache checks only the file of the function it compiles: the rig's ``advance`` calls
``kernel.step``, which calls ``physics``; after an edit to ``physics.py`` a cached ``advance`` kept the old
physics, silently, until the cache was deleted. Here the cache lives in a directory named by a hash
of every source file that holds a compiled kernel (:func:`cache_key`): any edit to any of them
starts a fresh cache, and nothing compiled from other source is ever loaded.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent


def kernel_sources(root: Path = PACKAGE) -> list[Path]:
    """The package's source files that define compiled kernels (they use this module's ``njit``)."""
    return sorted(p for p in root.rglob("*.py") if p.name != "jit.py" and "@njit" in p.read_text())


def cache_key(paths: list[Path]) -> str:
    """A hash of the files' contents (and their names): changes whenever any of them changes."""
    h = hashlib.sha256()
    for p in paths:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    base = (
        os.environ.get("NUMBA_CACHE_DIR")
        or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "smasense" / "numba"
    )
    return Path(base) / cache_key(kernel_sources())


def cache_is_warm() -> bool:
    """Whether this source's kernels are already compiled on disk (a start then takes seconds, not a minute)."""
    if os.environ.get("SMASENSE_NO_JIT") == "1":
        return True
    d = cache_dir()
    return d.is_dir() and any(d.rglob("*.nbi"))


if os.environ.get("SMASENSE_NO_JIT") == "1":
    def njit(fn=None, **_kw):
        return fn if fn is not None else (lambda f: f)
else:
    import numba
    from numba import njit as _njit

    numba.config.CACHE_DIR = str(cache_dir())     # type: ignore[attr-defined]  # read when each kernel is decorated

    def njit(fn=None, **kw):
        kw.setdefault("cache", True)
        return _njit(**kw)(fn) if fn is not None else _njit(**kw)

__all__ = ["njit", "cache_dir", "cache_is_warm", "cache_key", "kernel_sources"]
