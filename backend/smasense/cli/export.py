"""``smasense export``: one run's samples as CSV, Parquet, MCAP (Foxglove, PlotJuggler) or MATLAB .mat."""

from __future__ import annotations

import argparse

from smasense.cli import common
from smasense.cli.common import CliError

# datasets/exports.EXPORT_FORMATS, named here without importing it for the parser (tests/unit/test_cli.py)
FORMATS = ["csv", "parquet", "mcap", "mat"]


def add(sub) -> None:
    p = sub.add_parser(
        "export", help="write one run's samples as CSV, Parquet, MCAP (Foxglove, PlotJuggler) or MATLAB .mat"
    )
    p.add_argument("run_id", type=int, metavar="RUN_ID")
    p.add_argument("--format", choices=FORMATS, help="default: from --out's suffix")
    p.add_argument("--out", required=True, help="FILE.csv, .parquet, .mcap or .mat")
    common.db(p)
    common.progress(p)
    common.log_level(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from smasense.config import Settings
    from smasense.datasets.exports import EXPORT_FORMATS, write_run
    from smasense.datasets.run_export import counted, run_export
    from smasense.errors import ParamError, RunNotFound
    from smasense.storage import Storage

    out = Path(args.out)
    fmt = args.format or next((f for f, (_, suffix) in EXPORT_FORMATS.items() if out.suffix == suffix), None)
    if fmt is None:
        raise CliError(f"give --format ({', '.join(EXPORT_FORMATS)}) or an --out ending in one of "
                       f"{', '.join(s for _, s in EXPORT_FORMATS.values())}")
    settings = Settings(**({"db_url": args.db} if args.db else {}))
    storage = Storage(settings.db_url)
    partial = out.with_name(out.name + ".partial")     # the file appears whole or not at all
    try:
        export = run_export(storage, args.run_id)
        out.parent.mkdir(parents=True, exist_ok=True)
        with common.bar(args, total=export.n_samples or None, unit="samples",
                        desc=f"run {args.run_id} to {fmt}") as bar, open(partial, "wb") as f:
            n = write_run(export, fmt, f, counted(export.samples, bar))
        partial.replace(out)
    except (RunNotFound, ParamError) as exc:
        partial.unlink(missing_ok=True)
        raise CliError(f"{exc}")
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    finally:
        storage.close()
    print(f"wrote run {args.run_id} ({n} samples, {fmt}) to {out}")
    return 0
