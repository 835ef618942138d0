"""smasense: lab software for soft robots driven by shape memory alloy muscles. Serve the dashboard and
API on a rig (the simulated one by default), write a simulated dataset, emulate instruments for a
hardware rig file, import a recording, export a run, or reproduce the paper's pipeline. "smasense COMMAND --help"
gives each command's options; README.md walks through them.

One module per command (:data:`COMMANDS`), each with ``add(sub)``, which declares its parser, and ``run(args)``;
the flags several share are declared once in :mod:`smasense.cli.common`, and a command refuses with
:class:`~smasense.cli.common.CliError` (exit code 2, its message after the command's name)."""

from __future__ import annotations

import argparse
import logging
import os
import sys

# One BLAS thread per process, set before NumPy loads (docs/architecture.md, "Threads"): OpenBLAS's workers
# spin while they wait, so on the bench's two cores a model fit beside the control loop took the loop's core,
# and an MLP fit ran 3x slower with two (6.5 s against 2.3 s on an idle machine). An explicit value is kept.
for _blas in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_blas, "1")

from smasense.cli import emulate, export, imports, prepare, reproduce, serve, simulate, twin  # noqa: E402
from smasense.cli.common import CliError  # noqa: E402

log = logging.getLogger("smasense")

COMMANDS = (serve, simulate, emulate, prepare, imports, export, reproduce, twin)

__all__ = ["CliError", "COMMANDS", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smasense", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=getattr(logging, args.log_level.upper(), logging.INFO),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except CliError as exc:
        name = " ".join(filter(None, (args.command, getattr(args, "twin_command", None))))
        print(f"smasense {name}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
