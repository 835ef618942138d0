"""The one place that compiles numeric kernels: ``numba.njit`` with an on-disk cache.

Numba is used only where a measured gain justifies it (the simulator's physics step, see
bench/README.md). ``SMASENSE_NO_JIT=1`` runs the same source as plain Python, for debugging.
"""

from __future__ import annotations

import os

if os.environ.get("SMASENSE_NO_JIT") == "1":
    def njit(fn=None, **_kw):
        return fn if fn is not None else (lambda f: f)
else:
    from numba import njit as _njit

    def njit(fn=None, **kw):
        kw.setdefault("cache", True)
        return _njit(**kw)(fn) if fn is not None else _njit(**kw)

__all__ = ["njit"]
