"""``smasense import``: a recording (CSV, Parquet, an ezloophw log) stored as a run."""

from __future__ import annotations

import argparse

from smasense.cli import common
from smasense.cli.common import CliError


def add(sub) -> None:
    p = sub.add_parser("import", help="import a recording (CSV, Parquet, ezloophw log) as a run")
    p.add_argument("file")
    p.add_argument("--format", choices=["csv", "parquet", "ezloophw"], help="default: detected")
    common.db(p)
    p.add_argument("--actuator", help="ezloophw: one coil, e.g. limb0_rev, as a one-coil run (default: the whole "
                   "rig, every coil and limb, columns named <column>.<name>)")
    p.add_argument("--temperature", help="ezloophw: thermocouple column, e.g. MCPtemp_0")
    p.add_argument("--tags", help="ezloophw: ordered tag ids along the limb, e.g. 101,102,103,104,105")
    p.add_argument("--theta-sign", type=int, default=1, choices=[1, -1])
    common.progress(p)
    common.log_level(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from smasense.config import Settings
    from smasense.datasets import worker as import_worker
    from smasense.datasets.imports import import_dataset
    from smasense.errors import DatasetError
    from smasense.storage import Storage

    path = Path(args.file)
    if not path.is_file():
        raise CliError(f"{path} is not a file")
    mapping = None
    if args.actuator or args.temperature or args.tags:
        try:
            tags = [int(t) for t in (args.tags or "").replace(" ", "").split(",") if t]
        except ValueError:
            raise CliError("--tags must be comma-separated integers")
        mapping = {
            "actuator": args.actuator,
            "temperature": args.temperature,
            "tags": tags,
            "theta_sign": args.theta_sign,
        }
    settings = Settings(**({"db_url": args.db} if args.db else {}))
    storage = Storage(settings.db_url)
    with common.bar(args, unit="samples", desc=f"importing {path.name}") as bar:
        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        try:
            run = import_dataset(storage, path, path.name, fmt=args.format, mapping=mapping,
                                 progress=progress)
        except DatasetError as exc:
            bar.close()
            raise CliError(f"{path.name}: {exc}")
        finally:
            storage.close()
            import_worker.shutdown()           # the worker ends with the command, not when the interpreter is torn down
    layout = (run["rig"] or {}).get("layout")
    coils = f", {len(layout['actuators'])} actuators and {len(layout['limbs'])} limbs" if layout else ""
    print(f"imported {path.name} as run {run['id']} ({run['n_samples']} samples, format {run['params']['format']}"
          f"{coils}) into {settings.db_url}")
    return 0
