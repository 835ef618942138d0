"""What every command shares: the one refusal (:class:`CliError`), the flags declared once, the argument types
and the progress bar."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

LOG_LEVELS = ["debug", "info", "warning", "error"]


class CliError(Exception):
    """A command refused: :func:`smasense.cli.main` prints its message after the command's name on stderr
    (``smasense import: ...``) and exits with 2, having changed nothing a later run depends on."""


# the flags several commands take, each declared here once

def log_level(p: argparse.ArgumentParser, default: str = "warning") -> None:
    p.add_argument("--log-level", default=default, choices=LOG_LEVELS)


def progress(p: argparse.ArgumentParser, quiet: str | None = None) -> None:
    """``--progress`` and ``--quiet``: the bar of :func:`bar`."""
    p.add_argument("--progress", action="store_true", help="show the progress bar even when not on a terminal")
    p.add_argument("--quiet", action="store_true", help=quiet)


def db(p: argparse.ArgumentParser, help: str = "database URL (default SMASENSE_DB_URL or ./data/smasense.db)") -> None:
    p.add_argument("--db", help=help)


BENCH = "the bench: its supplies' and thermocouples' calibration errors"
ONE_BENCH = "docs/simulator.md, 'One bench'"


def seeds(p: argparse.ArgumentParser, *, seed: int | None, bench: int | None, seed_help: str | None = None,
          bench_help: str = f"{BENCH} ({ONE_BENCH})") -> None:
    """``--seed`` (the runs' noise and setpoints) and ``--bench-seed`` (the simulated bench)."""
    p.add_argument("--seed", type=int, default=seed, help=seed_help)
    p.add_argument("--bench-seed", type=int, default=bench, help=bench_help)


def sim_params(p: argparse.ArgumentParser, help: str = "JSON/TOML file overriding simulator parameters") -> None:
    p.add_argument("--sim-params", default=None, help=help)


def scheduler(p: argparse.ArgumentParser, what: str) -> None:
    """``--scheduler`` (a Dask cluster for ``what``) and ``--scheduler-timeout``."""
    p.add_argument("--scheduler", default=None, help=f"a Dask scheduler's address (tcp://HOST:8786): {what} run on "
                   "that cluster (pip install 'smasense[cluster]')")
    p.add_argument("--scheduler-timeout", type=positive, default=10.0, metavar="S", help="how long the scheduler "
                   "may take to answer, its handshake included, before giving up, writing nothing (default 10 s)")


# argument types

def positive(text: str) -> float:
    """An argument that must be a number of seconds above zero."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text} must be above 0")
    return value


def count(lo: int, hi: int):
    """An argument that must be a whole number in [lo, hi]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{text} must be in {lo}..{hi}")
        return value
    return parse


def unwritable(path: str | None) -> str | None:
    """Why ``path`` cannot be written (checked before the work, not after it): None when it can."""
    if path is None:
        return None
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        return f"{path} is a directory"
    if not parent.is_dir():
        return f"{parent} is not a directory (create it first)"
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        return f"{path} cannot be written"
    return None


def bar(args: argparse.Namespace, **kw):
    """A tqdm progress bar on stderr: shown on a terminal (or with ``--progress``), never with ``--quiet``."""
    from tqdm import tqdm

    shown = not getattr(args, "quiet", False) and (sys.stderr.isatty() or getattr(args, "progress", False))
    return tqdm(disable=not shown, file=sys.stderr, mininterval=0.5, **kw)
